"""Hand-built feasibility cases on the built-in LR Mate pack, checked by torch and by FCL."""

from pathlib import Path

import numpy as np
import pytest
import torch

import robot_packs
from tscli.collision.config import FeasibilityConfig
from tscli.collision.fcl_reference import FclReference
from tscli.collision.model import CollisionModel, CollisionModelError
from tscli.collision.obstacles import Box, Cylinder, ObstacleError, Obstacles, Sphere
from tscli.collision.pk_poses import PkLinkPoses
from tscli.collision.tool import ToolGeometry
from tscli.errors import TaskspaceError
from tscli.robots.pack import load_pack

ROBOT = "lrmate200id4s"
WORKSPACE = FeasibilityConfig(workspace_lo=(-0.8, -0.8, 0.0), workspace_hi=(0.8, 0.8, 1.2), distance_cutoff=0.1)
FOLDED = [0.0, 0.0, -1.2, 0.0, 0.0, 0.0]  # J3 at its lower limit: forearm folded onto the shoulder
TOOL_DOWN_LOW = [0.0, 2.09, 0.5, 0.0, -1.57, 0.0]  # leaning forward, tool pointing into the floor


@pytest.fixture(scope="module")
def setup():
    pack = load_pack(Path(robot_packs.__file__).parent / ROBOT)
    fk = PkLinkPoses(pack)
    model = CollisionModel.from_pack(pack, fk.link_names, config=WORKSPACE)
    return pack, fk, model, FclReference(pack, model)


def _run(setup, qs, obstacles=None):
    pack, fk, model, ref = setup
    q = torch.tensor(qs, dtype=torch.float64)
    poses = fk(q)
    return model.check(poses.float(), q.float(), obstacles), ref.check(poses.numpy(), obstacles), poses


def _capsule_world(setup, link, q):
    pack, fk, model, _ = setup
    pose = fk(torch.tensor([q], dtype=torch.float64))[0, fk.link_names.index(link)].numpy()
    cap = next(lc for lc in pack.links if lc.link == link).capsules[0]
    ends = [pose[:3, :3] @ np.array(p) + pose[:3, 3] for p in (cap.p0, cap.p1)]
    return ends[0], ends[1], cap.radius


def test_home_is_free(setup):
    pack = setup[0]
    report, ref, _ = _run(setup, [pack.home])
    assert bool(report.feasible[0])
    for name in ref.CATEGORIES:
        assert not getattr(ref, name)[0], name
    assert report.min_self_distance[0] > 0 and report.min_tool_distance[0] > 0 and report.min_floor_distance[0] > 0
    assert torch.isinf(report.min_obstacle_distance[0])  # no obstacles


def test_folded_arm_is_a_self_collision(setup):
    report, ref, _ = _run(setup, [FOLDED])
    assert ref.self_collision[0] and bool(report.self_collision[0])
    assert report.min_self_distance[0] < 0
    assert not bool(report.feasible[0])


def test_link_through_a_box_is_an_obstacle_collision(setup):
    pack = setup[0]
    a, b, _ = _capsule_world(setup, "link_4", list(pack.home))
    mid = tuple(float(x) for x in 0.5 * (a + b))
    obstacles = Obstacles.from_specs([[Box(center=mid, half_extents=(0.02, 0.3, 0.02))]])
    report, ref, _ = _run(setup, [pack.home], obstacles)
    assert ref.obstacle_collision[0] and bool(report.obstacle_collision[0])
    assert not bool(report.self_collision[0]) and not bool(report.tool_collision[0])


def test_obstacle_wholly_inside_a_link_is_found_by_both(setup):
    pack = setup[0]
    a, b, _ = _capsule_world(setup, "link_2", list(pack.home))
    mid = tuple(float(x) for x in 0.5 * (a + b))
    obstacles = Obstacles.from_specs([[Sphere(center=mid, radius=0.01)]])
    report, ref, _ = _run(setup, [pack.home], obstacles)
    assert ref.obstacle_collision[0] and bool(report.obstacle_collision[0])


def test_tool_below_the_floor_is_a_floor_and_workspace_violation(setup):
    report, ref, poses = _run(setup, [TOOL_DOWN_LOW])
    assert poses[0, -1, 2, 3] < 0  # tool link origin below z = 0
    assert ref.floor_violation[0] and bool(report.floor_violation[0])
    assert ref.workspace_violation[0] and bool(report.workspace_violation[0])
    assert report.min_floor_distance[0] < 0
    assert not bool(report.self_collision[0])


