"""Process files, MoveIt .scene files, cell obstacles in a robot's base frame, and the tool."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import fcl
import numpy as np
import pytest
import torch
import trimesh

from tscli.collision.fcl_reference import Body, primitive_body, touches
from tscli.collision.capsule_fit import point_capsule_distance
from tscli.collision.obstacles import BOX, CYLINDER, SPHERE
from tscli.collision.slabs import hull_volume
from tscli.collision.tool import ToolGeometry
from tscli.errors import TaskspaceError
from tscli.kinematics.rotations_np import quat_to_matrix
from tscli.simulate.cell import (CellError, Primitive, base_pose, cell_primitives, entry_primitives,
                                 floor_in_base, obstacles_in_base)
from tscli.collision.mesh_boxes import _tighten, enclosing_boxes, inside
from tscli.simulate.moveit_scene import SceneError, read_moveit_scene
from tscli.simulate.process import ObstacleEntry, ProcessError, RobotPlacement, ToolSpec, load_process
from tscli.simulate.tool import tcp_offset, tool_geometry

DATA = Path(__file__).parent / "data" / "cells"
S = math.sqrt(0.5)


# --- the process file -------------------------------------------------------------------------

def test_valid_file_reads_every_field():
    p = load_process(DATA / "valid.toml")
    assert p.name == "window" and p.floor_z_m == -0.01 and p.source == DATA / "valid.toml"
    wall, column, lamp, bracket = p.obstacles[:4]
    assert wall == ObstacleEntry("wall", "box", (0.55, 0.0, 0.7), (0.0, 0.0, 0.0, 1.0), size_m=(0.04, 1.6, 1.4),
                                 source=f"{DATA / 'valid.toml'} cell.obstacles[0]")
    assert (column.shape, column.radius_m, column.length_m, column.size_m) == ("cylinder", 0.05, 1.2, None)
    assert (lamp.shape, lamp.radius_m, lamp.position_m) == ("sphere", 0.08, (0.0, -0.6, 1.5))
    assert bracket.shape == "mesh" and bracket.quat_xyzw == pytest.approx((0, 0, S, S))
    raw = trimesh.load(DATA / "bracket.obj", force="mesh")
    np.testing.assert_allclose(bracket.mesh_vertices, raw.vertices * [1.0, 2.0, 1.0])  # scale [1, 2, 1]
    np.testing.assert_array_equal(bracket.mesh_faces, raw.faces)
    assert not bracket.mesh_vertices.flags.writeable
    # the scene's shapes follow, named OBJECT/INDEX
    assert [o.name for o in p.obstacles[4:]] == ["guard/0", "guard/1", "post/0", "ball/0"]
    assert p.obstacles[4].source.startswith("guard_new.scene object 'guard' shape 0")
    crx, lrmate = p.robots
    assert crx == RobotPlacement("crx10ia", (0.1, -0.2, 0.0), (0.0, 0.0, 0.3826834323650898, 0.9238795325112867),
                                 (0.0, 10.0, -20.0, 0.0, -90.0, 0.0))
    assert lrmate == RobotPlacement("lrmate200id", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), None)
    pick, seam = p.targets
    assert (pick.name, pick.tolerance_m, pick.tolerance_deg, pick.dwell_s, pick.motion) == ("pick", 0.005, 2.0, 0.0,
                                                                                           "free")
    assert (seam.position_m, seam.quat_xyzw, seam.tolerance_m, seam.tolerance_deg, seam.dwell_s, seam.motion) == (
        (0.8, 0.2, 0.5), (0.0, 1.0, 0.0, 0.0), 0.002, 1.0, 0.5, "linear")
    assert p.tool == ToolSpec((0.0, 0.0, 0.12), (0.0, 0.0, 0.0, 1.0),
                              (((0.0, 0.0, 0.0), (0.0, 0.0, 0.1), 0.03), ((0.0, -0.04, 0.1), (0.0, 0.04, 0.1), 0.02)))


def test_minimal_file_takes_the_defaults(tmp_path):
    path = tmp_path / "min.toml"
    path.write_text('[[targets]]\nname = "a"\nposition_m = [0.5, 0, 0.4]\nquat_xyzw = [0, 1, 0, 0]\n')
    p = load_process(path)
    assert (p.name, p.floor_z_m, p.obstacles, p.robots, p.tool) == ("min", 0.0, (), (), None)
    assert p.targets[0].motion == "free" and p.targets[0].tolerance_m == 0.005
    assert (p.targets[0].zone_m, p.targets[0].speed_mm_s) == (0.0, None)


TARGET = '[[targets]]\nname = "a"\nposition_m = [0.5, 0.0, 0.4]\nquat_xyzw = [0.0, 1.0, 0.0, 0.0]\n'
BOX_OBSTACLE = '[[cell.obstacles]]\nname = "w"\nshape = "box"\nsize_m = [0.1, 0.1, 0.1]\nposition_m = [1, 0, 0]\n'

# (case id, file text, key the line names, what the line must also say)
BAD = [
    ("unknown key", TARGET + "tolerence_m = 0.01\n", "targets[0].tolerence_m", "did you mean 'tolerance_m'?"),
    ("unknown table", TARGET + '[[target]]\nname = "b"\n', "target", "did you mean 'targets'?"),
    ("key in another table", "floor_z_m = 0.0\n" + TARGET, "floor_z_m", "belongs in [cell]"),
    ("wrong type", TARGET + 'tolerance_m = "small"\n', "targets[0].tolerance_m", "expected a number"),
    ("not finite", TARGET.replace("[0.5, 0.0, 0.4]", "[0.5, nan, 0.4]"), "targets[0].position_m", "finite"),
    ("wrong length", TARGET.replace("[0.5, 0.0, 0.4]", "[0.5, 0.4]"), "targets[0].position_m", "3 "),
    ("zero quaternion", TARGET.replace("[0.0, 1.0, 0.0, 0.0]", "[0, 0, 0, 0]"), "targets[0].quat_xyzw",
     "must be 4 numbers (x, y, z, w) with non-zero norm"),
    ("non-unit quaternion", TARGET.replace("[0.0, 1.0, 0.0, 0.0]", "[2, 0, 0, 0]"), "targets[0].quat_xyzw",
     "= [2, 0, 0, 0] has norm 2, not 1 (to 0.001)"),  # issue 28 row 12: refused as `taskspace ik` does
    ("non-unit obstacle quaternion", TARGET + BOX_OBSTACLE + "quat_xyzw = [0, 0, 0, 1.01]\n",
     "cell.obstacles[0].quat_xyzw", "has norm 1.01, not 1"),
    ("missing key", TARGET.replace('quat_xyzw = [0.0, 1.0, 0.0, 0.0]\n', ''), "targets[0].quat_xyzw", "is missing"),
    ("tolerance not positive", TARGET + "tolerance_deg = 0\n", "targets[0].tolerance_deg", "must be > 0"),
    ("negative dwell", TARGET + "dwell_s = -1.0\n", "targets[0].dwell_s", "must be >= 0"),
    ("bad motion", TARGET + 'motion = "lin"\n', "targets[0].motion", "did you mean 'linear'?"),
    ("first target linear", TARGET + 'motion = "linear"\n', "targets[0].motion", "first target cannot be linear"),
    ("duplicate target", TARGET + TARGET, "targets[1].name", "used twice"),
    ("negative zone", TARGET + TARGET.replace('"a"', '"b"') + "zone_m = -0.01\n", "targets[1].zone_m", "must be >= 0"),
    ("zone on the first target", TARGET + "zone_m = 0.05\n", "targets[0].zone_m", "on the first target"),
    ("zero speed", TARGET + TARGET.replace('"a"', '"b"') + 'motion = "linear"\nspeed_mm_s = 0\n',
     "targets[1].speed_mm_s", "must be > 0"),
    ("speed on a free target", TARGET + TARGET.replace('"a"', '"b"') + "speed_mm_s = 50\n", "targets[1].speed_mm_s",
     'write motion = "linear"'),
    ("no targets", 'name = "x"\n', "targets", "no targets"),
    ("bad shape", TARGET + BOX_OBSTACLE.replace('"box"', '"boxx"'), "cell.obstacles[0].shape", "did you mean 'box'?"),
    ("box without size", TARGET + BOX_OBSTACLE.replace("size_m = [0.1, 0.1, 0.1]\n", ""),
     "cell.obstacles[0].size_m", "is missing"),
    ("key of another shape", TARGET + BOX_OBSTACLE + "radius_m = 0.1\n", "cell.obstacles[0].radius_m",
     'a box has no radius_m'),
    ("negative size", TARGET + BOX_OBSTACLE.replace("[0.1, 0.1, 0.1]", "[0.1, -0.1, 0.1]"),
     "cell.obstacles[0].size_m", "positive"),
    ("cylinder without length", TARGET + BOX_OBSTACLE.replace('"box"', '"cylinder"').replace(
        "size_m = [0.1, 0.1, 0.1]", "radius_m = 0.1"), "cell.obstacles[0].length_m", "is missing"),
    ("sphere radius zero", TARGET + BOX_OBSTACLE.replace('"box"', '"sphere"').replace(
        "size_m = [0.1, 0.1, 0.1]", "radius_m = 0.0"), "cell.obstacles[0].radius_m", "must be > 0"),
    ("duplicate obstacle", TARGET + BOX_OBSTACLE + BOX_OBSTACLE, "cell.obstacles[1].name", "used twice"),
    ("missing mesh file", TARGET + BOX_OBSTACLE.replace('"box"', '"mesh"').replace(
        "size_m = [0.1, 0.1, 0.1]", 'file = "nothere.stl"'), "cell.obstacles[0].file", "'nothere.stl' not found"),
    ("bad mesh scale", TARGET + BOX_OBSTACLE.replace('"box"', '"mesh"').replace(
        "size_m = [0.1, 0.1, 0.1]", 'file = "bracket.obj"\nscale = [1, 0, 1]'), "cell.obstacles[0].scale",
     "positive"),
    ("missing scene", TARGET + '[cell]\nscene = "nothere.scene"\n', "cell.scene", "'nothere.scene' not found"),
    ("broken scene", TARGET + '[cell]\nscene = "broken.scene"\n', "cell.scene", "broken.scene line 6"),
    ("scene name clash", TARGET + '[cell]\nscene = "guard_new.scene"\n' + BOX_OBSTACLE.replace('"w"', '"post/0"'),
     "cell.scene", "'post/0' is used twice"),
    ("tilted base", TARGET + '[[robots]]\nid = "r"\nbase_quat_xyzw = [0.6, 0, 0, 0.8]\n', "robots[0].base_quat_xyzw",
     "rotation about z"),
    ("duplicate robot", TARGET + '[[robots]]\nid = "r"\n[[robots]]\nid = "r"\n', "robots[1].id", "used twice"),
    ("start joints not numbers", TARGET + '[[robots]]\nid = "r"\nstart_joints_deg = "home"\n',
     "robots[0].start_joints_deg", "list of finite numbers"),
    ("tool capsules and mesh", TARGET + '[tool]\ncapsules = [{ p0_m = [0, 0, 0], p1_m = [0, 0, 0.1], radius_m = 0.03 }]'
     '\nmesh = "bracket.obj"\n', "tool.mesh", "both capsules and mesh"),
    ("tool capsule radius", TARGET + '[tool]\ncapsules = [{ p0_m = [0, 0, 0], p1_m = [0, 0, 0.1], radius_m = -1 }]\n',
     "tool.capsules[0].radius_m", "must be > 0"),
    ("targets as a table", '[targets]\nname = "a"\n', "targets", "[[targets]] (two brackets)"),
]


@pytest.fixture
def cell_dir(tmp_path):
    """A folder with the fixture meshes and scenes, plus a broken scene (a bad number on line 6)."""
    for name in ("bracket.obj", "guard_new.scene", "guard_old.scene"):
        shutil.copy(DATA / name, tmp_path / name)
    (tmp_path / "broken.scene").write_text("s\n* a\n1\nbox\n0.1 0.1 0.1\n0 0 zero\n0 0 0 1\n0 0 0 0\n.\n")
    return tmp_path


@pytest.mark.parametrize("text, key, says", [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_bad_file_names_file_key_and_fix(cell_dir, text, key, says):
    path = cell_dir / "cell.toml"
    path.write_text(text)
    with pytest.raises(ProcessError) as info:
        load_process(path)
    assert isinstance(info.value, TaskspaceError)
    lines = [line for line in info.value.problems if line.startswith(f"{path}: {key}: ")]
    assert lines, f"no line for {key} in:\n{info.value}"
    assert says in lines[0] and "; fix: " in lines[0], lines[0]
    assert "\n" not in lines[0]
    assert str(info.value).count(f"{path}: ") == len(info.value.problems)  # one line per problem in the message


def test_every_problem_is_reported_at_once(cell_dir):
    path = cell_dir / "cell.toml"
    path.write_text(TARGET.replace("[0.5, 0.0, 0.4]", "[0.5, 0.4]") + "dwell_s = -1\nmotion = \"linear\"\n"
                    + BOX_OBSTACLE.replace("[0.1, 0.1, 0.1]", "[0, 0.1, 0.1]") + "colour = 1\n")
    with pytest.raises(ProcessError) as info:
        load_process(path)
    keys = [line.split(": ")[1] for line in info.value.problems]
    assert keys == ["cell.obstacles[0].colour", "cell.obstacles[0].size_m", "targets[0].position_m",
                    "targets[0].dwell_s", "targets[0].motion"]
    assert str(info.value).startswith(f"invalid process file {path} (5 problems):\n")


def test_invalid_toml_gives_the_parser_line_and_column(tmp_path):
    path = tmp_path / "cell.toml"
    path.write_text('name = "x"\n[cell\nfloor_z_m = 0\n')
    with pytest.raises(ProcessError) as info:
        load_process(path)
    assert str(info.value).startswith(f"{path}: not valid TOML (") and "line 2, column" in str(info.value)
    assert "; fix: " in str(info.value) and "\n" not in str(info.value)


def test_missing_process_file(tmp_path):
    with pytest.raises(ProcessError, match="process file not found"):
        load_process(tmp_path / "none.toml")


# --- MoveIt .scene files ----------------------------------------------------------------------

def _pose(entry) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(entry.quat_xyzw)
    m[:3, 3] = entry.position_m
    return m


def test_old_and_new_scene_formats_read_to_the_same_shapes():
    new = read_moveit_scene(DATA / "guard_new.scene")
    old = read_moveit_scene(DATA / "guard_old.scene")
    assert [e.name for e in new] == [e.name for e in old] == ["guard/0", "guard/1", "post/0", "ball/0"]
    for a, b in zip(new, old):
        assert (a.shape, a.size_m, a.radius_m, a.length_m) == (b.shape, b.size_m, b.radius_m, b.length_m)
        np.testing.assert_allclose(_pose(a), _pose(b), atol=1e-6)
    # the object pose composed with the shape pose: guard/1 sits at (0.3, 0, 1.1) in an object
    # turned 90 degrees about z at (0.6, 0, 0)
    np.testing.assert_allclose(new[1].position_m, (0.6, 0.3, 1.1), atol=1e-6)
    np.testing.assert_allclose(_pose(new[1])[:3, 0], (0, 1, 0), atol=1e-6)
    assert new[0].size_m == (0.04, 1.2, 1.0) and new[2].radius_m == 0.05 and new[2].length_m == 1.0
    assert "(line 6)" in new[0].source and "(line 4)" in old[0].source  # the type lines


def test_scene_cone_mesh_and_replaced_object(tmp_path):
    path = tmp_path / "s.scene"
    path.write_text("s\n* c\n0 0 0\n0 0 0 1\n1\ncone\n0.2 0.5\n1 0 0\n0 0 0 1\n0 0 0 0\n0\n"
                    "* m\n0 0 1\n0 0 0 1\n1\nmesh\n4 2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n0 1 2\n0 1 3\n"
                    "0 0 0\n0 0 0 1\n0 0 0 0\n0\n"
                    "* c\n0 0 0\n0 0 0 1\n1\nsphere\n0.3\n2 0 0\n0 0 0 1\n0 0 0 0\n0\n.\n")
    entries = read_moveit_scene(path)
    assert [e.name for e in entries] == ["m/0", "c/0"]  # the second 'c' replaced the first (MoveIt's rule)
    mesh, sphere = entries
    assert mesh.shape == "mesh" and mesh.mesh_vertices.shape == (4, 3) and mesh.mesh_faces.tolist() == [[0, 1, 2],
                                                                                                        [0, 1, 3]]
    assert mesh.position_m == (0.0, 0.0, 1.0) and sphere.radius_m == 0.3
    path.write_text("s\n* c\n0 0 0\n0 0 0 1\n1\ncone\n0.2 0.5\n1 0 0\n0 0 0 1\n0 0 0 0\n0\n.\n")
    (cone,) = read_moveit_scene(path)
    assert (cone.shape, cone.radius_m, cone.length_m) == ("cylinder", 0.2, 0.5) and "cone enclosed" in cone.source


@pytest.mark.parametrize("text, line, says", [
    ("s\n* a\n1\nbox\n0.1 0.1\n", 5, "file ends"),
    ("s\n* a\n1\nplane\n0 0 1 0\n0 0 0\n0 0 0 1\n0 0 0 0\n.\n", 4, "plane"),
    ("s\n* a\n1\nbux\n0.1 0.1 0.1\n", 4, "did you mean 'box'?"),
    ("s\n* a\n1\nbox\n0.1 -0.1 0.1\n0 0 0\n0 0 0 1\n0 0 0 0\n.\n", 5, "must be > 0"),
    ("s\n* a\n1\nbox\n0.1 0.1 0.1\n0 0 0\n0 0 0 0\n0 0 0 0\n.\n", 7, "quaternion 0 0 0 0 is zero"),
    ("s\n* a\n1\nbox\n0.1 0.1 0.1\n0 0 0\n0 0 0 3\n0 0 0 0\n.\n", 7, "quaternion 0 0 0 3 has norm 3, not 1"),
    ("s\n* a\n1\nmesh\n3 1\n0 0 0\n1 0 0\n0 1 0\n0 1 5\n0 0 0\n0 0 0 1\n0 0 0 0\n.\n", 9, "uses vertex 5"),
    ("s\n* a\n1\nbox\n0.1 0.1 0.1\n0 0 0\n0 0 0 1\n0 0 0 0\n+\n", 9, "expected '*'"),
], ids=["truncated", "plane", "unknown type", "negative size", "zero quaternion", "non-unit quaternion",
        "bad index", "bad marker"])
def test_bad_scene_names_file_and_line(tmp_path, text, line, says):
    path = tmp_path / "bad.scene"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        read_moveit_scene(path)
    assert info.value.line == line and says in str(info.value)
    assert str(info.value).startswith(f"{path}:{line}: ") and "; fix: " in str(info.value)


# --- the cell in a robot's base frame ---------------------------------------------------------

def test_box_in_the_base_frame_of_a_turned_shifted_robot():
    base = base_pose(RobotPlacement("r", (1.0, 2.0, 0.3), (0.0, 0.0, S, S)))  # 90 deg about z
    box = ObstacleEntry("b", "box", (1.0, 3.0, 0.5), size_m=(0.2, 0.4, 0.6))
    sphere = ObstacleEntry("s", "sphere", (0.0, 2.0, 0.3), radius_m=0.1)
    cyl = ObstacleEntry("c", "cylinder", (1.0, 2.0, 1.3), radius_m=0.05, length_m=0.8)
    prims = [p for e in (box, sphere, cyl) for p in entry_primitives(e)]
    obs = obstacles_in_base(prims, base)
    obs.validate()
    assert obs.batch == 1 and obs.count == 3 and obs.pose.dtype == torch.float32
    assert obs.kind.tolist() == [[BOX, SPHERE, CYLINDER]] and obs.valid.all()
    # the box, 1 m along world +y from the base, is 1 m along the base's +x, turned -90 deg
    np.testing.assert_allclose(obs.pose[0, 0, :3, 3], (1.0, 0.0, 0.2), atol=1e-6)
    np.testing.assert_allclose(obs.pose[0, 0, :3, :3], [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-6)
    np.testing.assert_allclose(obs.pose[0, 1, :3, 3], (0.0, 1.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(obs.pose[0, 2, :3, 3], (0.0, 0.0, 1.0), atol=1e-6)
    np.testing.assert_allclose(obs.size[0], [[0.1, 0.2, 0.3], [0.1, 0, 0], [0.05, 0.4, 0]], atol=1e-7)
    assert floor_in_base(0.1, base) == pytest.approx(-0.2)
    assert obstacles_in_base([], base).count == 0


def test_floor_in_base_refuses_a_tilted_base():
    tilted = np.eye(4)
    tilted[:3, :3] = quat_to_matrix((0.1, 0.0, 0.0, 1.0))
    with pytest.raises(CellError, match="rotation about z"):
        floor_in_base(0.0, tilted)


def _box_mesh(*parts):
    meshes = []
    for size, centre in parts:
        m = trimesh.creation.box(size)
        m.apply_translation(centre)
        meshes.append(m)
    return trimesh.util.concatenate(meshes)


MESHES = {
    "bracket": lambda: trimesh.load(DATA / "bracket.obj", force="mesh"),
    "shelf": lambda: _box_mesh(*[([0.8, 0.3, 0.02], [0, 0, z]) for z in (0, 0.3, 0.6, 0.9)],
                               ([0.02, 0.3, 0.92], [-0.41, 0, 0.45]), ([0.02, 0.3, 0.92], [0.41, 0, 0.45])),
    "torus": lambda: trimesh.creation.torus(major_radius=0.2, minor_radius=0.04),
    "sphere": lambda: trimesh.creation.icosphere(subdivisions=3, radius=0.1),
    "random hull": lambda: trimesh.convex.convex_hull(np.random.default_rng(1).normal(size=(60, 3)) * [0.2, 0.1, 0.05]),
    "table": lambda: _box_mesh(([1.0, 0.6, 0.03], [0, 0, 0.735]),
                               *[([0.05, 0.05, 0.72], [x, y, 0.36]) for x in (-0.45, 0.45) for y in (-0.25, 0.25)]),
}
# measured box volume / convex hull volume: bracket 0.28, shelf 0.15, torus 0.96, sphere 1.44, random hull 1.85,
# table 0.07
VOLUME_BOUND = {"bracket": 0.35, "shelf": 0.2, "torus": 1.2, "sphere": 1.6, "random hull": 2.1, "table": 0.1}


def _mesh_body(mesh) -> Body:
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    bvh = fcl.BVHModel()
    bvh.beginModel(len(v), len(f))
    bvh.addSubModel(v, f.astype(np.int32))
    bvh.endModel()
    return Body(bvh, "mesh", v[f], v.min(axis=0), v.max(axis=0), v[0])


def _primitive_bodies(obs) -> list[Body]:
    bodies = []
    for k in range(obs.count):
        body = primitive_body(int(obs.kind[0, k]), obs.size[0, k].double().numpy())
        body.set_pose(obs.pose[0, k].double().numpy())
        bodies.append(body)
    return bodies


@pytest.mark.parametrize("name", list(MESHES))
def test_mesh_boxes_miss_nothing_fcl_finds(name):
    """Random boxes and spheres that touch the mesh (FCL, or one inside the other) touch a box too."""
    mesh = MESHES[name]()
    rng = np.random.default_rng(7)
    pose = np.eye(4)
    pose[:3, :3] = quat_to_matrix(rng.normal(size=4))
    pose[:3, 3] = (0.4, -0.2, 0.6)
    entry = ObstacleEntry(name, "mesh", tuple(pose[:3, 3]), tuple(_quat(pose)), mesh_vertices=np.asarray(mesh.vertices),
                          mesh_faces=np.asarray(mesh.faces))
    prims = entry_primitives(entry)
    assert 1 <= len(prims) <= 8 and all(p.kind == "box" for p in prims)
    base = base_pose(RobotPlacement("r", (0.1, 0.2, 0.0), (0.0, 0.0, 0.5, math.sqrt(0.75))))
    obs = obstacles_in_base(prims, base)  # checked where the robot sees them: in its base frame
    boxes = _primitive_bodies(obs)
    body = _mesh_body(mesh)
    body.set_pose(np.linalg.inv(base) @ pose)
    # every vertex inside some box
    world = (body.pose[:3, :3] @ np.asarray(mesh.vertices).T).T + body.pose[:3, 3]
    assert all(any(b.contains(p) for b in boxes) for p in world)
    request = fcl.CollisionRequest(num_max_contacts=1)
    lo, hi = world.min(axis=0), world.max(axis=0)
    surface = trimesh.sample.sample_surface(mesh, 200, seed=3)[0]
    surface = (body.pose[:3, :3] @ surface.T).T + body.pose[:3, 3]
    hits = 0
    for i in range(400):
        size = rng.uniform(0.002, 0.08)
        query = primitive_body(BOX, np.full(3, size) * rng.uniform(0.3, 1, 3)) if i % 2 else \
            primitive_body(SPHERE, np.array([size]))
        q = np.eye(4)
        q[:3, :3] = quat_to_matrix(rng.normal(size=4))
        q[:3, 3] = rng.uniform(lo - 0.05, hi + 0.05) if i % 4 < 2 else surface[i // 2] + rng.normal(0, 0.02, 3)
        query.set_pose(q)
        if touches(body, query, request):
            hits += 1
            assert any(touches(b, query, request) for b in boxes), f"query {i} touches the mesh but no box"
    assert hits >= 40  # the test exercised contacts
    ratio = sum(p.volume() for p in prims) / hull_volume(np.asarray(mesh.vertices))
    assert ratio <= VOLUME_BOUND[name], ratio


def _quat(pose):
    from tscli.kinematics.rotations_np import matrix_to_quat
    return matrix_to_quat(pose[:3, :3])


def test_shelf_mesh_keeps_its_bins_free():
    """The shelf becomes its boards and sides: the middle of a bin is free."""
    mesh = MESHES["shelf"]()
    boxes = enclosing_boxes(mesh.vertices, mesh.faces)
    assert len(boxes) == 6
    bin_centre = np.array([0.0, 0.0, 0.15])
    for pose, size in boxes:
        local = pose[:3, :3].T @ (bin_centre - pose[:3, 3])
        assert (np.abs(local) > size / 2).any()
    assert sum(np.prod(s) for _, s in boxes) <= 1.2 * mesh.volume


def test_a_box_inside_a_closed_mesh_keeps_the_solid():
    """A region no face crosses, inside a closed mesh, is kept whole (its corners are inside)."""
    cube = trimesh.creation.box([1.0, 1.0, 1.0])
    tri = np.asarray(cube.vertices)[np.asarray(cube.faces)]
    assert inside(np.array([[0.1, 0.2, -0.3], [0.7, 0, 0], [0.49, 0.48, 0.47]]), tri).tolist() == [True, False, True]
    region = (np.array([-0.2, -0.1, 0.0]), np.array([0.1, 0.3, 0.2]))
    tight = _tighten(region, tri.min(axis=1), tri.max(axis=1), tri)
    np.testing.assert_allclose(np.concatenate(tight), np.concatenate(region))
    # half outside: shrunk to the cube's face at x = 0.5
    tight = _tighten((np.array([0.3, 0.0, 0.0]), np.array([0.9, 0.1, 0.1])), tri.min(axis=1), tri.max(axis=1), tri)
    np.testing.assert_allclose(np.concatenate(tight), [0.3, 0.0, 0.0, 0.5, 0.1, 0.1])


def test_cell_primitives_of_the_valid_file():
    p = load_process(DATA / "valid.toml")
    prims = cell_primitives(p)
    names = [q.name for q in prims]
    assert names[:3] == ["wall", "column", "lamp"] and names[-4:] == ["guard/0", "guard/1", "post/0", "ball/0"]
    mesh_boxes = [q for q in prims if q.name.startswith("bracket/")]
    assert 1 <= len(mesh_boxes) <= 8 and all(isinstance(q, Primitive) for q in prims)
    bracket = p.obstacles[3]
    world = (quat_to_matrix(bracket.quat_xyzw) @ bracket.mesh_vertices.T).T + bracket.position_m
    for point in world:
        assert any((np.abs(q.pose[:3, :3].T @ (point - q.pose[:3, 3])) <= np.array(q.size_m) / 2).all()
                   for q in mesh_boxes)


# --- the tool ---------------------------------------------------------------------------------

def test_tool_capsules_and_tcp():
    default = ToolGeometry.default()
    assert tool_geometry(None, default) is default and np.array_equal(tcp_offset(None), np.eye(4))
    spec = ToolSpec((0.0, 0.0, 0.12), (0.0, 0.0, S, S), (((0.0, 0.0, 0.0), (0.0, 0.0, 0.1), 0.03),))
    geo = tool_geometry(spec, default)
    assert len(geo.capsules) == 1 and geo.capsules[0].p1 == (0.0, 0.0, 0.1) and geo.capsules[0].radius == 0.03
    offset = tcp_offset(spec)
    np.testing.assert_allclose(offset[:3, 3], (0, 0, 0.12))
    np.testing.assert_allclose(offset[:3, 0], (0, 1, 0), atol=1e-12)
    assert tool_geometry(ToolSpec(), default) is default  # a TCP-only [tool] keeps the default capsule


def test_tool_mesh_becomes_enclosing_capsules():
    gripper = _box_mesh(([0.06, 0.06, 0.04], [0, 0, 0.02]), ([0.01, 0.02, 0.08], [0.025, 0, 0.08]),
                        ([0.01, 0.02, 0.08], [-0.025, 0, 0.08]))
    spec = ToolSpec(mesh_vertices=np.asarray(gripper.vertices), mesh_faces=np.asarray(gripper.faces))
    geo = tool_geometry(spec, ToolGeometry.default())
    assert 1 <= len(geo.capsules) <= 4
    dist = np.min([point_capsule_distance(np.asarray(gripper.vertices), c) for c in geo.capsules], axis=0)
    assert dist.max() <= 0.0
