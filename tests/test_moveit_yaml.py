"""MoveIt YAML: PlanningScene → obstacle entries (every primitive, meshes, poses, frames, the
allowed-collision matrix), MotionPlanRequest → start and goals, bad files refused in one line
naming the key, `[cell] scene = "x.yaml"` in a process file, and the MotionBenchMaker UR5
problems (skipped when ../shared/mbm is absent)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import needs_mbm
from tscli.kinematics.rotations_np import quat_to_matrix
from tscli.simulate.moveit_scene import SceneError, read_moveit_scene
from tscli.simulate.moveit_yaml import read_motion_request, read_planning_scene
from tscli.simulate.process import ProcessError, load_process

DATA = Path(__file__).parent / "data" / "cells"
SCENARIOS = ("table_pick", "table_under_pick", "box", "bookshelf_small", "bookshelf_tall", "bookshelf_thin", "cage")


def _pose(entry) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(entry.quat_xyzw)
    m[:3, 3] = entry.position_m
    return m


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ---------------------------------------------------------------- PlanningScene


def test_yaml_scene_reads_to_the_same_entries_as_the_scene_text_file():
    yaml_entries = read_planning_scene(DATA / "guard.yaml").entries
    text_entries = read_moveit_scene(DATA / "guard_new.scene")
    assert [e.name for e in yaml_entries] == [e.name for e in text_entries] == ["guard/0", "guard/1", "post/0",
                                                                                "ball/0"]
    for a, b in zip(yaml_entries, text_entries):
        assert (a.shape, a.size_m, a.radius_m, a.length_m) == (b.shape, b.size_m, b.radius_m, b.length_m)
        np.testing.assert_allclose(_pose(a), _pose(b), atol=1e-6)
    scene = read_planning_scene(DATA / "guard.yaml")
    assert scene.name == "guard_cell" and scene.allowed == {}
    np.testing.assert_allclose(scene.frames["table"][:3, 3], (0.2, -0.5, 0.0))
    assert yaml_entries[2].source.endswith("guard.yaml object 'post' primitive 0")


SHAPES = """
world:
  collision_objects:
    - id: shapes
      pose: {position: [1, 0, 0], orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]}
      primitives:
        - {type: box, dimensions: [0.1, 0.2, 0.3]}
        - {type: 2, dimensions: [0.25]}
        - {type: cylinder, dimensions: [0.5, 0.05]}
        - {type: 4, dimensions: [0.4, 0.1]}
      primitive_poses:
        - {position: [0, 0, 0]}
        - {position: [0.5, 0, 0]}
        - {position: [0, 0, 1], orientation: [1, 0, 0, 0]}
        - {position: [0, 0, 2]}
      meshes:
        - vertices: [{x: 0, y: 0, z: 0}, {x: 1, y: 0, z: 0}, {x: 0, y: 1, z: 0}, [0, 0, 1]]
          triangles: [{vertex_indices: [0, 1, 2]}, [0, 1, 3]]
      mesh_poses:
        - {position: [0, 0, 3]}
allowed_collision_matrix:
  entry_names: [base_link, shapes, tool0, other]
  entry_values:
    - [false, true, false, false]
    - [true, false, false, true]
    - [false, false, false, false]
    - {enabled: [false, true, false, false]}
  default_entry_names: [other, shapes]
  default_entry_values: [true, false]
