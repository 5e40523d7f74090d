"""`bench ik`'s TRAC-IK baseline and hard-case subset (tscli/bench/ik_bench.py): a few poses each."""

from __future__ import annotations

import math
import sys

import pytest
import torch

from tscli.bench import ik_bench
from tscli.bench.ik_bench import TracIK, confirmed_solved, hard_subset
from tscli.errors import TaskspaceError
from tscli.kinematics import Kinematics
from tscli.robots.registry import get_pack

ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")


def kin64(robot: str, **kw) -> Kinematics:
    return Kinematics.from_pack(get_pack(robot), dtype=torch.float64, **kw)


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


@pytest.mark.parametrize("robot", ROBOTS)
def test_tracik_fk_equals_ours(robot):
    kin = kin64(robot)
    trac = TracIK(kin)
    q = kin.random_q(20, gen(1))
    diff = (trac.fk(q) - kin.fk(q)).abs().max()
    assert float(diff) <= 1e-9
    assert trac.q_init.tolist() == [0.0] * kin.dof  # zero is inside these packs' limits


def test_tracik_on_other_frames_is_refused():
    # our chain ends at the flange, TRAC-IK's at the tool link: the FK check must refuse it
    kin = kin64("lrmate200id4s", tool_link="flange")
    kin.tip_link = get_pack("lrmate200id4s").tool_link
    with pytest.raises(TaskspaceError, match="not the same frames"):
        TracIK(kin)


@pytest.mark.parametrize("robot", ROBOTS)
def test_tracik_solves_reachable_poses_confirmed_by_our_fk(robot):
    kin = kin64(robot)
    trac = TracIK(kin, timeout_s=0.05)  # generous: the machine may be shared
    target = kin.fk(kin.random_q(6, gen(2)))
    out = trac.solve(target)
    ok = confirmed_solved(kin, out["joints"], target)
    assert out["reported"].all() and ok.all()
    assert (out["wall_s"] > 0).all() and out["joints"].shape == (6, kin.dof)
    # the check is ours, not TRAC-IK's: other joints are refused
    assert not confirmed_solved(kin, out["joints"] + 0.01, target).any()


def test_confirmed_solved_refuses_joints_outside_the_limits():
    kin = kin64("gofa5")
    q = kin.random_q(2, gen(3))
    q[0, 2] = kin.upper[2] + 0.01  # the pose of these joints is reached exactly, but out of limits
    assert confirmed_solved(kin, q, kin.fk(q)).tolist() == [False, True]


def test_unreachable_pose_is_not_solved_by_tracik():
    kin = kin64("crx10ia")
    target = kin.fk(torch.zeros(1, kin.dof, dtype=torch.float64))
    target[0, 0, 3] += 5.0  # 5 m away
    out = TracIK(kin, timeout_s=0.002).solve(target)
    assert not out["reported"][0] and not confirmed_solved(kin, out["joints"], target)[0]


@pytest.mark.parametrize("robot", ROBOTS)
def test_hard_subset_picks_limits_and_wrist_singularity_not_a_generic_configuration(robot):
    kin = kin64(robot)
    generic = torch.tensor([0.4, 0.3, 0.2, 0.6, 1.0, 0.5], dtype=torch.float64)
    at_limit = generic.clone()
    at_limit[1] = kin.upper[1]  # J2 at its upper limit
    wrist = generic.clone()
    wrist[4] = 0.01  # θ5 ≈ 0: J4 and J6 axes parallel within 0.6°
    h = hard_subset(kin, torch.stack([generic, at_limit, wrist]))
    assert h["hard"].tolist() == [False, True, True]
    assert h["near_limit"].tolist() == [False, True, False]
    assert h["wrist"].tolist() == [False, False, True]


def test_hard_subset_skips_limits_of_joints_with_more_than_a_turn():
    kin = kin64("lrmate200id4s")  # J6 ±360°: near its limit, q - 2π reaches the same pose mid-range
    q = torch.tensor([[0.4, 0.3, 0.2, 0.6, 1.0, kin.upper[5] - 0.01]], dtype=torch.float64)
    assert not hard_subset(kin, q)["near_limit"][0]
    q[0, 4] = kin.lower[4] + math.radians(4.9)  # J5 ±120°: binding
    assert hard_subset(kin, q)["near_limit"][0]


@pytest.mark.parametrize("robot", ROBOTS)
def test_hard_subset_shoulder_is_the_wrist_point_near_the_base_axis(robot):
    # independent of the Jacobian maths: on these packs the J4/J5 intersection is the origin of
    # joint 5's child link, and J1 is the base z axis
    kin = kin64(robot)
    q = kin.random_q(1500, gen(4))
    child = kin.spec.movable_joints[4].child
    origin = kin.link_poses(q)[:, kin.link_names.index(child), :3, 3]
    expected = origin[:, :2].norm(dim=-1) < ik_bench.HARD_SHOULDER_RADIUS_M
    got = hard_subset(kin, q)["shoulder"]
    assert int(expected.sum()) >= 20 and torch.equal(got, expected)


def test_bench_without_pytracik_reports_ours_and_says_why(monkeypatch, capsys):
    from tscli.cli.bench_cmd import _print_tracik

    monkeypatch.setitem(sys.modules, "pytracik", None)  # `import pytracik` raises ImportError
    r = ik_bench.run_ik_bench(batch=6, global_poses=6, baseline_global_poses=0, repeats=1)
    assert r["tracik"]["available"] is False and "pytracik" in r["tracik"]["reason"]
    assert "speedup_vs_tracik" not in r
    glo = r["global"]
    assert set(glo["per_robot"]) == set(ROBOTS) and glo["solve_rate"] >= 0.8 and glo["solves_per_s"] > 0
    _print_tracik(r)
    out = capsys.readouterr().out.strip()
    assert out.startswith("TRAC-IK: not run: pytracik is not importable") and len(out.splitlines()) == 1
    assert "pip install 'taskspace[bench]'" in out
