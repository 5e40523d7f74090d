"""MoveIt YAML: a PlanningScene → obstacle entries, a MotionPlanRequest → start and goal.

These are the ROS messages `moveit_msgs/PlanningScene` and `moveit_msgs/MotionPlanRequest`
written as YAML (as `rostopic echo`, MoveIt's warehouse tools or MotionBenchMaker save them).
Poses (`geometry_msgs/Pose`) may be written as mappings (`position: {x, y, z}`, `orientation:
{x, y, z, w}`) or as lists (`position: [x, y, z]`, `orientation: [x, y, z, w]`).

**PlanningScene** (`read_planning_scene`): `world.collision_objects[]`, each with
- `id`; `header.frame_id` (optional: "", the planning frame, or a `fixed_frame_transforms`
  child frame); `pose` (optional, since MoveIt 1.1: the object's pose, identity when absent);
  `operation` (optional; only ADD, 0, is a scene's content);
- `primitives[]` (`shape_msgs/SolidPrimitive`: `type` box | sphere | cylinder | cone, or their
  numbers 1–4; `dimensions` box [x, y, z] full extents, sphere [radius], cylinder and cone
  [height, radius], axis z, centred) with one `primitive_poses[]` entry each, in the object
  frame;
- `meshes[]` (`shape_msgs/Mesh`: `vertices[]` {x, y, z} or [x, y, z], `triangles[]`
  {vertex_indices: [i, j, k]} or [i, j, k]) with `mesh_poses[]`.
Each shape becomes one `ObstacleEntry` named "ID/INDEX" (primitives first, then meshes),
posed at frame · object pose · shape pose, exactly as `moveit_scene` does for `.scene` files:
a cone is enclosed in the cylinder of the same radius and height (never smaller). Planes are
refused. `fixed_frame_transforms[]` (`geometry_msgs/TransformStamped`: `child_frame_id`,
`transform.translation`, `transform.rotation`, `header.frame_id` the planning frame) name the
frames objects may be given in. `allowed_collision_matrix` (`entry_names`, `entry_values`
rows, `default_entry_names`/`default_entry_values`) is read for the pairs it allows between
a collision object and a name that is not one (a robot link): `PlanningScene.allowed`.

**MotionPlanRequest** (`read_motion_request`): `group_name`; `start_state.joint_state`
(`name`, `position`); `goal_constraints[]`, each either joint constraints (`joint_name`,
`position`) → a joint goal, or a position constraint and an orientation constraint on one
link → a TCP pose target (the position constraint's region centre, `constraint_region.
primitive_poses[0]`, plus `target_point_offset` as the point on the link; the orientation
constraint's `orientation`); `allowed_planning_time`.

Bad files raise `SceneError` with one line naming the file and the key
("scene0001.yaml: world.collision_objects[2].primitives[0].dimensions: ...").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tscli.kinematics.rotations_np import matrix_to_quat, quat_to_matrix
from tscli.simulate.moveit_scene import SceneError, read_scene_text
from tscli.simulate.model import ObstacleEntry

PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
"""`shape_msgs/SolidPrimitive` type numbers; the names are accepted too (any case)."""
DIMENSIONS = {"box": ("x", "y", "z"), "sphere": ("radius",), "cylinder": ("height", "radius"),
              "cone": ("height", "radius")}
ADD = 0
OPERATIONS = {"add": 0, "remove": 1, "append": 2, "move": 3}


@dataclass(frozen=True)
class PlanningScene:
    """A PlanningScene YAML read into obstacle entries.

    Attributes:
        name: the scene's `name` ("" when absent).
        entries: one per shape, in the planning frame, named "ID/INDEX".
        frames: frame name -> (4, 4) pose in the planning frame (the `fixed_frame_transforms`
            children, and "" and the planning frame itself as the identity).
        allowed: object id -> the other names (robot links) the allowed-collision matrix lets
            it touch ("*" for every name, from a default entry).
        robot_model_name: the scene's `robot_model_name` ("" when absent).
    """

    name: str
    entries: tuple[ObstacleEntry, ...]
    frames: dict[str, np.ndarray] = field(default_factory=dict)
    allowed: dict[str, tuple[str, ...]] = field(default_factory=dict)
    robot_model_name: str = ""


@dataclass(frozen=True)
class PoseGoal:
    """A goal from a position and an orientation constraint on one link.

    Attributes:
        link: the constrained link (`link_name`).
        frame: the frame the target is given in (`header.frame_id`, "" when absent).
        position_m: where the point `offset_m` of the link must be (the region's centre).
        quat_xyzw: the link's orientation (unit).
        offset_m: the point on the link (`target_point_offset`), in the link frame.
        tolerance_m: the region's size: a sphere's radius, a box's largest half extent, a
            cylinder's or cone's largest of radius and half height.
        tolerance_rad: the largest `absolute_{x,y,z}_axis_tolerance`.
    """

    link: str
    frame: str
    position_m: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tolerance_m: float = 0.0
    tolerance_rad: float = 0.0


@dataclass(frozen=True)
class Goal:
    """One `goal_constraints[]` entry: joint values (name -> rad or m) and/or a pose goal."""

    joints: dict[str, float] | None = None
    pose: PoseGoal | None = None


@dataclass(frozen=True)
class MotionRequest:
    """A MotionPlanRequest YAML.

    Attributes:
        group: `group_name` ("" when absent).
        start_joints: `start_state.joint_state` name -> position (file order).
        goals: the `goal_constraints`, file order (MoveIt: reaching any one is success).
        planning_time_s: `allowed_planning_time` (None when absent).
        source: the file as named in errors.
    """

    group: str
    start_joints: dict[str, float]
    goals: tuple[Goal, ...]
    planning_time_s: float | None = None
    source: str = ""

    def ordered(self, values: dict[str, float], joint_names, what: str = "start_state.joint_state") -> tuple[float, ...]:
        """`values` in the order of `joint_names` (a pack's joints); names not listed are ignored.

        Raises SceneError naming the file and `what` when one of `joint_names` is missing.
        """
        missing = [name for name in joint_names if name not in values]
        if missing:
            raise SceneError(self.source, 0, f"{what}: no value for joint(s) {', '.join(missing)}",
                             f"give every joint of the robot ({', '.join(joint_names)})")
        return tuple(float(values[name]) for name in joint_names)


# ---------------------------------------------------------------- typed access


class _Doc:
    """Typed access to a parsed YAML document, raising SceneError naming the file and the key."""

    def __init__(self, shown: str) -> None:
        self.shown = shown

    def fail(self, key: str, what: str, fix: str) -> SceneError:
        return SceneError(self.shown, 0, f"{key}: {what}" if key else what, fix)

    def mapping(self, node: Any, key: str) -> dict:
        if not isinstance(node, dict):
            raise self.fail(key, f"expected a mapping, got {_kind(node)}", "see the MoveIt message layout")
        return node

    def sequence(self, node: Any, key: str) -> list:
        if node is None:
            return []
        if not isinstance(node, list):
            raise self.fail(key, f"expected a list, got {_kind(node)}", "write a YAML list (- item, or [a, b])")
        return node

    def number(self, node: Any, key: str) -> float:
        if isinstance(node, bool) or not isinstance(node, (int, float)) or not math.isfinite(node):
            raise self.fail(key, f"expected a finite number, got {node!r}", "write a decimal number")
        return float(node)

    def string(self, node: Any, key: str) -> str:
        if not isinstance(node, str):
            raise self.fail(key, f"expected a string, got {node!r}", "write a name")
        return node

    def vector(self, node: Any, key: str, names: str) -> tuple[float, ...]:
        """A list of len(names) numbers, or a mapping with those keys."""
        if isinstance(node, dict):
            missing = [c for c in names if c not in node]
            if missing:
                raise self.fail(key, f"missing {', '.join(missing)}", f"give {', '.join(names)}")
            return tuple(self.number(node[c], f"{key}.{c}") for c in names)
        if isinstance(node, list):
            if len(node) != len(names):
                raise self.fail(key, f"expected {len(names)} numbers ({' '.join(names)}), got {len(node)}",
                                f"write [{', '.join(names)}]")
            return tuple(self.number(v, f"{key}[{i}]") for i, v in enumerate(node))
        raise self.fail(key, f"expected [{', '.join(names)}] or a mapping, got {_kind(node)}",
                        f"write [{', '.join(names)}]")

    def pose(self, node: Any, key: str) -> np.ndarray:
        """A geometry_msgs/Pose (position and orientation both optional) as (4, 4)."""
        node = self.mapping(node, key)
        out = np.eye(4)
        if "position" in node:
            out[:3, 3] = self.vector(node["position"], f"{key}.position", "xyz")
        if "orientation" in node:
            out[:3, :3] = self.rotation(node["orientation"], f"{key}.orientation")
        return out

    def rotation(self, node: Any, key: str) -> np.ndarray:
        quat = self.vector(node, key, "xyzw")
        if not np.linalg.norm(quat) > 1e-9:
            raise self.fail(key, "the quaternion is 0 0 0 0", "write a unit quaternion [x, y, z, w], e.g. [0, 0, 0, 1]")
        return quat_to_matrix(quat)


def _kind(node: Any) -> str:
    return "nothing" if node is None else f"{type(node).__name__} {node!r}"[:60]


def _load(path: str | Path, display: str | None, what: str) -> tuple[Any, _Doc]:
    import yaml

    shown = str(path) if display is None else display
    text = read_scene_text(path, shown, f"give the {what} file's path", f"give a MoveIt {what} YAML file")
    try:
        doc = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))  # libyaml when built in
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SceneError(shown, mark.line + 1 if mark is not None else 0, f"not valid YAML ({problem})",
                         "correct the syntax there") from None
    reader = _Doc(shown)
    if not isinstance(doc, dict):
        raise reader.fail("", f"expected a YAML mapping at the top (a MoveIt {what}), got {_kind(doc)}",
                          f"give a MoveIt {what} written as YAML")
    return doc, reader


# ---------------------------------------------------------------- PlanningScene


def _frames(r: _Doc, doc: dict) -> dict[str, np.ndarray]:
    frames = {"": np.eye(4)}
    for i, item in enumerate(r.sequence(doc.get("fixed_frame_transforms"), "fixed_frame_transforms")):
        key = f"fixed_frame_transforms[{i}]"
        item = r.mapping(item, key)
        child = r.string(item.get("child_frame_id"), f"{key}.child_frame_id")
        parent = r.string(r.mapping(item.get("header", {}), f"{key}.header").get("frame_id", ""),
                          f"{key}.header.frame_id").lstrip("/")
        transform = r.mapping(item.get("transform", {}), f"{key}.transform")
        pose = np.eye(4)
        if "translation" in transform:
            pose[:3, 3] = r.vector(transform["translation"], f"{key}.transform.translation", "xyz")
        if "rotation" in transform:
            pose[:3, :3] = r.rotation(transform["rotation"], f"{key}.transform.rotation")
        if parent not in frames:
            frames[parent] = np.eye(4)  # the planning frame, named by the transform's header
        frames[child.lstrip("/")] = frames[parent] @ pose
    return frames


def _shape_entry(kind: str, dims: tuple[float, ...], pose: np.ndarray, name: str, source: str) -> ObstacleEntry:
    size, radius, length, shape, note = None, 0.0, 0.0, kind, ""
    if kind == "box":
        size = dims
    elif kind == "sphere":
        radius = dims[0]
    else:  # cylinder, cone: [height, radius], axis z, centred
        length, radius = dims
        if kind == "cone":
            shape, note = "cylinder", ", a cone enclosed in its cylinder"
    return ObstacleEntry(name=name, shape=shape, position_m=tuple(float(v) for v in pose[:3, 3]),
                         quat_xyzw=matrix_to_quat(pose[:3, :3]), size_m=size, radius_m=radius, length_m=length,
                         source=f"{source}{note}")


def _primitive(r: _Doc, node: Any, key: str) -> tuple[str, tuple[float, ...]]:
    node = r.mapping(node, key)
    raw = node.get("type")
    if isinstance(raw, bool) or raw is None:
        raise r.fail(f"{key}.type", f"expected a shape type, got {raw!r}", "write box, sphere, cylinder or cone")
    kind = PRIMITIVE_TYPES.get(raw) if isinstance(raw, int) else str(raw).lower()
    if kind not in DIMENSIONS:
        hint = "a prism or plane is not supported; " if str(raw).lower() in ("prism", "plane", "5") else ""
        raise r.fail(f"{key}.type", f"unknown primitive type {raw!r}",
                     f"{hint}use box, sphere, cylinder or cone (1-4)")
    names = DIMENSIONS[kind]
    dims = r.sequence(node.get("dimensions"), f"{key}.dimensions")
    if len(dims) != len(names):
        raise r.fail(f"{key}.dimensions", f"a {kind} needs {len(names)} dimensions [{', '.join(names)}], "
                                          f"got {len(dims)}", f"write [{', '.join(names)}] in metres")
    values = tuple(r.number(v, f"{key}.dimensions[{i}]") for i, v in enumerate(dims))
    for name, value in zip(names, values):
        if not value > 0:
            raise r.fail(f"{key}.dimensions", f"the {kind} {name} {value:g} must be > 0", "give sizes in metres")
    return kind, values


def _mesh(r: _Doc, node: Any, key: str) -> tuple[np.ndarray, np.ndarray]:
    node = r.mapping(node, key)
    vertices = [r.vector(v, f"{key}.vertices[{i}]", "xyz")
                for i, v in enumerate(r.sequence(node.get("vertices"), f"{key}.vertices"))]
    faces = []
    for i, t in enumerate(r.sequence(node.get("triangles"), f"{key}.triangles")):
        tkey = f"{key}.triangles[{i}]"
        indices = r.mapping(t, tkey).get("vertex_indices") if isinstance(t, dict) else t
        indices = r.sequence(indices, f"{tkey}.vertex_indices" if isinstance(t, dict) else tkey)
        if len(indices) != 3 or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < len(vertices)
                                        for v in indices):
            raise r.fail(tkey, f"expected 3 vertex indices in [0, {len(vertices) - 1}], got {indices!r}",
                         "index the mesh's vertices from 0")
        faces.append(indices)
    if len(vertices) < 3 or not faces:
        raise r.fail(key, f"a mesh needs at least 3 vertices and 1 triangle, got {len(vertices)} and {len(faces)}",
                     "give vertices and triangles")
    v, f = np.array(vertices, dtype=np.float64), np.array(faces, dtype=np.int64)
    v.flags.writeable = False
    f.flags.writeable = False
    return v, f


def _object(r: _Doc, node: Any, key: str, frames: dict[str, np.ndarray]) -> tuple[str, list[ObstacleEntry]]:
    node = r.mapping(node, key)
    if "id" not in node:
        raise r.fail(f"{key}.id", "missing", "give every collision object an id")
    object_id = r.string(node["id"], f"{key}.id") if not isinstance(node["id"], (int, float)) else str(node["id"])
    if not object_id:
        raise r.fail(f"{key}.id", "is empty", "give every collision object a name")
    operation = node.get("operation", ADD)
    code = OPERATIONS.get(operation.lower()) if isinstance(operation, str) else operation
    if code != ADD:
        raise r.fail(f"{key}.operation", f"{operation!r}: a scene file's objects are added (ADD, 0)",
                     "remove the operation key or set it to 0")
    frame = node.get("header", {})
    frame = r.string(r.mapping(frame, f"{key}.header").get("frame_id", ""), f"{key}.header.frame_id").lstrip("/")
    if frame not in frames:
        known = ", ".join(repr(f) for f in frames if f) or "none"
        raise r.fail(f"{key}.header.frame_id", f"frame {frame!r} is neither the planning frame nor a "
                                               f"fixed_frame_transforms child (known: {known})",
                     "give the object in the planning frame, or add the frame to fixed_frame_transforms")
    base = frames[frame] @ (r.pose(node["pose"], f"{key}.pose") if "pose" in node else np.eye(4))
    entries = []
    for what, pose_key in (("primitives", "primitive_poses"), ("meshes", "mesh_poses")):
        shapes = r.sequence(node.get(what), f"{key}.{what}")
        poses = r.sequence(node.get(pose_key), f"{key}.{pose_key}")
        if len(poses) != len(shapes):
            raise r.fail(f"{key}.{pose_key}", f"{len(poses)} poses for {len(shapes)} {what}",
                         f"give one {pose_key} entry per {what[:-1]}")
        for i, (shape, pose) in enumerate(zip(shapes, poses)):
            index = len(entries)
            source = f"{r.shown} object '{object_id}' {what[:-1]} {i}"
            world = base @ r.pose(pose, f"{key}.{pose_key}[{i}]")
            if what == "primitives":
                kind, dims = _primitive(r, shape, f"{key}.primitives[{i}]")
                entries.append(_shape_entry(kind, dims, world, f"{object_id}/{index}", source))
            else:
                vertices, faces = _mesh(r, shape, f"{key}.meshes[{i}]")
                entries.append(ObstacleEntry(
                    name=f"{object_id}/{index}", shape="mesh", position_m=tuple(float(v) for v in world[:3, 3]),
                    quat_xyzw=matrix_to_quat(world[:3, :3]), mesh_vertices=vertices, mesh_faces=faces,
                    source=source))
    for plane in ("planes", "plane_poses"):
        if r.sequence(node.get(plane), f"{key}.{plane}"):
            raise r.fail(f"{key}.{plane}", "planes (unbounded half-spaces) are not supported",
                         "replace the plane with a large thin box; the floor is the process file's [cell] floor_z_m")
    return object_id, entries


def _allowed(r: _Doc, doc: dict, objects: set[str]) -> dict[str, tuple[str, ...]]:
    acm = doc.get("allowed_collision_matrix")
    if acm is None:
        return {}
    acm = r.mapping(acm, "allowed_collision_matrix")
    key = "allowed_collision_matrix"
    names = [r.string(n, f"{key}.entry_names[{i}]") for i, n in enumerate(r.sequence(acm.get("entry_names"),
                                                                                     f"{key}.entry_names"))]
    rows = r.sequence(acm.get("entry_values"), f"{key}.entry_values")
    if len(rows) != len(names):
        raise r.fail(f"{key}.entry_values", f"{len(rows)} rows for {len(names)} entry_names",
                     "give one row per name")
    out: dict[str, set[str]] = {}
    for i, row in enumerate(rows):
        row_key = f"{key}.entry_values[{i}]"
        values = r.mapping(row, row_key).get("enabled") if isinstance(row, dict) else row
        values = r.sequence(values, row_key)
        if len(values) != len(names) or not all(isinstance(v, bool) for v in values):
            raise r.fail(row_key, f"expected {len(names)} booleans (true: allowed), got {values!r}"[:200],
                         "give one true/false per entry name")
        for j, allowed in enumerate(values):
            a, b = names[i], names[j]
            if allowed and (a in objects) != (b in objects):
                obj, other = (a, b) if a in objects else (b, a)
                out.setdefault(obj, set()).add(other)
    default_names = r.sequence(acm.get("default_entry_names"), f"{key}.default_entry_names")
    default_values = r.sequence(acm.get("default_entry_values"), f"{key}.default_entry_values")
    if len(default_names) != len(default_values):
        raise r.fail(f"{key}.default_entry_values", f"{len(default_values)} values for {len(default_names)} names",
                     "give one value per default entry name")
    for i, (name, value) in enumerate(zip(default_names, default_values)):
        if not isinstance(value, bool):
            raise r.fail(f"{key}.default_entry_values[{i}]", f"expected true or false, got {value!r}",
                         "write true (allowed with everything) or false")
        if value and name in objects:
            out.setdefault(name, set()).add("*")
    return {obj: tuple(sorted(others)) for obj, others in out.items()}


def read_planning_scene(path: str | Path, display: str | None = None) -> PlanningScene:
    """A MoveIt PlanningScene YAML file (see the module docstring) as obstacle entries.

    Args:
        path: the `.yaml` file.
        display: how the file is named in errors and entry sources (default: `path` as given).

    Raises:
        SceneError: the file is missing, not YAML, or a key is malformed (one line naming it).
    """
    doc, r = _load(path, display, "PlanningScene")
    frames = _frames(r, doc)
    world = r.mapping(doc.get("world", {}), "world")
    objects: dict[str, list[ObstacleEntry]] = {}
    for i, node in enumerate(r.sequence(world.get("collision_objects"), "world.collision_objects")):
        object_id, entries = _object(r, node, f"world.collision_objects[{i}]", frames)
        if object_id in objects:
            raise r.fail(f"world.collision_objects[{i}].id", f"object {object_id!r} is listed twice",
                         "give every collision object its own id")
        objects[object_id] = entries
    name = doc.get("name", "")
    model = doc.get("robot_model_name", "")
    return PlanningScene(name=name if isinstance(name, str) else str(name),
                         entries=tuple(e for entries in objects.values() for e in entries), frames=frames,
                         allowed=_allowed(r, doc, set(objects)),
                         robot_model_name=model if isinstance(model, str) else str(model))


# ---------------------------------------------------------------- MotionPlanRequest


def _joint_state(r: _Doc, doc: dict) -> dict[str, float]:
    state = r.mapping(doc.get("start_state", {}), "start_state")
    joints = r.mapping(state.get("joint_state", {}), "start_state.joint_state")
    key = "start_state.joint_state"
    names = [r.string(n, f"{key}.name[{i}]") for i, n in enumerate(r.sequence(joints.get("name"), f"{key}.name"))]
    positions = [r.number(p, f"{key}.position[{i}]")
                 for i, p in enumerate(r.sequence(joints.get("position"), f"{key}.position"))]
    if len(names) != len(positions):
        raise r.fail(f"{key}.position", f"{len(positions)} positions for {len(names)} names",
                     "give one position per joint name")
    if len(set(names)) != len(names):
        raise r.fail(f"{key}.name", "a joint is named twice", "name each joint once")
    return dict(zip(names, positions))


def _region(r: _Doc, node: dict, key: str) -> tuple[np.ndarray, float]:
    """The centre (4, 4) and size (m) of a position constraint's `constraint_region`."""
    region = r.mapping(node.get("constraint_region", {}), f"{key}.constraint_region")
    rkey = f"{key}.constraint_region"
    primitives = r.sequence(region.get("primitives"), f"{rkey}.primitives")
    poses = r.sequence(region.get("primitive_poses"), f"{rkey}.primitive_poses")
    if not primitives or len(poses) != len(primitives):
        raise r.fail(f"{rkey}.primitive_poses" if primitives else f"{rkey}.primitives",
                     f"expected one primitive with one pose (the region), got {len(primitives)} and {len(poses)}",
                     "give the target region as one sphere or box with its pose")
    kind, dims = _primitive(r, primitives[0], f"{rkey}.primitives[0]")
    if kind == "box":
        size = max(dims) / 2
    elif kind == "sphere":
        size = dims[0]
    else:  # cylinder, cone: [height, radius]
        size = max(dims[0] / 2, dims[1])
    return r.pose(poses[0], f"{rkey}.primitive_poses[0]"), float(size)


def _goal(r: _Doc, node: Any, key: str) -> Goal:
    node = r.mapping(node, key)
    joints = None
    items = r.sequence(node.get("joint_constraints"), f"{key}.joint_constraints")
    if items:
        joints = {}
        for i, item in enumerate(items):
            ikey = f"{key}.joint_constraints[{i}]"
            item = r.mapping(item, ikey)
            name = r.string(item.get("joint_name"), f"{ikey}.joint_name")
            if "position" not in item:
                raise r.fail(f"{ikey}.position", "missing", "give the joint's goal position")
            if name in joints:
                raise r.fail(f"{ikey}.joint_name", f"joint {name!r} is constrained twice", "constrain each joint once")
            joints[name] = r.number(item["position"], f"{ikey}.position")
    positions = r.sequence(node.get("position_constraints"), f"{key}.position_constraints")
    orientations = r.sequence(node.get("orientation_constraints"), f"{key}.orientation_constraints")
    pose = None
    if positions or orientations:
        if len(positions) != 1 or len(orientations) != 1:
            raise r.fail(key, f"{len(positions)} position and {len(orientations)} orientation constraints",
                         "a pose goal needs one position and one orientation constraint on the same link")
        pkey, okey = f"{key}.position_constraints[0]", f"{key}.orientation_constraints[0]"
        p, o = r.mapping(positions[0], pkey), r.mapping(orientations[0], okey)
        link = r.string(p.get("link_name"), f"{pkey}.link_name")
        if r.string(o.get("link_name"), f"{okey}.link_name") != link:
            raise r.fail(f"{okey}.link_name", f"{o.get('link_name')!r} differs from the position constraint's {link!r}",
                         "constrain the same link's position and orientation")
        frames = [r.string(r.mapping(c.get("header", {}), f"{k}.header").get("frame_id", ""), f"{k}.header.frame_id")
                  for c, k in ((p, pkey), (o, okey))]
        if frames[0].lstrip("/") != frames[1].lstrip("/"):
            raise r.fail(f"{okey}.header.frame_id", f"{frames[1]!r} differs from the position constraint's "
                                                    f"{frames[0]!r}", "give both constraints in one frame")
        centre, size = _region(r, p, pkey)
        offset = r.vector(p["target_point_offset"], f"{pkey}.target_point_offset", "xyz") \
            if "target_point_offset" in p else (0.0, 0.0, 0.0)
        if "orientation" not in o:
            raise r.fail(f"{okey}.orientation", "missing", "give the link's goal orientation [x, y, z, w]")
        rotation = r.rotation(o["orientation"], f"{okey}.orientation")
        tolerance = max((r.number(o[k], f"{okey}.{k}") for k in
                         ("absolute_x_axis_tolerance", "absolute_y_axis_tolerance", "absolute_z_axis_tolerance")
                         if k in o), default=0.0)
        pose = PoseGoal(link=link, frame=frames[0].lstrip("/"), position_m=tuple(float(v) for v in centre[:3, 3]),
                        quat_xyzw=matrix_to_quat(rotation), offset_m=offset, tolerance_m=size,
                        tolerance_rad=float(tolerance))
    if joints is None and pose is None:
        raise r.fail(key, "no joint constraints and no position + orientation constraints",
                     "give joint_constraints, or one position_constraints and one orientation_constraints entry")
    return Goal(joints=joints, pose=pose)


def read_motion_request(path: str | Path, display: str | None = None) -> MotionRequest:
    """A MoveIt MotionPlanRequest YAML file (see the module docstring).

    Raises:
        SceneError: the file is missing, not YAML, has no goal, or a key is malformed (one
            line naming it).
    """
    doc, r = _load(path, display, "MotionPlanRequest")
    goals = tuple(_goal(r, g, f"goal_constraints[{i}]")
                  for i, g in enumerate(r.sequence(doc.get("goal_constraints"), "goal_constraints")))
    if not goals:
        raise r.fail("goal_constraints", "missing or empty", "give at least one goal (joint or pose constraints)")
    group = doc.get("group_name", "")
    time = doc.get("allowed_planning_time")
    return MotionRequest(group=group if isinstance(group, str) else str(group), start_joints=_joint_state(r, doc),
                         goals=goals, planning_time_s=None if time is None else r.number(time, "allowed_planning_time"),
                         source=r.shown)
