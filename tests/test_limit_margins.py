"""Joint-limit margins in task space (`tscli.env.limit_margins`) and their observation term."""

from __future__ import annotations

import torch

from tscli.env.config import EnvConfig
from tscli.env.limit_margins import LIMIT_MARGIN_FEATURES, joint_limit_margins
from tscli.env.reach_env import ReachEnv
from tscli.kinematics.kinematics import Kinematics
from tscli.kinematics.multi import MultiRobotKinematics
from tscli.robots.registry import discover


def _mixed_kinematics():
    registry = discover()
    kins = [Kinematics.from_pack(registry.get(r), dtype=torch.float64) for r in ("lrmate200id4s", "crx10ia", "gofa5")]
    return MultiRobotKinematics(kins, torch.tensor([0, 1, 2, 0, 1, 2]))


def _mid_range(kin, spread: float, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(kin.lower.shape, generator=g, dtype=torch.float64) - 0.5
    q = (kin.lower + kin.upper) / 2 + spread * (kin.upper - kin.lower) * u
    return torch.where(kin.joint_mask, q, torch.zeros_like(q))


def test_following_a_twist_for_its_margin_puts_a_joint_exactly_on_its_limit():
    kin = _mixed_kinematics()
    q = _mid_range(kin, 0.4)
    _, J = kin.fk_and_jacobian(q)
    margins = joint_limit_margins(J, q, kin.lower, kin.upper, kin.joint_mask, damping=0.0)
    assert margins.shape == (6, LIMIT_MARGIN_FEATURES) and (margins > 0).all() and torch.isfinite(margins).all()
    rates = torch.linalg.pinv(J)  # (B, n, 6): exact inverse away from singularities
    for k in range(12):
        twist = torch.zeros(6, 6, dtype=torch.float64)
        twist[:, k // 2] = 1.0 if k % 2 == 0 else -1.0
        q_end = q + (rates @ twist[..., None])[..., 0] * margins[:, k, None]
        gap = torch.minimum(kin.upper - q_end, q_end - kin.lower).masked_fill(~kin.joint_mask, float("inf"))
        # every real joint stays inside its limits, and the first one to reach a limit is on it
        assert (gap.amin(dim=1).abs() < 1e-9).all(), (k, gap.amin(dim=1))


def test_a_joint_on_its_limit_blocks_the_twists_that_drive_it_further_and_only_those():
    kin = _mixed_kinematics()
    q = _mid_range(kin, 0.2, seed=3)
    q[:, 0] = kin.upper[:, 0]  # base joint on its upper limit: rotating the tool about +z needs q1 to grow
    _, J = kin.fk_and_jacobian(q)
    margins = joint_limit_margins(J, q, kin.lower, kin.upper, kin.joint_mask)
    plus_rz, minus_rz = margins[:, 10], margins[:, 11]
    assert (margins.amin(dim=1) < 1e-9).all()
    assert ((plus_rz < 1e-9) ^ (minus_rz < 1e-9)).all(), "exactly one of ±rz is blocked"
    assert (margins.amax(dim=1) > 0.05).all(), "the other directions stay open"


def test_observation_term_adds_twelve_features_in_zero_one():
    registry = discover()
    plain = EnvConfig(num_envs=6, robots=["crx10ia", "gofa5"])
    plain.targets.pool_size = 64
    with_margins = EnvConfig(num_envs=6, robots=["crx10ia", "gofa5"], observe_limit_margins=True)
    with_margins.targets.pool_size = 64
    a = ReachEnv(plain, [registry.get(r) for r in plain.robots])
    b = ReachEnv(with_margins, [registry.get(r) for r in with_margins.robots])
    obs_a, obs_b = a.get_observations()["policy"], b.get_observations()["policy"]
    assert obs_b.shape[1] == obs_a.shape[1] + LIMIT_MARGIN_FEATURES
    obs_b, _, _, _ = b.step(torch.zeros(6, 6))
    assert torch.isfinite(obs_b).all()
