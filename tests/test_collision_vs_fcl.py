"""The batched capsule check misses no collision that FCL finds on the meshes (random scenes)."""

from pathlib import Path

import fcl
import numpy as np
import pytest
import torch
import trimesh

import robot_packs
from tscli.collision.config import FeasibilityConfig
from tscli.collision.fcl_reference import FclResult, primitive_body, touches, winding_number
from tscli.collision.model import CollisionModel
from tscli.collision.obstacles import BOX, CYLINDER, SPHERE
from tscli.collision.validation import random_scenes, validate_against_fcl
from tscli.robots.pack import load_pack

CONFIG = FeasibilityConfig(workspace_lo=(-0.6, -0.6, 0.05), workspace_hi=(0.6, 0.6, 1.0))
MAX_FALSE_ALARM_RATE = 0.1


def _check_robot(robot_id: str, n: int, seed: int):
    pack = load_pack(Path(robot_packs.__file__).parent / robot_id)
    scenes = random_scenes(pack, n, obstacles=8, seed=seed, min_count=4)
    model = CollisionModel.from_pack(pack, scenes.link_names, config=CONFIG)
    stats = validate_against_fcl(pack, model, scenes)
    for name in FclResult.CATEGORIES:
        s = stats[name]
        assert s.missed == 0, f"{robot_id} {name}: {s}"
        assert s.false_alarm_rate <= MAX_FALSE_ALARM_RATE, f"{robot_id} {name}: {s}"
    # the scenes exercise every collision category
    for name in ("self_collision", "obstacle_collision", "tool_collision", "floor_violation"):
        assert stats[name].fcl_positive > 0, f"{robot_id} {name}: no positives in {n} scenes"
    return stats


@pytest.mark.parametrize("robot_id", robot_packs.BUILTIN_IDS)
def test_no_missed_collision_1000_configs(robot_id):
    _check_robot(robot_id, 1000, seed=11)


@pytest.mark.slow
@pytest.mark.parametrize("robot_id", robot_packs.BUILTIN_IDS)
def test_no_missed_collision_10000_configs(robot_id):
    stats = _check_robot(robot_id, 10000, seed=12)
    for name, s in stats.items():
        print(f"{robot_id} {name}: fcl={s.fcl_positive} torch={s.torch_positive} missed={s.missed} "
              f"false_alarms={s.false_alarms} rate={s.false_alarm_rate:.4f}")


def test_winding_number_inside_outside():
    box = trimesh.creation.box([0.2, 0.4, 0.6])
    tri = np.asarray(box.vertices)[np.asarray(box.faces)]
    pts = np.array([[0.0, 0.0, 0.0], [0.09, 0.19, 0.29], [0.11, 0.0, 0.0], [0.0, 0.0, 0.31], [1.0, 1.0, 1.0]])
    w = winding_number(pts, tri)
    assert np.allclose(w[:2], 1.0) and np.allclose(w[2:], 0.0, atol=1e-9)


@pytest.mark.parametrize("kind,size", [(BOX, [0.1, 0.2, 0.3]), (SPHERE, [0.1, 0, 0]), (CYLINDER, [0.1, 0.2, 0])])
def test_reference_finds_containment_that_fcl_surfaces_miss(kind, size):
    outer = primitive_body(kind, np.array(size, dtype=float))
    inner = primitive_body(SPHERE, np.array([0.01]))
    pose = np.eye(4)
    pose[:3, 3] = [0.3, 0.0, 0.0]
    outer.set_pose(pose)
    inner.set_pose(pose)
    req = fcl.CollisionRequest()
    assert touches(inner, outer, req)
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.0]
    inner.set_pose(far)
    assert not touches(inner, outer, req)


def test_torch_and_fcl_agree_on_tool_box_distance():
    """Golden-section distances stay below FCL's exact capsule–box distance, within the slack."""
    pack = load_pack(Path(robot_packs.__file__).parent / "gofa5")
    from tscli.collision.pk_poses import PkLinkPoses
    from tscli.collision.scenes import random_obstacles
    from tscli.collision.fcl_reference import FclReference

    fk = PkLinkPoses(pack)
    model = CollisionModel.from_pack(pack, fk.link_names, config=FeasibilityConfig(distance_cutoff=10.0))
    ref = FclReference(pack, model)
    g = torch.Generator().manual_seed(5)
    n = 200
    q = torch.tensor([pack.home] * n, dtype=torch.float64)
    poses = fk(q)
    tip = poses[0, model.tool_link_index, :3, 3]
    obstacles = random_obstacles(n, 1, g, reach=0.3, centre_z=float(tip[2]), dtype=torch.float64)
    obstacles.pose[:, 0, :2, 3] += tip[:2]
    obstacles.kind[:] = BOX
    obstacles.size[:, 0, 2] = 0.05
    from tscli.collision.feasibility import capsule_segments, obstacle_distances

    mdl64 = CollisionModel.from_pack(pack, fk.link_names, config=FeasibilityConfig(distance_cutoff=10.0), dtype=torch.float64)
    a, b = capsule_segments(mdl64, poses)
    d = obstacle_distances(a, b, mdl64.capsule_radius, obstacles, mdl64.config)[:, mdl64.num_robot_capsules, 0]
    tool_body, offset = ref.tool[0]
    exact = []
    for i in range(n):
        tool_body.set_pose(poses[i, model.tool_link_index].numpy() @ offset)
        box = primitive_body(BOX, obstacles.size[i, 0].numpy())
        box.set_pose(obstacles.pose[i, 0].numpy())
        res = fcl.DistanceResult()
        exact.append(fcl.distance(tool_body.obj, box.obj, fcl.DistanceRequest(), res))
    exact = torch.tensor(exact, dtype=torch.float64)
    free = exact > 1e-3
    assert free.sum() > 50
    assert (d[free] <= exact[free] + 1e-6).all()
    assert (exact[free] - d[free] < 1e-3).all()


def test_shrunken_capsules_are_caught():
    """The check has teeth: capsules 10 % thinner than the pack's miss collisions FCL finds."""
    pack = load_pack(Path(robot_packs.__file__).parent / "gofa5")
    scenes = random_scenes(pack, 500, obstacles=8, seed=13, min_count=4)
    model = CollisionModel.from_pack(pack, scenes.link_names, config=CONFIG)
    model.capsule_radius[: model.num_robot_capsules] *= 0.9
    stats = validate_against_fcl(pack, model, scenes)
    assert stats["self_collision"].missed > 0 and stats["obstacle_collision"].missed > 0
