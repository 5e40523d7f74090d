"""Find and read the geometry of an imported URDF's links.

Mesh file names are resolved like ROS does:
- `package://PKG/rest`: PKG is searched (1) in the URDF's folder and each folder above it: the
  folder itself when it is named PKG or holds a `package.xml` whose `<name>` is PKG, else one of
  its immediate sub-folders that is; (2) on `ROS_PACKAGE_PATH` (each entry, and package folders
  up to three levels below it); (3) in `share/PKG` of each `AMENT_PREFIX_PATH` entry.
- `file:///abs/path` and absolute paths as they are; relative paths from the URDF's folder.

Meshes are read with trimesh (STL, OBJ, PLY, ...; COLLADA `.dae` needs the `pycollada`
package). Primitive `<box>`, `<cylinder>` and `<sphere>` elements become triangle meshes. Each
returned mesh is in the link frame: `scale`, then the element's `<origin>`, are applied.
"""

from __future__ import annotations

import importlib.util
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from tscli.errors import PackError
from tscli.kinematics.urdf import floats_attr, origin_matrix

PACKAGE_SEARCH_DEPTH = 3
"""How many folder levels below each ROS_PACKAGE_PATH entry are searched for a package."""


@dataclass(frozen=True)
class GeometryPart:
    """One collision element of a link, as a mesh in the link frame.

    Attributes:
        mesh: triangles in the link frame (metres).
        source: what it came from: the resolved mesh file or "box"/"cylinder"/"sphere".
    """

    mesh: trimesh.Trimesh
    source: str


def _package_name(folder: Path) -> str | None:
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        name = ET.parse(manifest).getroot().findtext("name")
    except (ET.ParseError, OSError):
        return None
    return name.strip() if name else None


def _is_package(folder: Path, package: str) -> bool:
    return folder.is_dir() and (folder.name == package or _package_name(folder) == package)


def _subfolders(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if p.is_dir())
    except OSError:
        return []


@lru_cache(maxsize=256)
def find_package(package: str, urdf_dir: Path, ros_package_path: str, ament_prefix_path: str) -> Path | None:
    """The folder of ROS package `package`, or None (search order in the module docstring)."""
    for folder in (urdf_dir, *urdf_dir.parents):
        if _is_package(folder, package):
            return folder
        direct = folder / package
        if direct.is_dir():
            return direct
        for sub in _subfolders(folder):
            if _package_name(sub) == package:
                return sub
    for entry in (Path(p) for p in ros_package_path.split(os.pathsep) if p):
        level = [entry]
        for _ in range(PACKAGE_SEARCH_DEPTH + 1):
            for folder in level:
                if _is_package(folder, package):
                    return folder
            level = [sub for folder in level for sub in _subfolders(folder)]
    for prefix in (Path(p) for p in ament_prefix_path.split(os.pathsep) if p):
        if (prefix / "share" / package).is_dir():
            return prefix / "share" / package
    return None


def resolve_mesh(filename: str, urdf: Path, where: str) -> Path:
    """Absolute path of a URDF mesh `filename`; PackError naming `where` and the places searched."""
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        folder = find_package(package, urdf.parent, os.environ.get("ROS_PACKAGE_PATH", ""),
                              os.environ.get("AMENT_PREFIX_PATH", ""))
        if folder is None:
            raise PackError(f"{urdf}: {where}: mesh {filename!r}: ROS package {package!r} not found in the "
                            f"URDF's folder or those above it, nor on ROS_PACKAGE_PATH / AMENT_PREFIX_PATH")
        path = folder / rest
    elif filename.startswith("file://"):
        path = Path(filename[len("file://"):])
        path = path if path.is_absolute() else urdf.parent / path
    elif "://" in filename:
        raise PackError(f"{urdf}: {where}: mesh {filename!r}: only package://, file:// and file paths are supported")
    else:
        path = Path(filename)
        path = path if path.is_absolute() else urdf.parent / path
    if not path.is_file():
        raise PackError(f"{urdf}: {where}: mesh file {path} (from {filename!r}) does not exist")
    return path


def _collada_available() -> bool:
    return importlib.util.find_spec("collada") is not None