"""


def test_every_primitive_and_a_mesh_posed_in_the_object_frame(tmp_path):
    scene = read_planning_scene(_write(tmp_path, SHAPES))
    box, sphere, cylinder, cone, mesh = scene.entries
    assert [e.name for e in scene.entries] == [f"shapes/{i}" for i in range(5)]
    assert (box.shape, box.size_m) == ("box", (0.1, 0.2, 0.3))  # full extents
    assert (sphere.shape, sphere.radius_m) == ("sphere", 0.25)
    assert (cylinder.shape, cylinder.length_m, cylinder.radius_m) == ("cylinder", 0.5, 0.05)  # [height, radius]
    # a cone is enclosed in the cylinder of its height and radius, never smaller
    assert (cone.shape, cone.length_m, cone.radius_m) == ("cylinder", 0.4, 0.1) and "cone enclosed" in cone.source
    assert mesh.shape == "mesh" and mesh.mesh_vertices.shape == (4, 3)
    assert mesh.mesh_faces.tolist() == [[0, 1, 2], [0, 1, 3]] and not mesh.mesh_vertices.flags.writeable
    # object at (1, 0, 0) turned 90 deg about z: its x is the world's y
    np.testing.assert_allclose(box.position_m, (1, 0, 0), atol=1e-12)
    np.testing.assert_allclose(sphere.position_m, (1, 0.5, 0), atol=1e-12)
    np.testing.assert_allclose(mesh.position_m, (1, 0, 3), atol=1e-12)
    np.testing.assert_allclose(_pose(cylinder)[:3, :3], quat_to_matrix((0, 0, math.sqrt(0.5), math.sqrt(0.5)))
                               @ quat_to_matrix((1, 0, 0, 0)), atol=1e-12)
    # robot-object pairs the matrix allows (two names that are not objects are robot pairs: not read)
    assert scene.allowed == {"shapes": ("base_link", "other")}


def test_default_entry_allows_an_object_with_everything(tmp_path):
    text = SHAPES.replace("default_entry_values: [true, false]", "default_entry_values: [false, true]")
    assert read_planning_scene(_write(tmp_path, text)).allowed == {"shapes": ("*", "base_link", "other")}


def _scene_object(body: str) -> str:
    return f"world:\n  collision_objects:\n    - id: a\n{body}"


BOX = "      primitives: [{type: box, dimensions: [0.1, 0.1, 0.1]}]\n      primitive_poses: [{position: [0, 0, 0]}]\n"
BAD_SCENES = {
    "not yaml": ("world: [a, b", "not valid YAML"),
    "not a mapping": ("- 1\n- 2\n", "expected a YAML mapping at the top"),
    "box with 2 sizes": (_scene_object(BOX.replace("[0.1, 0.1, 0.1]", "[0.1, 0.1]")),
                         "world.collision_objects[0].primitives[0].dimensions: a box needs 3 dimensions"),
    "negative radius": (_scene_object("      primitives: [{type: sphere, dimensions: [-1]}]\n"
                                      "      primitive_poses: [{position: [0, 0, 0]}]\n"),
                        "primitives[0].dimensions: the sphere radius -1 must be > 0"),
    "unknown type": (_scene_object(BOX.replace("type: box", "type: prism")),
                     "primitives[0].type: unknown primitive type 'prism'"),
    "pose count": (_scene_object(BOX.replace("primitive_poses: [{position: [0, 0, 0]}]", "primitive_poses: []")),
                   "world.collision_objects[0].primitive_poses: 0 poses for 1 primitives"),
    "zero quaternion": (_scene_object(BOX.replace("{position: [0, 0, 0]}", "{orientation: [0, 0, 0, 0]}")),
                        "primitive_poses[0].orientation: the quaternion is 0 0 0 0"),
    "short position": (_scene_object(BOX.replace("[0, 0, 0]}", "[0, 0]}")),
                       "primitive_poses[0].position: expected 3 numbers"),
    "text position": (_scene_object(BOX.replace("[0, 0, 0]}", "[0, up, 0]}")),
                      "primitive_poses[0].position[1]: expected a finite number"),
    "unknown frame": (_scene_object("      header: {frame_id: shelf}\n" + BOX),
                      "world.collision_objects[0].header.frame_id: frame 'shelf'"),
    "remove operation": (_scene_object("      operation: 1\n" + BOX), "world.collision_objects[0].operation"),
    "no id": ("world:\n  collision_objects:\n    - primitives: []\n", "world.collision_objects[0].id: missing"),
    "twice": (_scene_object(BOX) + "    - id: a\n" + BOX, "world.collision_objects[1].id: object 'a' is listed twice"),
    "plane": (_scene_object("      planes: [{coef: [0, 0, 1, 0]}]\n      plane_poses: [{}]\n"),
              "world.collision_objects[0].planes: planes"),
    "bad triangle": (_scene_object("      meshes: [{vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "
                                   "triangles: [[0, 1, 5]]}]\n      mesh_poses: [{}]\n"),
                     "world.collision_objects[0].meshes[0].triangles[0]: expected 3 vertex indices in [0, 2]"),
    "acm rows": (_scene_object(BOX) + "allowed_collision_matrix:\n  entry_names: [a, b]\n  entry_values: [[false]]\n",
                 "allowed_collision_matrix.entry_values: 1 rows for 2 entry_names"),
    "acm values": (_scene_object(BOX) + "allowed_collision_matrix:\n  entry_names: [a]\n  entry_values: [[1]]\n",
                   "allowed_collision_matrix.entry_values[0]: expected 1 booleans"),
}


@pytest.mark.parametrize("case", list(BAD_SCENES))
def test_bad_scene_is_refused_naming_file_and_key(case, tmp_path):
    text, says = BAD_SCENES[case]
    path = _write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        read_planning_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}") and says in message and "; fix: " in message, message
    assert "\n" not in message


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match="file not found"):
        read_planning_scene(tmp_path / "none.yaml")


# ---------------------------------------------------------------- MotionPlanRequest

JOINT_REQUEST = """
group_name: manipulator
allowed_planning_time: 5
start_state:
  joint_state:
    name: [j1, j2, j3, finger]
    position: [0.1, -0.2, 0.3, 0.0]
