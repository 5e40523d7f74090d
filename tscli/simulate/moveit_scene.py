"""MoveIt `.scene` text files → obstacle entries (`ObstacleEntry`, cell frame).

The format is the one `PlanningScene::saveGeometryToStream` writes and `loadGeometryFromStream`
reads (moveit_core/planning_scene), with each shape as `shapes::saveAsText` writes it
(geometric_shapes/shape_operations). Values are read as a stream of whitespace-separated tokens,
as MoveIt does, so line breaks inside a record do not matter; the first line is the scene name
and an object's id is the rest of its `*` line.

    SCENE NAME
    * OBJECT ID
    [x y z                      object pose (new format only)
     qx qy qz qw]
    SHAPE COUNT
      TYPE                      box | sphere | cylinder | cone | mesh
      DIMENSIONS                box: x y z full sizes; sphere: r; cylinder, cone: r length;
                                mesh: V T, then V lines x y z, then T lines i j k
      x y z                     shape pose (in the object frame)
      qx qy qz qw               unit (norm 1 within 1e-3; refused otherwise)
      r g b a                   colour (ignored)
    [SUBFRAME COUNT             new format only
     NAME x y z qx qy qz qw ...]  (ignored)
    .

The version is told apart as MoveIt does: the line after the first `*` line holds several
values (the object position) in the new format and one (the shape count) in the old one. In the
old format the object pose is the identity, so shape poses are cell poses. An object id that
appears again replaces the earlier object (MoveIt removes it before adding the new shapes).

Each shape becomes one entry named "OBJECT/INDEX" (INDEX counts the object's shapes from 0),
posed at object pose · shape pose. A cone (axis z, centred at its origin, as geometric_shapes
defines it) is enclosed in the cylinder of the same radius and length: conservative, never
smaller. A plane (an unbounded half-space) and any other type are refused with a `SceneError`
naming the file and line.
"""

from __future__ import annotations

import difflib
import math
import re
from pathlib import Path

import numpy as np

from tscli.errors import TaskspaceError
from tscli.kinematics.rotations_np import matrix_to_quat, quat_to_matrix, unit_quat_problem
from tscli.simulate.model import ObstacleEntry

SHAPE_TYPES = ("box", "sphere", "cylinder", "cone", "mesh")
"""Shape type words read from a `.scene` file (a `plane` is refused)."""

_TOKEN = re.compile(r"\s*(\S+)")


class SceneError(TaskspaceError):
    """A `.scene` file cannot be read.

    Attributes:
        path: the file as shown to the user.
        line: 1-based line number of the offending token (0 when the file cannot be opened).
        what: what is wrong there.
        fix: what to do about it.
    """

    def __init__(self, path: str, line: int, what: str, fix: str) -> None:
        where = f"{path}:{line}" if line else path
        super().__init__(f"{where}: {what}; fix: {fix}")
        self.path, self.line, self.what, self.fix = path, line, what, fix


class _Reader:
    """Whitespace tokens of a text with their line numbers; `rest_of_line` for the `*` id lines."""

    def __init__(self, lines: list[str], display: str, first: int) -> None:
        self.lines, self.display = lines, display
        self.index = first - 1  # 0-based index of the current line
        self.rest = lines[self.index] if self.index < len(lines) else ""

    @property
    def line(self) -> int:
        return min(self.index, len(self.lines) - 1) + 1

    def fail(self, what: str, fix: str, line: int | None = None) -> SceneError:
        return SceneError(self.display, self.line if line is None else line, what, fix)

    def token(self, expected: str) -> tuple[str, int]:
        """The next token and its line, or a SceneError saying what was `expected` at the end."""
        while not self.rest.strip():
            self.index += 1
            if self.index >= len(self.lines):
                raise self.fail(f"the file ends where {expected} was expected",
                                "complete the record and end the file with a line '.'")
            self.rest = self.lines[self.index]
        m = _TOKEN.match(self.rest)
        assert m is not None
        self.rest = self.rest[m.end():]
        return m.group(1), self.index + 1

    def rest_of_line(self) -> str:
        text, self.rest = self.rest.strip(), ""
        return text

    def number(self, what: str) -> float:
        text, line = self.token(what)
        try:
            value = float(text)
        except ValueError:
            raise self.fail(f"expected {what} (a number), got '{text}'", "write a decimal number there",
                            line) from None
        if not math.isfinite(value):
            raise self.fail(f"{what} = {text} is not a finite number", "write a finite number", line)
        return value

    def count(self, what: str) -> int:
        text, line = self.token(what)
        if not text.isdigit():
            raise self.fail(f"expected {what} (a whole number ≥ 0), got '{text}'",
                            "write a count such as 1", line)
        return int(text)

    def positive(self, what: str) -> float:
        value = self.number(what)
        if value <= 0.0:
            raise self.fail(f"{what} = {value:g} must be > 0", "give a positive size in metres")
        return value

    def pose(self, what: str) -> np.ndarray:
        """A position line and a quaternion line (x y z w) → (4, 4) float64."""
        pose = np.eye(4)
        pose[:3, 3] = [self.number(f"the {what} position {c}") for c in "xyz"]
        quat = [self.number(f"the {what} quaternion {c}") for c in ("qx", "qy", "qz", "qw")]
        problem = unit_quat_problem(quat)
        if problem is not None:
            raise self.fail(f"the {what} quaternion {' '.join(f'{v:g}' for v in quat)} {problem}",
                            "write a unit quaternion qx qy qz qw, e.g. 0 0 0 1")
        pose[:3, :3] = quat_to_matrix(quat)
        return pose