def test_tool_touching_an_obstacle_is_a_tool_collision_only(setup):
    pack = setup[0]
    tip = setup[1](torch.tensor([pack.home], dtype=torch.float64))[0, -1]
    centre = tip[:3, 3] + 0.05 * tip[:3, 2]  # tool capsule end along tool z
    obstacles = Obstacles.from_specs([[Sphere(center=tuple(centre.tolist()), radius=0.01)]])
    report, ref, _ = _run(setup, [pack.home], obstacles)
    assert ref.tool_collision[0] and bool(report.tool_collision[0])
    assert not bool(report.obstacle_collision[0])


@pytest.mark.parametrize("gap", [0.05, 0.01, 0.002])
def test_near_misses_are_not_flagged_and_distances_are_exact(setup, gap):
    pack = setup[0]
    a, b, r = _capsule_world(setup, "link_4", list(pack.home))
    mid = 0.5 * (a + b)
    sphere_r, half = 0.03, 0.02
    # sphere above the capsule and an axis-aligned box and cylinder beside it, each `gap` away
    sphere = Sphere(center=tuple(mid + [0.0, 0.0, r + gap + sphere_r]), radius=sphere_r)
    box = Box(center=tuple(mid + [0.0, r + gap + half, 0.0]), half_extents=(half, half, half))
    cyl = Cylinder(center=tuple(mid + [0.0, -(r + gap + half), 0.0]), radius=half, half_length=0.05)
    for spec in (sphere, box, cyl):
        obstacles = Obstacles.from_specs([[spec]])
        report, ref, _ = _run(setup, [pack.home], obstacles)
        assert not ref.obstacle_collision[0]
        assert not bool(report.obstacle_collision[0]), spec
        assert float(report.min_obstacle_distance[0]) == pytest.approx(gap, abs=5e-4)
        assert float(report.min_obstacle_distance[0]) <= gap + 1e-5


def test_joint_limits_and_ik_failure_flags(setup):
    pack, fk, model, _ = setup
    q = torch.tensor([pack.home, pack.home, pack.home], dtype=torch.float64)
    q[1, 0] = pack.upper[0] + 1e-3
    q[2, 2] = pack.lower[2] - 1e-3
    report = model.check(
        fk(q).float(), q.float(),
        position_error=torch.tensor([0.0, 0.0, 2e-4]), angle_error=torch.tensor([2e-3, 0.0, 0.0]),
    )
    assert report.joint_limit_violation.tolist() == [False, True, True]
    assert report.ik_failure.tolist() == [True, False, True]
    assert report.feasible.tolist() == [False, False, False]
    assert model.check(fk(q[:1]).float(), q[:1].float(), position_error=torch.zeros(1)).feasible.tolist() == [True]


def test_batch_rows_are_independent_and_invalid_slots_ignored(setup):
    pack, fk, model, _ = setup
    a, b, _ = _capsule_world(setup, "link_4", list(pack.home))
    mid = tuple(float(x) for x in 0.5 * (a + b))
    hit = Sphere(center=mid, radius=0.02)
    far = Box(center=(2.0, 2.0, 2.0), half_extents=(0.1, 0.1, 0.1))
    scenes = [[hit], [far], [far, hit], []]
    obstacles = Obstacles.from_specs(scenes, count=3)
    q = torch.tensor([pack.home] * 4 + [FOLDED], dtype=torch.float64)
    obstacles5 = Obstacles.from_specs(scenes + [[far]], count=3)
    batch = model.check(fk(q).float(), q.float(), obstacles5)
    assert batch.obstacle_collision.tolist() == [True, False, True, False, False]
    assert batch.self_collision.tolist() == [False, False, False, False, True]
    for i, scene in enumerate(scenes):
        single = model.check(fk(q[i : i + 1]).float(), q[i : i + 1].float(), Obstacles.from_specs([scene], count=3))
        assert torch.equal(single.obstacle_collision, batch.obstacle_collision[i : i + 1])
        assert torch.allclose(single.min_obstacle_distance, batch.min_obstacle_distance[i : i + 1])
    # a colliding obstacle in a slot marked invalid is ignored
    obstacles.valid[0, 0] = False
    assert not bool(model.check(fk(q[:4]).float(), None, obstacles).obstacle_collision[0])


def test_one_obstacle_set_broadcasts_over_the_batch(setup):
    pack, fk, model, _ = setup
    a, b, _ = _capsule_world(setup, "link_4", list(pack.home))
    mid = tuple(float(x) for x in 0.5 * (a + b))
    q = torch.tensor([pack.home, FOLDED], dtype=torch.float64)
    report = model.check(fk(q).float(), None, Obstacles.from_specs([[Sphere(center=mid, radius=0.02)]]))
    assert report.obstacle_collision.tolist() == [True, False]


