"""One heterogeneous feasibility check (`MultiRobotCollision`) against the per-robot checks."""

from pathlib import Path

import pytest
import torch

import robot_packs
from tscli.collision.config import FeasibilityConfig
from tscli.collision.model import CollisionModel, CollisionModelError
from tscli.collision.multi import MultiRobotCollision
from tscli.collision.scenes import random_obstacles
from tscli.kinematics.kinematics import Kinematics
from tscli.kinematics.multi import MultiRobotKinematics
from tscli.robots.pack import load_pack

ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")


@pytest.fixture(scope="module")
def robots():
    out = []
    for i, robot in enumerate(ROBOTS):
        pack = load_pack(Path(robot_packs.__file__).parent / robot)
        kin = Kinematics.from_pack(pack)
        half = 0.6 + 0.2 * i  # a different workspace box per robot
        cfg = FeasibilityConfig(workspace_lo=(-half, -half, 0.0), workspace_hi=(half, half, 1.3),
                                ik_position_tol=0.005, ik_angle_tol=0.03)
        out.append((pack, kin, CollisionModel.from_pack(pack, kin.link_names, config=cfg)))
    return out


def _interleaved(n: int) -> torch.Tensor:
    return torch.arange(n) % len(ROBOTS)


def _random_batch(robots, B: int, g: torch.Generator, overshoot: float = 0.0):
    """Interleaved robots, their kinematics and padded joints drawn over the limits widened by
    `overshoot` of the range on each side (so joint-limit flags occur)."""
    index = _interleaved(B)
    multi_kin = MultiRobotKinematics([k for _, k, _ in robots], index)
    q = torch.zeros(B, multi_kin.dof)
    for r, (_, kin, _) in enumerate(robots):
        rows = (index == r).nonzero().flatten()
        u = torch.rand(rows.numel(), kin.dof, generator=g) * (1 + 2 * overshoot) - overshoot
        q[rows, : kin.dof] = kin.lower + (kin.upper - kin.lower) * u
    return index, multi_kin, q


@pytest.mark.parametrize("with_obstacles", [False, True])
def test_multi_check_equals_per_robot_checks(robots, with_obstacles):
    g = torch.Generator().manual_seed(3)
    B = 600
    index, multi_kin, q = _random_batch(robots, B, g, overshoot=0.05)
    obstacles = random_obstacles(B, 3, g, reach=0.8, centre_z=0.4, min_count=0) if with_obstacles else None
    pos_err = torch.rand(B, generator=g) * 0.01
    ang_err = torch.rand(B, generator=g) * 0.06
    multi = MultiRobotCollision([m for _, _, m in robots], index)
    poses = multi_kin.link_poses(q)
    report = multi.check(poses, q, obstacles, pos_err, ang_err)
    flags_seen = {name: 0 for name in report.FLAGS}
    for r, (pack, kin, model) in enumerate(robots):
        rows = (index == r).nonzero().flatten()
        sub_obs = None
        if obstacles is not None:
            sub_obs = type(obstacles)(obstacles.kind[rows], obstacles.pose[rows], obstacles.size[rows],
                                      obstacles.valid[rows])
        ref = model.check(kin.link_poses(q[rows, : kin.dof]), q[rows, : kin.dof], sub_obs, pos_err[rows], ang_err[rows])
        for name, value in ref.as_dict().items():
            got = getattr(report, name)[rows]
            if value.dtype == torch.bool:
                assert torch.equal(got, value), f"{pack.id} {name}"
                flags_seen[name] += int(value.sum())
            else:
                finite = torch.isfinite(value)
                assert torch.equal(finite, torch.isfinite(got)), f"{pack.id} {name}"
                assert torch.allclose(got[finite], value[finite], atol=1e-5), f"{pack.id} {name}"
        if obstacles is not None:
            assert torch.allclose(report.obstacle_clearance[rows], ref.obstacle_clearance, atol=1e-5)
        assert torch.allclose(multi.tool_poses(poses)[rows], kin.fk(q[rows, : kin.dof]), atol=1e-5)
    expected = ["self_collision", "workspace_violation", "floor_violation", "joint_limit_violation", "ik_failure"]
    if with_obstacles:
        expected += ["obstacle_collision", "tool_collision"]
    for name in expected:  # the comparison above must not be vacuous
        assert flags_seen[name] > 0, name


def test_multi_check_rejects_mismatched_batch(robots):
    multi = MultiRobotCollision([m for _, _, m in robots], _interleaved(6))
    kin = MultiRobotKinematics([k for _, k, _ in robots], _interleaved(4))
    with pytest.raises(CollisionModelError, match="batch 4"):
        multi.check(kin.link_poses(torch.zeros(4, kin.dof)))
    with pytest.raises(CollisionModelError, match="robot_index"):
        multi.set_robot_index(torch.tensor([0, 5]))


def test_body_points_lie_on_the_arm_at_the_reported_clearance(robots):
    from tscli.collision.obstacles import SPHERE

    g = torch.Generator().manual_seed(5)
    B = 300
    index, multi_kin, q = _random_batch(robots, B, g)
    obstacles = random_obstacles(B, 2, g, reach=0.8, centre_z=0.4)
    obstacles.kind[:] = SPHERE  # spheres: the exact distance is |centre − segment| − radii
    obstacles.size[..., 1:] = 0.0
    multi = MultiRobotCollision([m for _, _, m in robots], index)
    report = multi.check(multi_kin.link_poses(q), q, obstacles, body_points=True)
    centre = obstacles.pose[..., :3, 3]
    gap = (report.obstacle_body_point - centre).norm(dim=-1) - obstacles.size[..., 0]  # (B, K)
    near = report.obstacle_clearance < multi.config.distance_cutoff  # exact there
    max_radius = float(multi.capsule_radius.max())
    assert near.sum() > 20
    assert (gap[near] >= report.obstacle_clearance[near] - 1e-4).all()
    assert (gap[near] <= report.obstacle_clearance[near] + max_radius + 1e-4).all()
    assert ((report.obstacle_body_point.norm(dim=-1)) < 2.0).all()  # on the arm, not at a padded capsule


def test_obstacles_repeat_tiles_or_interleaves_the_batch():
    g = torch.Generator().manual_seed(1)
    obstacles = random_obstacles(3, 2, g, reach=0.8, centre_z=0.4)
    tiled, inter = obstacles.repeat(4), obstacles.repeat(4, interleave=True)
    assert tiled.batch == inter.batch == 12 and tiled.count == 2
    for name in ("kind", "pose", "size", "valid"):
        src = getattr(obstacles, name)
        assert torch.equal(getattr(tiled, name)[7], src[7 % 3])
        assert torch.equal(getattr(inter, name)[7], src[7 // 4])
