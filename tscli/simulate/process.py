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

Every problem found is reported at once: `ProcessError` lists one line per problem,
"FILE: KEY: what is wrong; fix: what to write", unknown keys with a did-you-mean.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from tscli.errors import TaskspaceError
from tscli.kinematics.rotations_np import unit_quat_problem
from tscli.simulate.model import (DEFAULT_TOLERANCE_DEG, DEFAULT_TOLERANCE_M, IDENTITY, ObstacleEntry, Process, Quat,
                                  RobotPlacement, Target, ToolSpec, Vec3)
from tscli.recipe.problem import Problem
from tscli.recipe.toml_text import toml_value

SHAPES = ("box", "sphere", "cylinder", "mesh")
MOTIONS = ("free", "linear")
UPRIGHT_TOLERANCE = 1e-6
"""Largest |x| and |y| of a normalised base quaternion still taken as a rotation about z."""

TOP_KEYS = ("name", "cell", "robots", "targets", "tool")
CELL_KEYS = ("floor_z_m", "scene", "obstacles")
OBSTACLE_KEYS = ("name", "shape", "size_m", "radius_m", "length_m", "file", "scale", "position_m", "quat_xyzw")
SHAPE_KEYS = {"box": ("size_m",), "sphere": ("radius_m",), "cylinder": ("radius_m", "length_m"),
              "mesh": ("file", "scale")}
"""Keys that belong to one shape (required ones: all but `scale`)."""
ROBOT_KEYS = ("id", "base_position_m", "base_quat_xyzw", "start_joints_deg")
TARGET_KEYS = ("name", "position_m", "quat_xyzw", "joints_deg", "tolerance_m", "tolerance_deg", "dwell_s", "motion",
               "zone_m", "speed_mm_s")
TOOL_KEYS = ("tcp_position_m", "tcp_quat_xyzw", "capsules", "mesh", "mesh_scale")
CAPSULE_KEYS = ("p0_m", "p1_m", "radius_m")
_TABLES = {"": TOP_KEYS, "cell": CELL_KEYS, "cell.obstacles[]": OBSTACLE_KEYS, "robots[]": ROBOT_KEYS,
           "targets[]": TARGET_KEYS, "tool": TOOL_KEYS, "tool.capsules[]": CAPSULE_KEYS}
_EXAMPLES = {
    "position_m": "[0.5, 0.0, 0.3]", "base_position_m": "[0.0, 0.0, 0.0]", "tcp_position_m": "[0.0, 0.0, 0.1]",
    "p0_m": "[0.0, 0.0, 0.0]", "p1_m": "[0.0, 0.0, 0.1]", "size_m": "[0.1, 0.2, 0.3]",
    "quat_xyzw": "[0.0, 0.0, 0.0, 1.0]", "base_quat_xyzw": "[0.0, 0.0, 0.0, 1.0]",
    "tcp_quat_xyzw": "[0.0, 0.0, 0.0, 1.0]", "radius_m": "0.05", "length_m": "0.3", "tolerance_m": "0.005",
    "tolerance_deg": "2.0", "dwell_s": "0.0", "floor_z_m": "0.0", "scale": "0.001", "mesh_scale": "0.001",
    "name": '"pick"', "id": '"crx10ia"', "shape": '"box"', "file": '"part.stl"', "mesh": '"gripper.stl"',
    "scene": '"guard.scene"', "motion": '"free"', "start_joints_deg": "[0, 0, 0, 0, -90, 0]",
    "joints_deg": "[0, -30, 60, 0, 60, 0]", "zone_m": "0.05", "speed_mm_s": "50.0",
}


class ProcessError(TaskspaceError):
    """A process file is invalid; the message lists every problem, one line each.

    Attributes:
        problems: the problem lines (file, key, what is wrong, fix), in the order found.
    """

    def __init__(self, message: str, problems: list[str] | None = None) -> None:
        super().__init__(message)
        self.problems = list(problems) if problems is not None else [message]


_MISSING = object()


def _article(noun: str) -> str:
    return ("an " if noun[:1] in "aeiou" else "a ") + noun


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, dict):
        return "table"
    if isinstance(value, list):
        return "list"
    return type(value).__name__