def test_tool_skip_rule_and_floor_links(setup):
    pack, fk, model, _ = setup
    assert model.tool_links == ("base_link", "link_1", "link_2", "link_3")  # wrist links touch the tool
    # the base stands on the floor, and link_1 turns about the vertical J1 axis above it: its
    # height never changes, so neither is floor-checked
    assert model.floor_links == ("link_2", "link_3", "link_4", "link_5", "link_6")


def test_constant_height_link_below_the_floor_is_checked(setup):
    """With the floor above link_1's lowest mesh point, link_1 violates in every configuration,
    so it stays in the floor check and the home pose is flagged."""
    import trimesh

    pack, fk, _, _ = setup
    mesh = trimesh.load(next(lc.mesh for lc in pack.links if lc.link == "link_1"), force="mesh")
    q = torch.tensor([pack.home], dtype=torch.float64)
    pose = fk(q)[0, fk.link_names.index("link_1")].numpy()
    lowest = float((mesh.vertices @ pose[:3, :3].T + pose[:3, 3])[:, 2].min())
    below = CollisionModel.from_pack(pack, fk.link_names, tool=ToolGeometry.none(),
                                     config=FeasibilityConfig(floor_z=lowest + 0.01))
    above = CollisionModel.from_pack(pack, fk.link_names, tool=ToolGeometry.none(),
                                     config=FeasibilityConfig(floor_z=lowest - 0.01))
    assert "link_1" in below.floor_links and "link_1" not in above.floor_links
    assert bool(below.check(fk(q).float()).floor_violation[0])


def test_no_tool_reports_no_tool_collision(setup):
    pack, fk, _, _ = setup
    model = CollisionModel.from_pack(pack, fk.link_names, tool=ToolGeometry.none())
    report = model.check(fk(torch.tensor([pack.home], dtype=torch.float64)).float())
    assert not bool(report.tool_collision[0]) and torch.isinf(report.min_tool_distance[0])


def test_bad_inputs_raise_taskspace_errors(setup):
    pack, fk, model, _ = setup
    with pytest.raises(CollisionModelError):
        CollisionModel.from_pack(pack, ["base_link", "link_1"])
    with pytest.raises(CollisionModelError):
        model.check(torch.zeros(2, 3, 4, 4))
    with pytest.raises(CollisionModelError):
        model.check(fk(torch.zeros(1, 6, dtype=torch.float64)).float(), torch.zeros(1, 5))
    with pytest.raises(ObstacleError):
        Obstacles.from_specs([[Sphere(center=(0, 0, 0), radius=-1.0)]])
    with pytest.raises(ObstacleError):
        Obstacles.from_specs([[Sphere(center=(0, 0, 0), radius=1.0)] * 3], count=2)
    assert issubclass(CollisionModelError, TaskspaceError) and issubclass(ObstacleError, TaskspaceError)


def test_works_on_the_fused_kinematics_frames(setup):
    """The model maps capsules by name, so tscli.kinematics' frame list works as well as pk's."""
    from tscli.kinematics import Kinematics

    pack, fk, model, _ = setup
    kin = Kinematics.from_pack(pack, dtype=torch.float32)
    fused = CollisionModel.from_pack(pack, kin.link_names, config=WORKSPACE)
    q = torch.tensor([pack.home, FOLDED, TOOL_DOWN_LOW], dtype=torch.float32)
    mine, ref = fused.check(kin.link_poses(q), q), model.check(fk(q.double()).float(), q)
    for name in mine.FLAGS:
        assert torch.equal(getattr(mine, name), getattr(ref, name)), name
    assert torch.allclose(mine.min_self_distance, ref.min_self_distance, atol=1e-5)


def test_obstacle_tensor_validation():
    good = Obstacles.from_specs([[Box(center=(0, 0, 0), half_extents=(0.1, 0.1, 0.1)), Cylinder((1, 0, 0), 0.1, 0.2)]])
    good.validate()
    bad_kind = Obstacles(good.kind.clone(), good.pose, good.size, good.valid)
    bad_kind.kind[0, 0] = 7
    bad_size = Obstacles(good.kind, good.pose, good.size.clone(), good.valid)
    bad_size.size[0, 1, 1] = 0.0  # cylinder half-length
    bad_shape = Obstacles(good.kind, good.pose[:, :, :3], good.size, good.valid)
    for bad in (bad_kind, bad_size, bad_shape):
        with pytest.raises(ObstacleError):
            bad.validate()
    unused = Obstacles(bad_kind.kind, good.pose, good.size, good.valid.clone())
    unused.valid[0, 0] = False  # a bad kind in an unused slot is fine
    unused.validate()
