"""The process file (TOML) → `Process`: the cell, the robots' placements, the targets, the tool.

Units are in the key names, poses are in the cell (world) frame, quaternions are x y z w and
unit (a norm off 1 by more than `QUAT_NORM_TOLERANCE`, 1e-3, is refused; the rest are
normalised on reading). Layout (every key but those marked required is optional):

    name = "window"                      # default: the file name without its suffix
    [cell]                               # optional
    floor_z_m = 0.0                      # default 0.0
    scene = "guard.scene"                # MoveIt .scene text file or PlanningScene .yaml, relative to this file
    [[cell.obstacles]]
    name = "wall"                        # required, unique (with the scene's "OBJECT/INDEX" names)
    shape = "box"                        # required: box | sphere | cylinder | mesh
    size_m = [0.04, 1.6, 1.4]            # box: full extents
    radius_m = 0.1                       # sphere, cylinder
    length_m = 0.5                       # cylinder, along its z
    file = "part.stl"                    # mesh: STL / OBJ / PLY / DAE (trimesh), relative to this file
    scale = 0.001                        # mesh: one number or [sx, sy, sz]; default 1
    position_m = [0.55, 0.0, 0.7]        # required
    quat_xyzw = [0.0, 0.0, 0.0, 1.0]     # default identity
    [[robots]]                           # without any: the caller decides (every robot at the origin)
    id = "crx10ia"                       # required, unique; not checked against the registry here
    base_position_m = [0.0, 0.0, 0.0]    # default origin
    base_quat_xyzw = [0.0, 0.0, 0.0, 1.0]  # a rotation about z only; default identity
    start_joints_deg = []                # default (and []): the pack's home
    [[targets]]                          # at least one
    name = "pick"                        # required, unique
    position_m = [0.8, 0.0, 0.5]         # required (or joints_deg): the TCP position
    quat_xyzw = [0.0, 1.0, 0.0, 0.0]     # required (or joints_deg): the TCP orientation
    joints_deg = [0, -30, 60, 0, 60, 0]  # instead of position_m + quat_xyzw: the joints (deg, one per
                                         # joint of the robot); the TCP pose there by FK
    tolerance_m = 0.005
    tolerance_deg = 2.0
    dwell_s = 0.0
    motion = "free"                      # free | linear (not allowed on the first target)
    zone_m = 0.0                         # blend radius through the target (0: exact stop; not on the
                                         # first target); a target with a dwell, a linear one or one
                                         # before a linear one, and the last, stay exact stops
    speed_mm_s = 50.0                    # linear targets only: the TCP speed of the move into it
                                         # (default: as fast as the joint limits allow)
    [tool]
    tcp_position_m = [0.0, 0.0, 0.12]    # the TCP in the tool link frame; default 0
    tcp_quat_xyzw = [0.0, 0.0, 0.0, 1.0]
    capsules = [{ p0_m = [0, 0, 0], p1_m = [0, 0, 0.1], radius_m = 0.03 }]   # tool link frame
    mesh = "gripper.stl"                 # instead of capsules: a mesh in the tool link frame
    mesh_scale = 1.0                     # one number or [sx, sy, sz]; default 1

A linear first target is refused: a linear move follows the line from the previous target, and
the start pose differs between robots. The base must be upright (a rotation about z only, to
1e-6 on the normalised quaternion's x and y) because the floor check runs in the robot base
frame as a plane z = const.

The tables are dataclasses below (`_FileKeys` and the ones it holds), read by
`tscli.toml_reader` (unknown keys with a did-you-mean, types, missing keys); a builder per table
checks what spans keys (shape keys, unit quaternions, files) and makes the model's objects.
Every problem found is reported at once: `ProcessError` lists one line per problem,
"FILE: KEY: what is wrong; fix: what to write".
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tscli.errors import TaskspaceError
from tscli.kinematics.rotations_np import unit_quat_problem
from tscli.simulate.model import (DEFAULT_TOLERANCE_DEG, DEFAULT_TOLERANCE_M, IDENTITY, ObstacleEntry, Process, Quat,
                                  RobotPlacement, Target, ToolSpec, Vec3)
from tscli.toml_reader import INVALID, Problem, TomlReader, field_example, key, toml_value


SHAPES = ("box", "sphere", "cylinder", "mesh")
MOTIONS = ("free", "linear")
UPRIGHT_TOLERANCE = 1e-6
"""Largest |x| and |y| of a normalised base quaternion still taken as a rotation about z."""

SHAPE_KEYS = {"box": ("size_m",), "sphere": ("radius_m",), "cylinder": ("radius_m", "length_m"),
              "mesh": ("file", "scale")}
"""Keys that belong to one shape (required ones: all but `scale`)."""

_QUAT = "[0.0, 0.0, 0.0, 1.0] (x, y, z, w; the identity)"


# The file's tables as written (`tscli.toml_reader` reads them; the builders below check what spans
# keys and turn them into the model's objects). Field order is the order problems are reported in.

@dataclass(kw_only=True)
class _ObstacleKeys:
    name: str = key(nonempty=True, example='"wall"')
    shape: Literal[SHAPES] = key(noun="shape", example='"box"')  # type: ignore[valid-type]
    position_m: Vec3 = key(example="[0.5, 0.0, 0.3]")
    quat_xyzw: Quat = key(IDENTITY, example=_QUAT)
    size_m: Vec3 | None = key(None, bound=">0", example="[0.1, 0.2, 0.3]")
    radius_m: float | None = key(None, bound=">0", example="0.05")
    length_m: float | None = key(None, bound=">0", example="0.3")
    file: str | None = key(None, nonempty=True, example='"part.stl"')
    scale: Any = 1.0


@dataclass(kw_only=True)
class _CellKeys:
    floor_z_m: float = key(0.0, example="0.0")
    scene: str | None = key(None, nonempty=True, example='"guard.scene"')
    obstacles: list[_ObstacleKeys] = key(factory=list)


@dataclass(kw_only=True)
class _RobotKeys:
    id: str = key(nonempty=True, example='"crx10ia"')
    base_position_m: Vec3 = key((0.0, 0.0, 0.0), example="[0.0, 0.0, 0.0]")
    base_quat_xyzw: Quat = key(IDENTITY, example=_QUAT)
    start_joints_deg: tuple[float, ...] = key(
        (), example="[0, 0, 0, 0, -90, 0] (one per joint), or [] for the pack's home")


@dataclass(kw_only=True)
class _TargetKeys:
    name: str = key(nonempty=True, example='"pick"')
    position_m: Vec3 | None = key(None, example="[0.5, 0.0, 0.3]")
    quat_xyzw: Quat | None = key(None, example=_QUAT)
    joints_deg: tuple[float, ...] | None = key(None, nonempty=True,
                                               example="[0, -30, 60, 0, 60, 0] (one per joint of the robot)")
    tolerance_m: float = key(DEFAULT_TOLERANCE_M, bound=">0")
    tolerance_deg: float = key(DEFAULT_TOLERANCE_DEG, bound=">0")
    dwell_s: float = key(0.0, bound=">=0")
    motion: Literal[MOTIONS] = key("free", noun="motion")  # type: ignore[valid-type]
    zone_m: float = key(0.0, bound=">=0", example="0.05")
    speed_mm_s: float | None = key(None, bound=">0", example="50.0")


@dataclass(kw_only=True)
class _CapsuleKeys:
    p0_m: Vec3 = key(example="[0.0, 0.0, 0.0]")
    p1_m: Vec3 = key(example="[0.0, 0.0, 0.1]")
    radius_m: float = key(bound=">0", example="0.05")


@dataclass(kw_only=True)
class _ToolKeys:
    tcp_position_m: Vec3 = key((0.0, 0.0, 0.0), example="[0.0, 0.0, 0.1]")
    tcp_quat_xyzw: Quat = key(IDENTITY, example=_QUAT)
    capsules: list[_CapsuleKeys] | None = None
    mesh: str | None = key(None, nonempty=True, example='"gripper.stl"')
    mesh_scale: Any = 1.0


@dataclass(kw_only=True)
class _FileKeys:
    name: str | None = key(None, nonempty=True, example='"pick"')
    cell: _CellKeys = key(factory=_CellKeys)
    robots: list[_RobotKeys] = key(factory=list)
    targets: list[_TargetKeys] = key(factory=list)
    tool: _ToolKeys | None = None


_TABLES = {"": _FileKeys, "cell": _CellKeys, "cell.obstacles": _ObstacleKeys, "robots": _RobotKeys,
           "targets": _TargetKeys, "tool": _ToolKeys, "tool.capsules": _CapsuleKeys}
"""Every table of the file by name, for "'key' belongs in [table]"."""


class ProcessError(TaskspaceError):
    """A process file is invalid; the message lists every problem, one line each.

    Attributes:
        problems: the problem lines (file, key, what is wrong, fix), in the order found.
    """

    def __init__(self, message: str, problems: list[str] | None = None) -> None:
        super().__init__(message)
        self.problems = list(problems) if problems is not None else [message]


def _elsewhere(table: str, name: str) -> str | None:
    """The fix for a key of another table of the process file."""
    home = next((t for t, cls in _TABLES.items() if t != table and name in {f.name for f in fields(cls)}), None)
    if home is None:
        return None
    return f"'{name}' belongs in [{home}]" if home else f"'{name}' belongs at the top of the file"


def _unit(r: TomlReader, quat: Quat | None, raw: dict[str, Any], name: str, path: str) -> Quat | None:
    """A quaternion read as 4 numbers, refused unless unit (`taskspace ik`'s rule), normalised; the
    default (the key left out) as it is."""
    if name not in raw or quat is None:
        return quat
    norm = math.sqrt(sum(v * v for v in quat))
    if not norm > 1e-9:
        r.problem(f"{path}.{name}", f"must be 4 numbers (x, y, z, w) with non-zero norm, got {toml_value(raw[name])}",
                  f"write {name} = {_QUAT}")
        return None
    problem = unit_quat_problem(quat)
    if problem is not None:
        r.problem(f"{path}.{name}", f"= {toml_value(raw[name])} {problem}",
                  "give a unit quaternion (x, y, z, w): divide each number by the norm")
        return None
    return tuple(v / norm for v in quat)  # type: ignore[return-value]


def _scale(r: TomlReader, value: Any, path: str) -> Vec3 | None:
    """One positive number or three (default 1)."""
    def positive(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0

    if positive(value):
        return (float(value),) * 3
    if isinstance(value, list) and len(value) == 3 and all(positive(v) for v in value):
        return tuple(float(v) for v in value)  # type: ignore[return-value]
    r.problem(path, f"must be one positive number or 3, got {toml_value(value)}",
              f"write {path.rsplit('.', 1)[-1]} = 0.001 (millimetres to metres) or [1.0, 1.0, 2.0]")
    return None


def _file(r: TomlReader, folder: Path, name: str, path: str, what: str) -> Path | None:
    """A file named relative to the process file's folder (or absolute) that exists."""
    resolved = Path(name) if Path(name).is_absolute() else folder / name
    if not resolved.is_file():
        r.problem(path, f"{what} '{name}' not found (looked for {resolved.resolve()})",
                  "give its path relative to the process file's folder, or an absolute path")
        return None
    return resolved


def _mesh(r: TomlReader, folder: Path, name: str, path: str, scale: Vec3 | None
          ) -> tuple[np.ndarray, np.ndarray] | None:
    """A mesh file's triangles (V, 3) float64 scaled, (F, 3) int64, both read-only."""
    resolved = _file(r, folder, name, path, "mesh file")
    if resolved is None or scale is None:
        return None
    got = read_mesh_file(resolved)
    if isinstance(got, str):
        r.problem(path, f"cannot read mesh '{name}': {got}", "give an STL, OBJ, PLY or DAE file with triangles")
        return None
    vertices, faces = got
    vertices = vertices * np.asarray(scale)
    vertices.flags.writeable = False
    return vertices, faces


def read_mesh_file(path: Path) -> tuple[np.ndarray, np.ndarray] | str:
    """All triangles of a mesh file (file units) as (V, 3) float64 and (F, 3) int64 (read-only), or
    what is wrong with it (a string)."""
    import trimesh  # imported here: reading a process without meshes needs no trimesh

    if path.suffix.lower() == ".dae":
        import importlib.util
        if importlib.util.find_spec("collada") is None:
            return "COLLADA (.dae) needs the Python package pycollada (pip install pycollada)"
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        return f"{type(exc).__name__}: {exc}"
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        return "it has no triangles"
    vertices = np.array(mesh.vertices, dtype=np.float64)
    faces = np.array(mesh.faces, dtype=np.int64)
    if not np.isfinite(vertices).all():
        return "it has non-finite vertices"
    faces.flags.writeable = False
    return vertices, faces


def _obstacle(r: TomlReader, k: _ObstacleKeys, raw: dict[str, Any], path: str, folder: Path,
              shown: str) -> ObstacleEntry | Any:
    own = SHAPE_KEYS[k.shape]
    have = " and ".join(name for name in own if name != "scale")
    for name in dict.fromkeys(n for names in SHAPE_KEYS.values() for n in names):
        if name in raw and name not in own:
            others = " or ".join(f'"{s}"' for s, names in SHAPE_KEYS.items() if name in names)
            r.problem(f"{path}.{name}", f"a {k.shape} has no {name} (a {k.shape} takes {have})",
                      f"remove {name}, or set shape = {others}")
    for name in own:
        if name != "scale" and name not in raw:
            r.missing(f"{path}.{name}", field_example(_ObstacleKeys, name), "[[cell.obstacles]]")
    quat = _unit(r, k.quat_xyzw, raw, "quat_xyzw", path)
    mesh = None
    if k.shape == "mesh" and k.file is not None:
        mesh = _mesh(r, folder, k.file, f"{path}.file", _scale(r, k.scale, f"{path}.scale"))
    required = {"box": k.size_m, "sphere": k.radius_m, "cylinder": k.radius_m if k.length_m is not None else None,
                "mesh": mesh}
    if quat is None or required[k.shape] is None:
        return INVALID
    return ObstacleEntry(
        name=k.name, shape=k.shape, position_m=k.position_m, quat_xyzw=quat, size_m=k.size_m,
        radius_m=k.radius_m or 0.0, length_m=k.length_m or 0.0,
        mesh_vertices=mesh[0] if mesh else None, mesh_faces=mesh[1] if mesh else None, source=f"{shown} {path}",
    )


def _robot(r: TomlReader, k: _RobotKeys, raw: dict[str, Any], path: str) -> RobotPlacement | Any:
    quat = _unit(r, k.base_quat_xyzw, raw, "base_quat_xyzw", path)
    if quat is not None and max(abs(quat[0]), abs(quat[1])) > UPRIGHT_TOLERANCE:
        r.problem(f"{path}.base_quat_xyzw",
                  f"= {toml_value(raw['base_quat_xyzw'])} tilts the base (not a rotation about z only)",
                  "give a rotation about z, [0.0, 0.0, sin(yaw/2), cos(yaw/2)]: the robot stands upright, as the "
                  "floor check runs in the robot base frame")
        quat = None
    if quat is None:
        return INVALID
    return RobotPlacement(k.id, k.base_position_m, quat, k.start_joints_deg or None)


def _target(r: TomlReader, k: _TargetKeys, raw: dict[str, Any], path: str) -> Target | Any:
    quat = k.quat_xyzw
    if "joints_deg" in raw:
        for name in ("position_m", "quat_xyzw"):
            if name in raw:
                r.problem(f"{path}.{name}", "a target has joints_deg and a pose",
                          f"give either joints_deg or position_m + quat_xyzw: remove {name} or joints_deg")
        position = quat = None
    else:
        for name in ("position_m", "quat_xyzw"):
            if name not in raw:
                r.missing(f"{path}.{name}", field_example(_TargetKeys, name), "[[targets]]")
        position, quat = k.position_m, _unit(r, k.quat_xyzw, raw, "quat_xyzw", path)
    motion = k.motion
    if motion == "linear" and path == "targets[0]":
        r.problem(f"{path}.motion", "the first target cannot be linear (a linear move follows the line from the "
                  "previous target)", 'write motion = "free" for the first target')
    if k.zone_m and path == "targets[0]":
        r.problem(f"{path}.zone_m", f"= {toml_value(raw['zone_m'])} on the first target (a zone blends the move "
                  "into a target with the move out of it; the first move starts at rest)",
                  "remove zone_m from the first target, or write zone_m = 0.0")
    if k.speed_mm_s is not None and raw.get("motion", "free") == "free":
        r.problem(f"{path}.speed_mm_s", "a TCP speed on a free target (a free move runs as fast as the joint limits "
                  "allow; only a linear move has a TCP speed)",
                  'write motion = "linear" to move the TCP along the line at that speed, or remove speed_mm_s')
    if k.joints_deg is None and None in (position, quat):
        return INVALID
    return Target(k.name, position, quat, k.tolerance_m, k.tolerance_deg, k.dwell_s, motion,  # type: ignore[arg-type]
                  k.joints_deg, k.zone_m, k.speed_mm_s)


def _tool(r: TomlReader, k: _ToolKeys, raw: dict[str, Any], path: str, folder: Path) -> ToolSpec | Any:
    ok = True
    if "capsules" in raw and "mesh" in raw:
        r.problem("tool.mesh", "[tool] has both capsules and mesh", "keep one of them")
        ok = False
    if "mesh_scale" in raw and "mesh" not in raw:
        r.problem("tool.mesh_scale", "mesh_scale without a mesh", 'add mesh = "gripper.stl", or remove mesh_scale')
        ok = False
    if raw.get("capsules") == []:
        r.problem("tool.capsules", "is empty",
                  "write capsules = [{ p0_m = [0, 0, 0], p1_m = [0, 0, 0.1], radius_m = 0.03 }], or remove it")
        ok = False
    capsules = tuple((c.p0_m, c.p1_m, c.radius_m) for c in k.capsules) if k.capsules else None
    mesh = None
    if k.mesh is not None:
        mesh = _mesh(r, folder, k.mesh, "tool.mesh", _scale(r, k.mesh_scale, "tool.mesh_scale"))
        ok = ok and mesh is not None
    quat = _unit(r, k.tcp_quat_xyzw, raw, "tcp_quat_xyzw", path)
    if not ok or quat is None:
        return INVALID
    return ToolSpec(k.tcp_position_m, quat, capsules, mesh[0] if mesh else None, mesh[1] if mesh else None)


def _unique(r: TomlReader, names: list[tuple[str, str, str]], what: str, fix: str) -> None:
    """Report every (name, key, origin) whose name an earlier one already has."""
    first: dict[str, str] = {}
    for name, where, origin in names:
        if name in first:
            r.problem(where, f"{what} '{name}' is used twice (first by {first[name]})", fix)
        else:
            first[name] = origin


def _items(value: Any) -> list[dict[str, Any]]:
    """The tables of an array of tables as written (nothing where it is not one)."""
    return [item for item in value if isinstance(item, dict)] if isinstance(value, list) else []


def _raise(problems: list[Problem], shown: str) -> None:
    if not problems:
        return
    lines = [p.line(shown) for p in problems]
    count = f"{len(lines)} problem" + ("s" if len(lines) > 1 else "")
    raise ProcessError(f"invalid process file {shown} ({count}):\n" + "\n".join(lines), lines)


SCENE_YAML_SUFFIXES = (".yaml", ".yml")
"""`[cell] scene` files with these suffixes are MoveIt PlanningScene YAML; others `.scene` text."""


def _scene_entries(scene: Path, shown: str) -> list[ObstacleEntry]:
    """The obstacle entries of a `.scene` text file or a PlanningScene YAML (SceneError if bad).

    A YAML scene whose allowed-collision matrix lets an object touch robot links is refused:
    simulate checks every obstacle against every link, so it would call that contact a collision.
    """
    from tscli.simulate.moveit_scene import SceneError, read_moveit_scene
    from tscli.simulate.moveit_yaml import read_planning_scene

    if scene.suffix.lower() not in SCENE_YAML_SUFFIXES:
        return read_moveit_scene(scene, display=shown)
    planning = read_planning_scene(scene, display=shown)
    if planning.allowed:
        obj, links = next(iter(planning.allowed.items()))
        raise SceneError(shown, 0, f"allowed_collision_matrix: lets object {obj!r} touch {', '.join(links)}"
                                   + (f" (and {len(planning.allowed) - 1} more objects)" if len(planning.allowed) > 1
                                      else ""),
                         "simulate checks every obstacle against every robot link; set those entries to false, "
                         "or move the object clear of the robot")
    return list(planning.entries)


def load_process(path: str | Path) -> Process:
    """Read and check a process file (layout in the module docstring).

    Mesh files and the scene file (`.scene` text, or `.yaml`/`.yml` PlanningScene) are read
    relative to the process file's folder.

    Raises:
        ProcessError: listing every problem, one line each ("FILE: KEY: problem; fix: ...");
            a file that is missing or is not valid TOML gives one line (with the parser's line
            and column).
    """
    from tscli.simulate.moveit_scene import SceneError

    path = Path(path)
    shown = str(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        line = f"{shown}: process file not found; fix: give the path of an existing .toml process file"
        raise ProcessError(line) from None
    except (OSError, UnicodeDecodeError) as exc:
        line = f"{shown}: cannot be read as UTF-8 text ({type(exc).__name__}: {exc}); fix: give a TOML text file"
        raise ProcessError(line) from None
    except tomllib.TOMLDecodeError as exc:
        line = f"{shown}: not valid TOML ({exc}); fix: correct the syntax at that line and column"
        raise ProcessError(line) from None
    folder = path.parent
    r = TomlReader(missing="is missing", elsewhere=_elsewhere, builders={
        _ObstacleKeys: partial(_obstacle, folder=folder, shown=shown), _RobotKeys: _robot, _TargetKeys: _target,
        _ToolKeys: partial(_tool, folder=folder)})
    keys = r.table(doc, _FileKeys, "", "")
    raw_cell = doc.get("cell") if isinstance(doc.get("cell"), dict) else {}
    obstacles: list[ObstacleEntry] = list(keys.cell.obstacles)
    names: list[tuple[str, str, str]] = []  # (name, key it is reported at, where it came from)
    for i, item in enumerate(_items(raw_cell.get("obstacles"))):
        if isinstance(item.get("name"), str):
            names.append((item["name"], f"cell.obstacles[{i}].name", f"cell.obstacles[{i}]"))
    if keys.cell.scene is not None:
        scene = _file(r, folder, keys.cell.scene, "cell.scene", "scene file")
        if scene is not None:
            try:
                entries = _scene_entries(scene, keys.cell.scene)
            except SceneError as exc:
                r.problem("cell.scene", f"{exc.path}" + (f" line {exc.line}" if exc.line else "") + f": {exc.what}",
                          exc.fix)
            else:
                obstacles.extend(entries)
                names.extend((e.name, "cell.scene", e.source) for e in entries)
    _unique(r, names, "obstacle", "give every obstacle its own name (a .scene file's are OBJECT/INDEX)")
    _unique(r, [(item["id"], f"robots[{i}].id", f"robots[{i}]") for i, item in enumerate(_items(doc.get("robots")))
                if isinstance(item.get("id"), str)], "robot id",
            "list each robot once (to compare placements of one robot, use --place)")
    if "targets" not in doc or doc["targets"] == []:
        r.problem("targets", "the process has no targets",
                  'add at least one [[targets]] with name, position_m and quat_xyzw (or joints_deg)')
    targets = _items(doc.get("targets"))
    _unique(r, [(item["name"], f"targets[{i}].name", f"targets[{i}]") for i, item in enumerate(targets)
                if isinstance(item.get("name"), str)], "target", "give every target its own name")
    _raise(r.problems, shown)
    return Process(name=path.stem if keys.name is None else keys.name, source=path, floor_z_m=keys.cell.floor_z_m,
                   obstacles=tuple(obstacles), robots=tuple(keys.robots), targets=tuple(keys.targets), tool=keys.tool)