def read_mesh(path: Path, urdf: Path, where: str) -> trimesh.Trimesh:
    """All triangles of a mesh file as one Trimesh (file units, no scale applied)."""
    if path.suffix.lower() == ".dae" and not _collada_available():
        raise PackError(f"{urdf}: {where}: {path.name} is COLLADA (.dae); reading it needs the Python package "
                        f"pycollada, which is not installed (pip install pycollada), or convert it to STL")
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise PackError(f"{urdf}: {where}: cannot read mesh {path}: {type(exc).__name__}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise PackError(f"{urdf}: {where}: mesh {path} has no triangles")
    if not np.isfinite(mesh.vertices).all():
        raise PackError(f"{urdf}: {where}: mesh {path} has non-finite vertices")
    return mesh


def primitive_size(shape: ET.Element, urdf: Path, where: str) -> tuple[float, ...]:
    """The checked dimensions of a primitive `<geometry>` child: box (sx, sy, sz), cylinder and
    capsule (radius, length), sphere (radius,); PackError (one line) when they are missing or not > 0."""
    tag = shape.tag
    if tag == "box":
        size = floats_attr(shape, "size", 3, (), f"{where} <box>", urdf)
        if not size or min(size) <= 0:
            raise PackError(f"{urdf}: {where}: <box size> must be three positive numbers")
        return tuple(size)
    if tag in ("cylinder", "capsule"):
        (radius,) = floats_attr(shape, "radius", 1, (0.0,), f"{where} <{tag}>", urdf)
        (length,) = floats_attr(shape, "length", 1, (0.0,), f"{where} <{tag}>", urdf)
        if radius <= 0 or length <= 0:
            raise PackError(f"{urdf}: {where}: <{tag}> needs radius and length > 0")
        return radius, length
    if tag == "sphere":
        (radius,) = floats_attr(shape, "radius", 1, (0.0,), f"{where} <sphere>", urdf)
        if radius <= 0:
            raise PackError(f"{urdf}: {where}: <sphere radius> must be > 0")
        return (radius,)
    raise PackError(f"{urdf}: {where}: unknown geometry <{tag}>; expected mesh, box, cylinder or sphere")


def geometry_mesh(geometry: ET.Element, urdf: Path, where: str) -> tuple[trimesh.Trimesh, str]:
    """The mesh of one `<geometry>` element in its element frame, and where it came from."""
    shape = next(iter(geometry), None)
    if shape is None:
        raise PackError(f"{urdf}: {where}: <geometry> is empty")
    tag = shape.tag
    if tag == "mesh":
        filename = shape.get("filename") or ""
        if not filename:
            raise PackError(f"{urdf}: {where}: <mesh> has no filename")
        path = resolve_mesh(filename, urdf, where)
        mesh = read_mesh(path, urdf, where).copy()
        scale = floats_attr(shape, "scale", 3, (1.0, 1.0, 1.0), f"{where} <mesh>", urdf)
        mesh.apply_transform(np.diag([*scale, 1.0]))
        return mesh, str(path)
    size = primitive_size(shape, urdf, where)
    if tag == "box":
        return trimesh.creation.box(extents=size), "box"
    if tag == "capsule":
        return trimesh.creation.capsule(height=size[1], radius=size[0], count=[16, 16]), "capsule"
    if tag == "cylinder":
        return trimesh.creation.cylinder(radius=size[0], height=size[1], sections=32), "cylinder"
    return trimesh.creation.icosphere(subdivisions=2, radius=size[0]), "sphere"


def link_collision_parts(link: ET.Element, urdf: Path) -> list[GeometryPart]:
    """Every `<collision>` of a link as a mesh in the link frame."""
    name = link.get("name", "")
    parts = []
    for i, collision in enumerate(link.findall("collision")):
        where = f"link {name!r} <collision> #{i + 1}"
        geometry = collision.find("geometry")
        if geometry is None:
            raise PackError(f"{urdf}: {where}: has no <geometry>")
        mesh, source = geometry_mesh(geometry, urdf, where)
        mesh.apply_transform(origin_matrix(collision.find("origin"), where, urdf))
        parts.append(GeometryPart(mesh, source))
    return parts