def _leaf(path: str) -> str:
    return path.rsplit(".", 1)[-1]


def _example(path: str) -> str:
    leaf = _leaf(path)
    return f"{leaf} = {_EXAMPLES.get(leaf, '...')}"


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class _Reader:
    """Typed reads of TOML values that record problems instead of raising."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.problems: list[Problem] = []

    def problem(self, key: str, message: str, fix: str) -> None:
        self.problems.append(Problem(key, message, fix))

    def keys(self, table: dict[str, Any], path: str, kind: str) -> None:
        """Report keys of `table` (at `path`, of table kind `kind` in _TABLES) that it does not have."""
        valid = _TABLES[kind]
        for key in table:
            if key in valid:
                continue
            where = f"{path}.{key}" if path else key
            close = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
            if close:
                fix = f"did you mean '{close[0]}'?"
            else:
                homes = [name for name, keys in _TABLES.items() if key in keys and name != kind]
                if homes:
                    home = homes[0].replace("[]", "")
                    fix = f"'{key}' belongs in [{home}]" if home else f"'{key}' belongs at the top of the file"
                else:
                    shown = ", ".join(valid)
                    fix = f"remove it; valid keys{f' in [{path}]' if path else ''}: {shown}"
            self.problem(where, "unknown key", fix)

    def table(self, value: Any, path: str) -> dict[str, Any] | None:
        if isinstance(value, dict):
            return value
        self.problem(path, f"expected a table, got {_article(_kind(value))} {toml_value(value)}",
                     f"write [{path}] as a table of keys")
        return None

    def tables(self, value: Any, path: str) -> list[dict[str, Any]]:
        """An array of tables (`[[path]]`); non-table items are reported and skipped."""
        if isinstance(value, dict):
            self.problem(path, "expected an array of tables, got a single table",
                         f"write [[{path}]] (two brackets) before each entry")
            return []
        if not isinstance(value, list):
            self.problem(path, f"expected an array of tables, got {_article(_kind(value))} {toml_value(value)}",
                         f"write [[{path}]] (two brackets) before each entry")
            return []
        out = []
        for i, item in enumerate(value):
            if isinstance(item, dict):
                out.append(item)
            else:
                self.problem(f"{path}[{i}]", f"expected a table, got {_article(_kind(item))} {toml_value(item)}",
                             f"write [[{path}]] followed by its keys")
        return out if len(out) == len(value) else []

    def string(self, table: dict[str, Any], key: str, path: str, default: Any = _MISSING) -> str | None:
        value = table.get(key, _MISSING)
        if value is _MISSING:
            if default is _MISSING:
                self.problem(path, "is missing", f"add {_example(path)}")
                return None
            return default
        if not isinstance(value, str) or not value.strip():
            got = "an empty string" if isinstance(value, str) else f"{_article(_kind(value))} {toml_value(value)}"
            self.problem(path, f"expected a non-empty string, got {got}", f"write {_example(path)}")
            return None
        return value

    def number(self, table: dict[str, Any], key: str, path: str, default: Any = _MISSING,
               minimum: str = "") -> float | None:
        """A finite number; minimum "" (any), ">0" or ">=0"."""
        value = table.get(key, _MISSING)
        if value is _MISSING:
            if default is _MISSING:
                self.problem(path, "is missing", f"add {_example(path)}")
                return None
            return default
        if not _is_number(value):
            self.problem(path, f"expected a number, got {_article(_kind(value))} {toml_value(value)}",
                         f"write {_example(path)}")
            return None
        if not math.isfinite(value):
            self.problem(path, f"= {toml_value(value)} is not a finite number", f"write {_example(path)}")
            return None
        if (minimum == ">0" and value <= 0) or (minimum == ">=0" and value < 0):
            bound = "> 0" if minimum == ">0" else ">= 0"
            self.problem(path, f"= {toml_value(value)} must be {bound}", f"write {_example(path)}")
            return None
        return float(value)

    def vector(self, table: dict[str, Any], key: str, path: str, n: int, default: Any = _MISSING,
               positive: bool = False) -> tuple[float, ...] | None:
        value = table.get(key, _MISSING)
        if value is _MISSING:
            if default is _MISSING:
                self.problem(path, "is missing", f"add {_example(path)}")
                return None
            return default
        what = f"{n} {'positive ' if positive else ''}finite numbers"
        ok = (isinstance(value, list) and len(value) == n and all(_is_number(v) for v in value)
              and all(math.isfinite(v) for v in value) and (not positive or all(v > 0 for v in value)))
        if not ok:
            self.problem(path, f"must be {what}, got {toml_value(value)}", f"write {_example(path)}")
            return None
        return tuple(float(v) for v in value)

    def quaternion(self, table: dict[str, Any], key: str, path: str, default: Any = _MISSING) -> Quat | None:
        """A unit quaternion x y z w (norm 1 within QUAT_NORM_TOLERANCE, `taskspace ik`'s rule),
        normalised; another norm is a problem."""
        value = table.get(key, _MISSING)
        if value is _MISSING:
            if default is _MISSING:
                self.problem(path, "is missing", f"add {_example(path)} (x, y, z, w; the identity)")
                return None
            return default
        ok = (isinstance(value, list) and len(value) == 4 and all(_is_number(v) for v in value)
              and all(math.isfinite(v) for v in value))
        norm = math.sqrt(sum(v * v for v in value)) if ok else 0.0
        if not ok or not norm > 1e-9:
            self.problem(path, f"must be 4 numbers (x, y, z, w) with non-zero norm, got {toml_value(value)}",
                         f"write {_example(path)} (x, y, z, w; the identity)")
            return None
        problem = unit_quat_problem(value)
        if problem is not None:
            self.problem(path, f"= {toml_value(value)} {problem}",
                         "give a unit quaternion (x, y, z, w): divide each number by the norm")
            return None
        return tuple(float(v) / norm for v in value)  # type: ignore[return-value]

    def scale(self, table: dict[str, Any], key: str, path: str) -> Vec3 | None:
        """One positive number or three (default 1)."""
        value = table.get(key, 1.0)
        if _is_number(value) and math.isfinite(value) and value > 0:
            return (float(value),) * 3
        if (isinstance(value, list) and len(value) == 3 and all(_is_number(v) and math.isfinite(v) and v > 0
                                                                for v in value)):
            return tuple(float(v) for v in value)  # type: ignore[return-value]
        self.problem(path, f"must be one positive number or 3, got {toml_value(value)}",
                     f"write {_leaf(path)} = 0.001 (millimetres to metres) or [1.0, 1.0, 2.0]")
        return None

    def file(self, table: dict[str, Any], key: str, path: str, what: str) -> Path | None:
        """A file named relative to the process file's folder (or absolute) that exists."""
        name = self.string(table, key, path)
        if name is None:
            return None
        resolved = Path(name) if Path(name).is_absolute() else self.folder / name
        if not resolved.is_file():
            resolved = resolved.resolve()
            self.problem(path, f"{what} '{name}' not found (looked for {resolved})",
                         "give its path relative to the process file's folder, or an absolute path")
            return None
        return resolved

    def mesh(self, table: dict[str, Any], key: str, path: str, scale: Vec3 | None
             ) -> tuple[np.ndarray, np.ndarray] | None:
        """A mesh file's triangles (V, 3) float64 scaled, (F, 3) int64, both read-only."""
        resolved = self.file(table, key, path, "mesh file")
        if resolved is None or scale is None:
            return None
        got = read_mesh_file(resolved)
        if isinstance(got, str):
            self.problem(path, f"cannot read mesh '{table[key]}': {got}",
                         "give an STL, OBJ, PLY or DAE file with triangles")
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


def _obstacle(r: _Reader, table: dict[str, Any], path: str, source: str) -> ObstacleEntry | None:
    r.keys(table, path, "cell.obstacles[]")
    name = r.string(table, "name", f"{path}.name")
    shape = r.string(table, "shape", f"{path}.shape")
    position = r.vector(table, "position_m", f"{path}.position_m", 3)
    quat = r.quaternion(table, "quat_xyzw", f"{path}.quat_xyzw", IDENTITY)
    if shape is not None and shape not in SHAPES:
        close = difflib.get_close_matches(shape, SHAPES, n=1, cutoff=0.5)
        r.problem(f"{path}.shape", f"'{shape}' is not a shape",
                  f"did you mean '{close[0]}'?" if close else f"write one of {', '.join(SHAPES)}")
        shape = None
    if shape is None:
        return None
    own = SHAPE_KEYS[shape]
    have = " and ".join(k for k in own if k != "scale")
    for key in dict.fromkeys(k for keys in SHAPE_KEYS.values() for k in keys):
        if key in table and key not in own:
            others = " or ".join(f'"{s}"' for s, keys in SHAPE_KEYS.items() if key in keys)
            r.problem(f"{path}.{key}", f"a {shape} has no {key} (a {shape} takes {have})",
                      f"remove {key}, or set shape = {others}")
    size = radius = length = None
    mesh = None
    if shape == "box":
        size = r.vector(table, "size_m", f"{path}.size_m", 3, positive=True)
    if shape in ("sphere", "cylinder"):
        radius = r.number(table, "radius_m", f"{path}.radius_m", minimum=">0")
    if shape == "cylinder":
        length = r.number(table, "length_m", f"{path}.length_m", minimum=">0")
    if shape == "mesh":
        mesh = r.mesh(table, "file", f"{path}.file", r.scale(table, "scale", f"{path}.scale"))
    required = {"box": size, "sphere": radius, "cylinder": radius if length is not None else None, "mesh": mesh}
    if None in (name, position, quat) or required[shape] is None:
        return None
    return ObstacleEntry(
        name=name, shape=shape, position_m=position, quat_xyzw=quat, size_m=size,  # type: ignore[arg-type]
        radius_m=radius or 0.0, length_m=length or 0.0,
        mesh_vertices=mesh[0] if mesh else None, mesh_faces=mesh[1] if mesh else None, source=source,
    )


def _robot(r: _Reader, table: dict[str, Any], path: str) -> RobotPlacement | None:
    r.keys(table, path, "robots[]")
    robot_id = r.string(table, "id", f"{path}.id")
    position = r.vector(table, "base_position_m", f"{path}.base_position_m", 3, (0.0, 0.0, 0.0))
    quat = r.quaternion(table, "base_quat_xyzw", f"{path}.base_quat_xyzw", IDENTITY)
    if quat is not None and max(abs(quat[0]), abs(quat[1])) > UPRIGHT_TOLERANCE:
        r.problem(f"{path}.base_quat_xyzw",
                  f"= {toml_value(table['base_quat_xyzw'])} tilts the base (not a rotation about z only)",
                  "give a rotation about z, [0.0, 0.0, sin(yaw/2), cos(yaw/2)]: the robot stands upright, as the "
                  "floor check runs in the robot base frame")
        quat = None
    joints: tuple[float, ...] | None = None
    value = table.get("start_joints_deg", [])
    if not (isinstance(value, list) and all(_is_number(v) and math.isfinite(v) for v in value)):
        r.problem(f"{path}.start_joints_deg", f"must be a list of finite numbers (degrees), got {toml_value(value)}",
                  "write start_joints_deg = [0, 0, 0, 0, -90, 0] (one per joint), or [] for the pack's home")
        return None
    if value:
        joints = tuple(float(v) for v in value)
    if None in (robot_id, position, quat):
        return None
    return RobotPlacement(robot_id, position, quat, joints)  # type: ignore[arg-type]


def _target(r: _Reader, table: dict[str, Any], path: str, first: bool) -> Target | None:
    r.keys(table, path, "targets[]")
    name = r.string(table, "name", f"{path}.name")
    joints: tuple[float, ...] | None = None
    if "joints_deg" in table:
        position = quat = None
        for key in ("position_m", "quat_xyzw"):
            if key in table:
                r.problem(f"{path}.{key}", "a target has joints_deg and a pose",
                          f"give either joints_deg or position_m + quat_xyzw: remove {key} or joints_deg")
        value = table["joints_deg"]
        if not (isinstance(value, list) and value and all(_is_number(v) and math.isfinite(v) for v in value)):
            r.problem(f"{path}.joints_deg", f"must be a non-empty list of finite numbers (degrees), got "
                      f"{toml_value(value)}", f"write {_example('joints_deg')} (one per joint of the robot)")
        else:
            joints = tuple(float(v) for v in value)
    else:
        position = r.vector(table, "position_m", f"{path}.position_m", 3)
        quat = r.quaternion(table, "quat_xyzw", f"{path}.quat_xyzw")
    tol_m = r.number(table, "tolerance_m", f"{path}.tolerance_m", DEFAULT_TOLERANCE_M, ">0")
    tol_deg = r.number(table, "tolerance_deg", f"{path}.tolerance_deg", DEFAULT_TOLERANCE_DEG, ">0")
    dwell = r.number(table, "dwell_s", f"{path}.dwell_s", 0.0, ">=0")
    motion = r.string(table, "motion", f"{path}.motion", "free")
    if motion is not None and motion not in MOTIONS:
        close = difflib.get_close_matches(motion, MOTIONS, n=1, cutoff=0.5)
        r.problem(f"{path}.motion", f"'{motion}' is not a motion",
                  f"did you mean '{close[0]}'?" if close else 'write motion = "free" or motion = "linear"')
        motion = None
    if motion == "linear" and first:
        r.problem(f"{path}.motion", "the first target cannot be linear (a linear move follows the line from the "
                  "previous target)", 'write motion = "free" for the first target')
        motion = None
    zone = r.number(table, "zone_m", f"{path}.zone_m", 0.0, ">=0")
    if zone and first:
        r.problem(f"{path}.zone_m", f"= {toml_value(table['zone_m'])} on the first target (a zone blends the move "
                  "into a target with the move out of it; the first move starts at rest)",
                  "remove zone_m from the first target, or write zone_m = 0.0")
        zone = None
    speed = r.number(table, "speed_mm_s", f"{path}.speed_mm_s", None, ">0")
    if speed is not None and motion == "free":
        r.problem(f"{path}.speed_mm_s", "a TCP speed on a free target (a free move runs as fast as the joint limits "
                  "allow; only a linear move has a TCP speed)",
                  'write motion = "linear" to move the TCP along the line at that speed, or remove speed_mm_s')
        speed = None
    if "speed_mm_s" in table and speed is None or None in (name, tol_m, tol_deg, dwell, motion, zone) or (
            joints is None and None in (position, quat)):
        return None
    return Target(name, position, quat, tol_m, tol_deg, dwell, motion, joints, zone,  # type: ignore[arg-type]
                  speed)


def _tool(r: _Reader, table: dict[str, Any]) -> ToolSpec | None:
    r.keys(table, "tool", "tool")
    position = r.vector(table, "tcp_position_m", "tool.tcp_position_m", 3, (0.0, 0.0, 0.0))
    quat = r.quaternion(table, "tcp_quat_xyzw", "tool.tcp_quat_xyzw", IDENTITY)
    capsules = None
    mesh = None
    ok = True
    if "capsules" in table and "mesh" in table:
        r.problem("tool.mesh", "[tool] has both capsules and mesh", "keep one of them")
        ok = False
    if "mesh_scale" in table and "mesh" not in table:
        r.problem("tool.mesh_scale", "mesh_scale without a mesh", 'add mesh = "gripper.stl", or remove mesh_scale')
        ok = False
    if "capsules" in table:
        items = r.tables(table["capsules"], "tool.capsules")
        if table["capsules"] == []:
            r.problem("tool.capsules", "is empty",
                      "write capsules = [{ p0_m = [0, 0, 0], p1_m = [0, 0, 0.1], radius_m = 0.03 }], or remove it")
        read = []
        for i, item in enumerate(items):
            path = f"tool.capsules[{i}]"
            r.keys(item, path, "tool.capsules[]")
            p0 = r.vector(item, "p0_m", f"{path}.p0_m", 3)
            p1 = r.vector(item, "p1_m", f"{path}.p1_m", 3)
            radius = r.number(item, "radius_m", f"{path}.radius_m", minimum=">0")
            if None in (p0, p1, radius):
                ok = False
            else:
                read.append((p0, p1, radius))
        capsules = tuple(read) if items and ok else None
        ok = ok and capsules is not None
    if "mesh" in table:
        mesh = r.mesh(table, "mesh", "tool.mesh", r.scale(table, "mesh_scale", "tool.mesh_scale"))
        ok = ok and mesh is not None
    if not ok or None in (position, quat):
        return None
    return ToolSpec(position, quat, capsules,  # type: ignore[arg-type]
                    mesh[0] if mesh else None, mesh[1] if mesh else None)


def _unique(r: _Reader, names: list[tuple[str, str, str]], what: str, fix: str) -> None:
    """Report every (name, key, origin) whose name an earlier one already has."""
    first: dict[str, str] = {}
    for name, key, origin in names:
        if name in first:
            r.problem(key, f"{what} '{name}' is used twice (first by {first[name]})", fix)
        else:
            first[name] = origin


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
    r = _Reader(path.parent)
    r.keys(doc, "", "")
    name = r.string(doc, "name", "name", path.stem)

    cell = r.table(doc.get("cell", {}), "cell") or {}
    r.keys(cell, "cell", "cell")
    floor = r.number(cell, "floor_z_m", "cell.floor_z_m", 0.0)
    obstacles: list[ObstacleEntry] = []
    names: list[tuple[str, str, str]] = []  # (name, key it is reported at, where it came from)
    if "obstacles" in cell:
        for i, item in enumerate(r.tables(cell["obstacles"], "cell.obstacles")):
            where = f"cell.obstacles[{i}]"
            entry = _obstacle(r, item, where, f"{shown} {where}")
            if entry is not None:
                obstacles.append(entry)
            if isinstance(item.get("name"), str):
                names.append((item["name"], f"{where}.name", where))
    if "scene" in cell:
        scene = r.file(cell, "scene", "cell.scene", "scene file")
        if scene is not None:
            try:
                entries = _scene_entries(scene, str(cell["scene"]))
            except SceneError as exc:
                r.problem("cell.scene", f"{exc.path}" + (f" line {exc.line}" if exc.line else "") + f": {exc.what}",
                          exc.fix)
            else:
                obstacles.extend(entries)
                names.extend((e.name, "cell.scene", e.source) for e in entries)
    _unique(r, names, "obstacle", "give every obstacle its own name (a .scene file's are OBJECT/INDEX)")

    robots: list[RobotPlacement] = []
    items = r.tables(doc["robots"], "robots") if "robots" in doc else []
    for i, item in enumerate(items):
        placement = _robot(r, item, f"robots[{i}]")
        if placement is not None:
            robots.append(placement)
    _unique(r, [(item["id"], f"robots[{i}].id", f"robots[{i}]") for i, item in enumerate(items)
                if isinstance(item.get("id"), str)], "robot id",
            "list each robot once (to compare placements of one robot, use --place)")

    targets: list[Target] = []
    items = r.tables(doc["targets"], "targets") if "targets" in doc else []
    if "targets" not in doc or (isinstance(doc["targets"], list) and not doc["targets"]):
        r.problem("targets", "the process has no targets",
                  'add at least one [[targets]] with name, position_m and quat_xyzw (or joints_deg)')
    for i, item in enumerate(items):
        target = _target(r, item, f"targets[{i}]", first=i == 0)
        if target is not None:
            targets.append(target)
    _unique(r, [(item["name"], f"targets[{i}].name", f"targets[{i}]") for i, item in enumerate(items)
                if isinstance(item.get("name"), str)], "target", "give every target its own name")

    tool = None
    if "tool" in doc:
        table = r.table(doc["tool"], "tool")
        tool = _tool(r, table) if table is not None else None

    _raise(r.problems, shown)
    assert name is not None and floor is not None
    return Process(name=name, source=path, floor_z_m=floor, obstacles=tuple(obstacles), robots=tuple(robots),
                   targets=tuple(targets), tool=tool)