def _is_new_format(lines: list[str]) -> bool:
    """MoveIt's rule: the line after the first `*` line holds several values (a position)."""
    for i, text in enumerate(lines[1:], start=1):
        if text.lstrip().startswith("*"):
            following = lines[i + 1].split() if i + 1 < len(lines) else []
            return len(following) > 1
    return False


def _shape(reader: _Reader, source: str, name: str, object_pose: np.ndarray) -> ObstacleEntry:
    """One shape record (type, dimensions, pose, colour) as an entry posed in the cell frame."""
    kind, line = reader.token("a shape type (box, sphere, cylinder, cone, mesh)")
    kind = kind.lower()
    size = None
    radius = length = 0.0
    vertices = faces = None
    shape = kind
    note = ""
    if kind == "box":
        size = tuple(reader.positive(f"the box size {c}") for c in "xyz")
    elif kind == "sphere":
        radius = reader.positive("the sphere radius")
    elif kind in ("cylinder", "cone"):
        radius = reader.positive(f"the {kind} radius")
        length = reader.positive(f"the {kind} length")
        if kind == "cone":
            shape, note = "cylinder", ", a cone enclosed in its cylinder"
    elif kind == "mesh":
        n_vertices = reader.count("the mesh vertex count")
        n_faces = reader.count("the mesh triangle count")
        if n_vertices < 3 or n_faces < 1:
            raise reader.fail(f"a mesh needs at least 3 vertices and 1 triangle, got {n_vertices} and {n_faces}",
                              "write the vertex and triangle counts, then the vertices and triangles", line)
        vertices = np.array([[reader.number(f"mesh vertex {i} {c}") for c in "xyz"] for i in range(n_vertices)])
        rows = []
        for i in range(n_faces):
            row = [reader.count(f"mesh triangle {i} index") for _ in range(3)]
            if max(row) >= n_vertices:
                raise reader.fail(f"mesh triangle {i} uses vertex {max(row)} but the mesh has {n_vertices} (0 to "
                                  f"{n_vertices - 1})", "fix the triangle's vertex indices")
            rows.append(row)
        faces = np.array(rows, dtype=np.int64)
        vertices.flags.writeable = False
        faces.flags.writeable = False
    elif kind == "plane":
        raise reader.fail("a plane (an unbounded half-space) is not supported",
                          "replace it with a large thin box; the floor is the process file's [cell] floor_z_m", line)
    else:
        close = difflib.get_close_matches(kind, SHAPE_TYPES, n=1, cutoff=0.6)
        raise reader.fail(f"unknown shape type '{kind}'",
                          f"did you mean '{close[0]}'?" if close else f"use one of {', '.join(SHAPE_TYPES)}", line)
    pose = object_pose @ reader.pose("shape")
    for c in "rgba":
        reader.number(f"the colour {c}")
    return ObstacleEntry(
        name=name, shape=shape, position_m=tuple(float(v) for v in pose[:3, 3]),
        quat_xyzw=matrix_to_quat(pose[:3, :3]), size_m=size, radius_m=radius, length_m=length,
        mesh_vertices=vertices, mesh_faces=faces, source=f"{source} (line {line}{note})",
    )


def read_scene_text(path: str | Path, shown: str, missing_fix: str, unreadable_fix: str) -> str:
    """The UTF-8 text of a scene file; a SceneError naming it as `shown` when it is missing (fix:
    `missing_fix`) or cannot be read as UTF-8 text (fix: `unreadable_fix`)."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(shown, 0, f"file not found ({path.resolve()})", missing_fix) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(shown, 0, f"cannot be read as UTF-8 text ({type(exc).__name__}: {exc})",
                         unreadable_fix) from None


def read_moveit_scene(path: str | Path, display: str | None = None) -> list[ObstacleEntry]:
    """Every shape of a MoveIt `.scene` file as an obstacle entry in the cell frame.

    Args:
        path: the `.scene` file (old or new format, see the module docstring).
        display: how the file is named in errors and entry sources (default: `path` as given).

    Returns:
        entries in file order (objects replaced by a later object of the same id dropped), named
        "OBJECT/INDEX", each with source "FILE object 'OBJECT' shape INDEX (line N)".

    Raises:
        SceneError: the file is missing or unreadable, or a record is malformed (file and line).
    """
    shown = str(path) if display is None else display
    text = read_scene_text(path, shown, "give the .scene file's path relative to the process file's folder",
                           "give a MoveIt .scene text file")
    lines = text.splitlines()
    if not lines:
        raise SceneError(shown, 1, "the file is empty", "write the scene name, the objects and a final line '.'")
    new_format = _is_new_format(lines)
    reader = _Reader(lines, shown, first=2)
    objects: dict[str, list[ObstacleEntry]] = {}
    while True:
        marker, line = reader.token("'*' (a new object) or '.' (the end of the scene)")
        if marker == ".":
            break
        if marker != "*":
            raise reader.fail(f"expected '*' (a new object) or '.' (the end of the scene), got '{marker}'",
                              "start each object with a line '* NAME' and end the file with a line '.'", line)
        object_id = reader.rest_of_line()
        if not object_id:
            raise reader.fail("the object has no name", "write '* NAME'", line)
        object_pose = reader.pose("object") if new_format else np.eye(4)
        count = reader.count(f"the number of shapes of object '{object_id}'")
        entries = [_shape(reader, f"{shown} object '{object_id}' shape {i}", f"{object_id}/{i}", object_pose)
                   for i in range(count)]
        if new_format:
            for _ in range(reader.count(f"the number of subframes of object '{object_id}'")):
                reader.token("a subframe name")
                reader.pose("subframe")
        if entries:
            objects.pop(object_id, None)
            objects[object_id] = entries
    return [entry for entries in objects.values() for entry in entries]