goal_constraints:
  - joint_constraints:
      - {joint_name: j2, position: 1.5, tolerance_above: 0.001}
      - {joint_name: j1, position: -1.0}
      - {joint_name: j3, position: 0.25}
"""
POSE_REQUEST = """
start_state: {joint_state: {name: [j1], position: [0]}}
goal_constraints:
  - position_constraints:
      - header: {frame_id: offset_link}
        link_name: ee_link
        target_point_offset: {x: 0, y: 0, z: 0.1}
        constraint_region:
          primitives: [{type: sphere, dimensions: [0.01]}]
          primitive_poses: [{position: {x: 0.5, y: 0.1, z: 1.2}, orientation: {x: 0, y: 0, z: 0, w: 1}}]
    orientation_constraints:
      - header: {frame_id: offset_link}
        link_name: ee_link
        orientation: {x: 0, y: 1, z: 0, w: 0}
        absolute_x_axis_tolerance: 0.01
        absolute_y_axis_tolerance: 0.02
        absolute_z_axis_tolerance: 0.03
"""


def test_request_with_joint_goals(tmp_path):
    request = read_motion_request(_write(tmp_path, JOINT_REQUEST))
    assert request.group == "manipulator" and request.planning_time_s == 5.0
    assert request.start_joints == {"j1": 0.1, "j2": -0.2, "j3": 0.3, "finger": 0.0}
    (goal,) = request.goals
    assert goal.joints == {"j2": 1.5, "j1": -1.0, "j3": 0.25} and goal.pose is None
    assert request.ordered(goal.joints, ("j1", "j2", "j3"), "goal") == (-1.0, 1.5, 0.25)
    assert request.ordered(request.start_joints, ("j3", "j1")) == (0.3, 0.1)  # extra names ignored
    with pytest.raises(SceneError, match="start_state.joint_state: no value for joint"):
        request.ordered(request.start_joints, ("j1", "j4"))


def test_request_with_position_and_orientation_constraints_is_a_pose_goal(tmp_path):
    (goal,) = read_motion_request(_write(tmp_path, POSE_REQUEST)).goals
    assert goal.joints is None
    pose = goal.pose
    assert (pose.link, pose.frame, pose.position_m, pose.offset_m) == ("ee_link", "offset_link", (0.5, 0.1, 1.2),
                                                                       (0.0, 0.0, 0.1))
    np.testing.assert_allclose(quat_to_matrix(pose.quat_xyzw), quat_to_matrix((0, 1, 0, 0)), atol=1e-12)
    assert pose.tolerance_m == 0.01 and pose.tolerance_rad == 0.03


BAD_REQUESTS = {
    "no goal": ("start_state: {joint_state: {name: [], position: []}}\n", "goal_constraints: missing or empty"),
    "length mismatch": (JOINT_REQUEST.replace("[0.1, -0.2, 0.3, 0.0]", "[0.1, -0.2]"),
                        "start_state.joint_state.position: 2 positions for 4 names"),
    "goal without position": (JOINT_REQUEST.replace("{joint_name: j1, position: -1.0}", "{joint_name: j1}"),
                              "goal_constraints[0].joint_constraints[1].position: missing"),
    "empty goal": ("goal_constraints: [{joint_constraints: []}]\n",
                   "goal_constraints[0]: no joint constraints and no position + orientation constraints"),
    "position only": (POSE_REQUEST[:POSE_REQUEST.index("    orientation_constraints")],
                      "goal_constraints[0]: 1 position and 0 orientation constraints"),
    "other link": (POSE_REQUEST.replace("link_name: ee_link\n        orientation", "link_name: tool0\n        orientation"),
                   "goal_constraints[0].orientation_constraints[0].link_name: 'tool0' differs"),
    "text position": (JOINT_REQUEST.replace("position: 1.5", "position: high"),
                      "goal_constraints[0].joint_constraints[0].position: expected a finite number"),
}


@pytest.mark.parametrize("case", list(BAD_REQUESTS))
def test_bad_request_is_refused_naming_file_and_key(case, tmp_path):
    text, says = BAD_REQUESTS[case]
    path = _write(tmp_path, text, "request.yaml")
    with pytest.raises(SceneError) as info:
        read_motion_request(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and says in message and "\n" not in message, message


# ---------------------------------------------------------------- simulate's [cell] scene


def _process(tmp_path: Path, scene: str) -> Path:
    path = tmp_path / "cell.toml"
    path.write_text(f'[cell]\nscene = "{scene}"\n[[targets]]\nname = "a"\nposition_m = [0.5, 0, 0.5]\n'
                    'quat_xyzw = [0, 1, 0, 0]\n')
    return path


def test_process_file_takes_a_planning_scene_yaml(tmp_path):
    (tmp_path / "guard.yaml").write_text((DATA / "guard.yaml").read_text())
    process = load_process(_process(tmp_path, "guard.yaml"))
    assert [o.name for o in process.obstacles] == ["guard/0", "guard/1", "post/0", "ball/0"]
    assert process.obstacles[0].source.startswith("guard.yaml object 'guard' primitive 0")


def test_process_file_refuses_a_bad_or_object_allowing_yaml_scene(tmp_path):
    _write(tmp_path, SHAPES, "shapes.yaml")
    with pytest.raises(ProcessError) as info:
        load_process(_process(tmp_path, "shapes.yaml"))
    (line,) = info.value.problems
    assert "cell.scene: shapes.yaml: allowed_collision_matrix: lets object 'shapes' touch base_link, other" in line
    _write(tmp_path, BAD_SCENES["box with 2 sizes"][0], "bad.yml")
    with pytest.raises(ProcessError) as info:
        load_process(_process(tmp_path, "bad.yml"))
    (line,) = info.value.problems
    assert "cell.scene: bad.yml: world.collision_objects[0].primitives[0].dimensions" in line


# ---------------------------------------------------------------- MotionBenchMaker UR5


def _check_problem(folder: Path, index: int) -> int:
    import yaml

    scene = read_planning_scene(folder / f"scene{index:04d}.yaml")
    raw = yaml.safe_load((folder / f"scene{index:04d}.yaml").read_text())["world"]["collision_objects"]
    assert len(scene.entries) == sum(len(o["primitives"]) for o in raw)
    assert all(e.shape in ("box", "cylinder") for e in scene.entries)
    request = read_motion_request(folder / f"request{index:04d}.yaml")
    joints = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint")
    assert len(request.ordered(request.start_joints, joints)) == 6
    assert len(request.ordered(request.goals[0].joints, joints, "goal_constraints[0]")) == 6
    return len(scene.entries)


@needs_mbm
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_mbm_ur5_problems_parse(mbm_problems, scenario):
    for index in (1, 45, 90):
        assert _check_problem(mbm_problems / f"{scenario}_ur5", index) > 0


@needs_mbm
@pytest.mark.slow
def test_all_mbm_ur5_development_problems_parse(mbm_problems):
    """Problems 1-90 of every scenario: 630 scenes and 630 requests."""
    count = sum(1 for scenario in SCENARIOS for index in range(1, 91)
                if _check_problem(mbm_problems / f"{scenario}_ur5", index) > 0)
    assert count == 630
