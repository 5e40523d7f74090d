"""The meshes a replay draws: a robot's links (the pack's visual meshes, decimated) and primitives.

    parts = link_visuals(pack, kinematics.link_names)   # one LinkVisual per link that has geometry
    vertices, faces = primitive_mesh("cylinder", size)  # box / sphere / cylinder in its own frame

A link's mesh is every `<visual>` of the link in the pack's URDF (scale and `<origin>` applied, in
the link frame), or its `<collision>` elements where it has no visual one, merged into one mesh
and decimated to at most `MAX_LINK_FACES` triangles (quadric decimation, `fast-simplification`
through trimesh). Its colour is the visual's `<material><color rgba>` where the URDF gives one,
else `DEFAULT_RGBA`. Meshes are read once per URDF file (cached).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from tscli.kinematics.urdf import origin_matrix, parse_urdf, floats_attr
from tscli.importer.meshes import geometry_mesh

MAX_LINK_FACES = 4000
"""Most triangles of one link's mesh in a replay."""
DEFAULT_RGBA = (0.82, 0.84, 0.88, 1.0)
"""Colour of a link whose URDF visual names none."""


@dataclass(frozen=True)
class LinkVisual:
    """One link's mesh in the link frame.

    Attributes:
        link: the link's name. vertices: (V, 3) float32 metres. faces: (F, 3) int32.
        rgba: colour (0..1). source: "visual" or "collision" (which URDF elements it came from).
    """

    link: str
    vertices: np.ndarray
    faces: np.ndarray
    rgba: tuple[float, float, float, float]
    source: str


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """The mesh with at most `max_faces` triangles (quadric decimation; unchanged when it has fewer)."""
    if len(mesh.faces) <= max_faces:
        return mesh
    out = mesh.simplify_quadric_decimation(face_count=max_faces)
    if len(out.faces) > max_faces:  # the decimator stops near the count asked for: ask again, lower
        out = out.simplify_quadric_decimation(face_count=int(max_faces * max_faces / len(out.faces)))
    return out


def _rgba(element, urdf: Path, where: str) -> tuple[float, float, float, float] | None:
    color = element.find("material/color")
    if color is None or color.get("rgba") is None:
        return None
    return tuple(float(v) for v in floats_attr(color, "rgba", 4, DEFAULT_RGBA, where, urdf))  # type: ignore[return-value]


@lru_cache(maxsize=64)
def _urdf_visuals(urdf: Path, mtime: float, links: tuple[str, ...], max_faces: int) -> tuple[LinkVisual, ...]:
    model = parse_urdf(urdf)
    out = []
    for name in links:
        link = model.links.get(name)
        if link is None:
            continue
        for tag in ("visual", "collision"):
            elements = link.element.findall(tag)
            if elements:
                break
        meshes, rgba = [], None
        for i, element in enumerate(elements):
            where = f"link {name!r} <{tag}> #{i + 1}"
            geometry = element.find("geometry")
            if geometry is None:
                continue
            mesh, _ = geometry_mesh(geometry, urdf, where)
            mesh.apply_transform(origin_matrix(element.find("origin"), where, urdf))
            meshes.append(mesh)
            rgba = rgba or (_rgba(element, urdf, where) if tag == "visual" else None)
        if not meshes:
            continue
        mesh = decimate(trimesh.util.concatenate(meshes), max_faces)
        out.append(LinkVisual(name, np.asarray(mesh.vertices, dtype=np.float32),
                              np.asarray(mesh.faces, dtype=np.int32), rgba or DEFAULT_RGBA, tag))
    return tuple(out)


def link_visuals(pack, links: tuple[str, ...] | list[str], max_faces: int = MAX_LINK_FACES) -> tuple[LinkVisual, ...]:
    """The meshes of `links` (names, in order) of a robot pack, each in its link frame (see the
    module docstring); links without geometry are left out. PackError on an unreadable mesh."""
    urdf = Path(pack.urdf)
    return _urdf_visuals(urdf, urdf.stat().st_mtime, tuple(links), int(max_faces))


def primitive_mesh(kind: str, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float32 vertices and (F, 3) int32 faces of one primitive, centred in its frame.

    Args:
        kind: "box", "sphere" or "cylinder" (its axis along z).
        size: the `tscli.collision.obstacles` convention: box half extents (3,), sphere (r, _, _),
            cylinder (r, half length, _).
    """
    size = np.asarray(size, dtype=np.float64)
    if kind == "box":
        mesh = trimesh.creation.box(extents=2.0 * size[:3])
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=float(size[0]))
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=float(size[0]), height=2.0 * float(size[1]), sections=32)
    else:
        raise ValueError(f"unknown primitive {kind!r}")
    return np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.int32)


def capsule_mesh(p0, p1, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3), (F, 3) of a capsule from p0 to p1 (the tool's collision capsules)."""
    from tscli.robots.meshes import capsule_mesh as capsule

    mesh = capsule(p0, p1, radius)
    return np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.int32)
