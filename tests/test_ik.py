"""IK: incremental (residuals, flags, joint and velocity limits, large steps, heterogeneous
batches), global (solve rate, limits, ranges over 2π), and the `taskspace ik` command."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest
import torch

from tscli.ik.global_ik import GlobalIK
from tscli.ik.incremental import IncrementalIK
from tscli.ik.lm import solve_spd_t
from tscli.ik.targets import reachable_steps
from tscli.kinematics import Kinematics, MultiRobotKinematics
from tscli.kinematics.rotations import matrix_to_quat, pose_error, quat_to_matrix
from tscli.robots.registry import get_pack

ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")
POS_TOL, ANG_TOL = 1e-4, 1e-3


@pytest.fixture(scope="module")
def kins() -> dict[str, Kinematics]:
    return {r: Kinematics.from_pack(get_pack(r)) for r in ROBOTS}


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def assert_residuals_true(kin, res, target, tol=2e-6):
    """The reported pose and residuals are those of the returned joints."""
    T = kin.fk(res.joints)
    assert (T - res.pose).abs().max() <= tol
    _, pe, ae = pose_error(T.double(), target.double())
    assert (pe - res.position_error.double()).abs().max() <= 1e-5
    assert (ae - res.angle_error.double()).abs().max() <= 1e-4


def large_targets(kin, q, g, dist=0.3, angle_deg=80.0):
    """Targets `dist` metres and `angle_deg` degrees away from FK(q), random directions."""
    B = q.shape[0]
    T0 = kin.fk(q)
    d = torch.randn(B, 3, generator=g)
    ax = torch.randn(B, 3, generator=g)
    ax = ax / ax.norm(dim=1, keepdim=True)
    half = math.radians(angle_deg) / 2
    quat = torch.cat([ax * math.sin(half), torch.full((B, 1), math.cos(half))], dim=1)
    T = T0.clone()
    T[:, :3, 3] += dist * d / d.norm(dim=1, keepdim=True)
    T[:, :3, :3] = quat_to_matrix(quat) @ T0[:, :3, :3]
    return T


# --------------------------------------------------------------------------- linear algebra
def test_batch_last_spd_solve_matches_torch():
    g = gen(0)
    X = torch.randn(200, 6, 6, generator=g, dtype=torch.float64)
    A = X @ X.transpose(1, 2) + 1e-3 * torch.eye(6, dtype=torch.float64)
    b = torch.randn(200, 6, generator=g, dtype=torch.float64)
    x = solve_spd_t(A.permute(1, 2, 0).contiguous(), b.T.contiguous()).T
    assert (x - torch.linalg.solve(A, b)).abs().max() <= 1e-8


# ------------------------------------------------------------------------------ incremental
@pytest.mark.parametrize("robot", ROBOTS)
def test_incremental_reaches_small_reachable_steps(robot, kins):
    kin = kins[robot]
    q, _, target = reachable_steps(kin, 400, generator=gen(1))
    res = IncrementalIK(kin).solve(q, target, dt=0.05)
    assert res.converged.float().mean() >= 0.995
    assert (res.position_error[res.converged] <= POS_TOL).all()
    assert (res.angle_error[res.converged] <= ANG_TOL).all()
    assert kin.within_limits(res.joints).all()
    assert ((res.joints - q).abs() <= kin.velocity * 0.05 + 1e-6).all()
    assert not res.limited_by_joint_limit[res.converged].any()
    assert_residuals_true(kin, res, target)


def test_incremental_pose_as_position_and_quaternion(kins):
    kin = kins["crx10ia"]
    q, _, target = reachable_steps(kin, 64, generator=gen(2))
    a = IncrementalIK(kin).solve(q, target)
    b = IncrementalIK(kin).solve(q, position=target[:, :3, 3], quat_xyzw=matrix_to_quat(target[:, :3, :3]))
    assert a.converged.all() and b.converged.all()
    # both stop once inside the tolerance, so the joints agree to about that accuracy
    assert (a.joints - b.joints).abs().max() <= 5e-3


def test_incremental_already_at_target_does_not_move(kins):
    kin = kins["gofa5"]
    q = kin.random_q(50, gen(3))
    res = IncrementalIK(kin).solve(q, kin.fk(q), dt=0.05)
    assert res.converged.all() and res.iterations == 0
    assert torch.equal(res.joints, q)


def test_incremental_warm_start_keeps_its_joints_where_they_reach_the_pose(kins):
    kin = kins["lrmate200id4s"]  # a spherical wrist (the CRX's and GoFa's are offset)
    q = kin.random_q(20, gen(5))
    q[:, 3], q[:, 4], q[:, 5] = 0.1, 0.0, 0.2  # wrist singular: J4 + δ with J6 − δ gives the same tool pose
    other = q.clone()
    other[:, 3] += 0.3
    other[:, 5] -= 0.3
    target = kin.fk(q)
    assert torch.allclose(kin.fk(other), target, atol=1e-5)
    from_q = IncrementalIK(kin).solve(q, target, dt=None)
    warm = IncrementalIK(kin).solve(q, target, dt=None, warm_start=other)
    assert torch.equal(from_q.joints, q) and warm.converged.all()
    assert (warm.joints - other).abs().max() <= 1e-4
    # the warm start is clamped into q's velocity box
    boxed = IncrementalIK(kin).solve(q, target, dt=0.1, warm_start=other)
    assert ((boxed.joints - q).abs() <= kin.velocity * 0.1 + 1e-6).all()


def test_incremental_respects_velocity_limits_and_flags_them(kins):
    kin = kins["lrmate200id4s"]
    q, _, target = reachable_steps(kin, 200, generator=gen(4))
    dt = 5e-4  # far too short for these steps
    res = IncrementalIK(kin).solve(q, target, dt=dt)
    assert ((res.joints - q).abs() <= kin.velocity * dt + 1e-6).all()
    assert kin.within_limits(res.joints).all()
    moved_enough = res.converged
    assert res.limited_by_velocity[~moved_enough].float().mean() >= 0.9
    assert not res.limited_by_velocity[moved_enough].any()
    # it still moves towards the target as far as the box allows: the weighted error never grows
    _, pe, ae = pose_error(kin.fk(q), target)
    assert (res.position_error**2 + 0.5 * res.angle_error**2 <= pe**2 + 0.5 * ae**2 + 1e-7).all()
    assert (res.position_error < pe).float().mean() >= 0.9


def test_incremental_never_leaves_joint_limits_and_flags_them(kins):
    kin = kins["lrmate200id4s"]
    g = gen(5)
    q = kin.random_q(200, g)
    q[:, 4] = kin.upper[4] - 0.01  # J5 close to its upper limit
    beyond = q.clone()
    beyond[:, 4] = kin.upper[4] + 0.2  # the target needs J5 beyond it
    res = IncrementalIK(kin).solve(q, kin.fk(beyond))
    assert kin.within_limits(res.joints).all()
    assert res.limited_by_joint_limit.float().mean() >= 0.9
    assert not (res.limited_by_joint_limit & res.converged).any()
    assert not res.limited_by_velocity.any()


def test_incremental_start_outside_limits_is_clamped(kins):
    kin = kins["gofa5"]
    q = kin.random_q(20, gen(6))
    target = kin.fk(q)
    q_bad = q.clone()
    q_bad[:, 0] = kin.upper[0] + 0.5
    res = IncrementalIK(kin).solve(q_bad, target)
    assert kin.within_limits(res.joints).all()


@pytest.mark.parametrize("robot", ROBOTS)
def test_incremental_large_steps_move_as_far_as_they_can(robot, kins):
    kin = kins[robot]
    g = gen(7)
    q = kin.random_q(200, g)
    target = large_targets(kin, q, g)
    start_pe, start_ae = pose_error(kin.fk(q), target)[1:]
    res = IncrementalIK(kin).solve(q, target, max_iterations=5)
    assert torch.isfinite(res.joints).all() and kin.within_limits(res.joints).all()
    assert res.converged.float().mean() <= 0.5  # 0.3 m / 80° is mostly too far for 5 iterations
    unconverged = ~res.converged
    assert ((res.position_error > POS_TOL) | (res.angle_error > ANG_TOL))[unconverged].all()
    # weighted error never grows; on average the tool covers more than half the distance
    w = lambda pe, ae: pe**2 + 0.5 * ae**2  # noqa: E731
    assert (w(res.position_error, res.angle_error) <= w(start_pe, start_ae) + 1e-6).all()
    assert res.position_error.mean() <= 0.5 * start_pe.mean()
    assert res.angle_error.mean() <= 0.2 * start_ae.mean()
    assert_residuals_true(kin, res, target)
    more = IncrementalIK(kin).solve(q, target, max_iterations=40)
    assert more.converged.float().mean() > res.converged.float().mean()


def test_singular_flag(kins):
    kin = kins["lrmate200id4s"]
    q = kin.random_q(100, gen(8))
    q[:, 4] = 0.0  # J4 and J6 aligned: wrist singularity
    res = IncrementalIK(kin).solve(q, kin.fk(q))
    assert res.singular.all()
    q = kin.random_q(400, gen(9))
    q[:, 4] = q[:, 4].sign() * q[:, 4].abs().clamp_min(0.5)  # keep away from the wrist singularity
    q[:, 2] = q[:, 2].clamp(0.3, 2.5)  # and from the stretched elbow
    res = IncrementalIK(kin).solve(q, kin.fk(q))
    assert res.singular.float().mean() <= 0.05


def test_damping_floor_keeps_the_joints_from_chasing_a_command_near_a_singularity(kins):
    """`damping_min` (the env's `ik_damping`): near the wrist singularity a small tool command
    (5 mm, 2°) takes about a tenth of the undamped joint motion; away from it the command is still
    tracked to within a few millimetres."""
    from tscli.ik.incremental import IncrementalIKConfig
    from tscli.ik.lm import LMConfig
    from tscli.kinematics.rotations import so3_exp

    kin = kins["lrmate200id4s"]
    g = gen(11)
    moved, missed = {}, {}
    for j5 in (0.02, 1.0):
        q = kin.random_q(200, g)
        q[:, 4] = j5
        q[:, 2] = q[:, 2].clamp(0.3, 2.5)  # away from the stretched elbow
        cmd = kin.fk(q)
        w = torch.randn(200, 3, generator=g)
        cmd[:, :3, :3] = so3_exp(w / w.norm(dim=1, keepdim=True) * math.radians(2.0)) @ cmd[:, :3, :3]
        cmd[:, :3, 3] += 0.005 * torch.randn(200, 3, generator=g)
        for damping in (1e-6, 1e-2):
            res = IncrementalIK(kin, IncrementalIKConfig(max_iterations=3, lm=LMConfig(damping_min=damping))).solve(
                q, cmd, dt=0.1)
            moved[j5, damping] = float((res.joints - q).abs().amax(dim=1).median())
            missed[j5, damping] = float(res.position_error.median())
    assert moved[0.02, 1e-2] <= 0.25 * moved[0.02, 1e-6], moved  # measured 0.04 against 0.38 rad
    assert moved[1.0, 1e-2] <= 1.5 * moved[1.0, 1e-6] and missed[1.0, 1e-6] <= 1e-4, (moved, missed)
    assert missed[1.0, 1e-2] <= 2e-3, missed  # measured 0.6 mm: the next step, from the pose reached, makes it up


def test_heterogeneous_batch_matches_per_robot(kins):
    short = Kinematics.from_pack(get_pack("gofa5"), tool_link="link_5")
    robots = [kins[r] for r in ROBOTS] + [short]
    g = gen(10)
    robot_index = torch.randint(0, len(robots), (600,), generator=g)
    multi = MultiRobotKinematics(robots, robot_index)
    q = torch.zeros(600, multi.dof)
    target = torch.zeros(600, 4, 4)
    for r, kin in enumerate(robots):
        sel = robot_index == r
        qr, _, tr = reachable_steps(kin, int(sel.sum()), generator=g)
        q[sel, : kin.dof] = qr
        target[sel] = tr
    res = IncrementalIK(multi).solve(q, target, dt=0.05)
    assert res.converged.float().mean() >= 0.995
    assert multi.within_limits(res.joints).all()
    assert torch.equal(res.joints[:, short.dof :][robot_index == 3], torch.zeros(int((robot_index == 3).sum()), 6 - short.dof))
    assert ((res.joints - q).abs() <= multi.velocity * 0.05 + 1e-6).all()
    for r, kin in enumerate(robots):
        sel = robot_index == r
        single = IncrementalIK(kin).solve(q[sel, : kin.dof], target[sel], dt=0.05)
        assert (single.joints - res.joints[sel, : kin.dof]).abs().max() <= 1e-4
        assert (single.converged == res.converged[sel]).float().mean() >= 0.99


# ----------------------------------------------------------------------------------- global
@pytest.mark.parametrize("robot", ROBOTS)
def test_global_ik_solves_random_reachable_poses(robot, kins):
    kin = kins[robot]
    g = gen(11)
    target = kin.fk(kin.random_q(300, g))
    res = GlobalIK(kin).solve(target, generator=g)
    assert res.converged.float().mean() >= 0.99
    assert kin.within_limits(res.joints).all()
    assert (res.position_error[res.converged] <= POS_TOL).all()
    assert (res.angle_error[res.converged] <= ANG_TOL).all()
    assert not res.limited_by_velocity.any()
    assert_residuals_true(kin, res, target)


def test_global_ik_handles_ranges_over_two_pi():
    kin = Kinematics.from_pack(get_pack("lrmate200id4s"))  # J6 is ±360°
    assert float(kin.upper[5] - kin.lower[5]) > 2 * math.pi
    g = gen(12)
    q = kin.random_q(100, g)
    q[:50, 5] = kin.upper[5] - 0.2  # near +360°
    q[50:, 5] = kin.lower[5] + 0.2  # near -360°
    res = GlobalIK(kin).solve(kin.fk(q), generator=g, q_seed=q)
    assert res.converged.all()
    assert kin.within_limits(res.joints).all()
    # seeded with the answer, it returns it (no wrapping into ±π)
    assert (res.joints - q).abs().max() <= 1e-3


def test_global_ik_unreachable_pose_is_reported(kins):
    kin = kins["gofa5"]
    target = torch.eye(4).repeat(3, 1, 1)
    target[:, :3, 3] = torch.tensor([[3.0, 0.0, 0.0], [0.0, -4.0, 0.0], [0.5, 0.5, 5.0]])  # far outside the workspace
    res = GlobalIK(kin).solve(target, generator=gen(13))
    assert not res.converged.any()
    assert (res.position_error >= 1.0).all()
    assert kin.within_limits(res.joints).all()


def test_global_ik_prefers_the_seed(kins):
    kin = kins["crx10ia"]
    home = torch.tensor(get_pack("crx10ia").home)
    res = GlobalIK(kin).solve(kin.fk(home[None].float()), q_seed=home, generator=gen(14))
    assert res.converged.all() and (res.joints[0] - home).abs().max() <= 1e-3


# -------------------------------------------------------------------------------------- CLI
def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, COLUMNS="200")
    return subprocess.run([sys.executable, "-m", "tscli", *args], capture_output=True, text=True, env=env, timeout=300)


def test_cli_ik_json_pose_file(tmp_path):
    kin = Kinematics.from_pack(get_pack("gofa5"), dtype=torch.float64)
    q = kin.random_q(3, gen(15))
    T = kin.fk(q)
    poses = [{"position": T[i, :3, 3].tolist(), "quat_xyzw": matrix_to_quat(T[i : i + 1, :3, :3])[0].tolist()}
             for i in range(3)]
    poses.append({"position": [4.0, 0.0, 0.0], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]})  # unreachable
    path = tmp_path / "poses.json"
    path.write_text(json.dumps(poses))
    out = run_cli("ik", "--robot", "gofa5", "--poses", str(path), "--json")
    assert out.returncode == 1, out.stderr  # one pose is not solved (exit 0 with --allow-unsolved)
    doc = json.loads(out.stdout)
    assert [set(d) for d in doc] == [{"converged", "joints", "position_error_m", "angle_error_rad"}] * 4
    assert [d["converged"] for d in doc] == [True, True, True, False]
    joints = torch.tensor([d["joints"] for d in doc], dtype=torch.float64)
    assert kin.within_limits(joints).all()
    _, pe, ae = pose_error(kin.fk(joints[:3]), T)
    assert (pe <= POS_TOL).all() and (ae <= ANG_TOL).all()
    assert pe.tolist() == pytest.approx([d["position_error_m"] for d in doc[:3]], abs=1e-9)
    assert doc[3]["position_error_m"] > 1.0


def test_cli_ik_pose_and_link(capsys, monkeypatch):
    from tscli.cli.app import main

    pack = get_pack("lrmate200id4s")
    kin = Kinematics.from_pack(pack, tool_link="flange", dtype=torch.float64)
    q = torch.tensor([pack.home], dtype=torch.float64) + 0.1
    T = kin.fk(q)
    pose = [*T[0, :3, 3].tolist(), *matrix_to_quat(T[:, :3, :3])[0].tolist()]
    monkeypatch.setattr(sys, "argv", ["taskspace", "ik", "--robot", "lrmate200id4s", "--link", "flange",
                                      "--json", "--pose", *map(str, pose)])
    main()
    doc = json.loads(capsys.readouterr().out)
    assert len(doc) == 1 and doc[0]["converged"]
    _, pe, ae = pose_error(kin.fk(torch.tensor([doc[0]["joints"]], dtype=torch.float64)), T)
    assert float(pe) <= POS_TOL and float(ae) <= ANG_TOL


@pytest.mark.parametrize(
    "content, args, message",
    [
        (None, ["--poses", "{missing}"], "file not found"),
        ("[{\"position\": [1, 2, 3], ", ["--poses", "{file}"], "not valid JSON"),
        ('{"position": [1, 2, 3]}', ["--poses", "{file}"], "non-empty JSON list"),
        ('[{"position": [1, 2, 3], "quat": [0, 0, 0, 1]}]', ["--poses", "{file}"], "unknown field 'quat'"),
        ('[{"position": [1, 2], "quat_xyzw": [0, 0, 0, 1]}]', ["--poses", "{file}"], "field 'position'"),
        ('[{"position": [1, 2, 3]}]', ["--poses", "{file}"], "field 'quat_xyzw' is missing"),
        ('[{"position": [1, 2, 3], "quat_xyzw": [0, 0, 0, 2]}]', ["--poses", "{file}"], "normalise"),
        ('[{"position": [1, 2, 3], "quat_xyzw": [0, 0, 0, 0]}]', ["--poses", "{file}"], "is zero"),
        (None, ["--pose", "0.5", "0", "0.5", "0", "0", "0", "1", "--link", "no_such_link"], "no_such_link"),
        (None, ["--pose", "0.5", "0", "0.5", "0", "0", "0", "3"], "--pose"),
        (None, [], "exactly one of --pose"),
    ],
)
def test_cli_ik_bad_input(tmp_path, capsys, monkeypatch, content, args, message):
    from tscli.cli.app import main

    file = tmp_path / "poses.json"
    if content is not None:
        file.write_text(content)
    args = [a.format(file=file, missing=tmp_path / "missing.json") for a in args]
    monkeypatch.setattr(sys, "argv", ["taskspace", "ik", "--robot", "gofa5", *args])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code != 0
    err = capsys.readouterr().err.strip()
    assert message in err
    assert len(err.splitlines()) == 1, err
    if "--poses" in args:  # file problems name the file
        assert str(file) in err or "missing.json" in err


# ------------------------------------------------------------------------------- benchmark
def test_bench_ik_small_run_reports_the_required_fields():
    from tscli.bench.ik_bench import run_ik_bench

    threads = torch.get_num_threads()
    r = run_ik_bench(batch=30, global_poses=20, baseline_global_poses=5, repeats=2)
    assert torch.get_num_threads() == threads  # restored
    inc, glo = r["incremental"], r["global"]
    assert inc["batch"] == 30 and 0.9 <= inc["converged_rate"] <= 1.0 and inc["ms_per_batch"] > 0
    assert inc["limit_violations"] == 0 and inc["velocity_violations"] == 0
    assert 0.9 <= glo["solve_rate"] <= 1.0 and glo["solves_per_s"] > 0 and glo["limit_violations"] == 0
    assert r["speedup_vs_pseudoinverse"] > 0
    assert r["baseline_pseudoinverse"]["converged_rate"] > 0.5  # the baseline really ran
    trac = r["tracik"]  # same poses, solved only where our FK confirms (tests/test_ik_bench.py)
    assert trac["available"] and set(trac["per_robot"]) == set(glo["per_robot"])
    assert trac["solve_rate"] >= 0.8  # its 5 ms timeout is wall clock: a loaded machine loses a few
    for name, e in trac["per_robot"].items():
        assert e["reported_but_not_confirmed"] == 0 and e["solves_per_s"] > 0
        assert 0 < e["median_ms"] <= e["p99_ms"] and e["speedup_vs_tracik"] > 0
        assert e["hard"]["poses"] == glo["per_robot"][name]["hard"]["poses"]
    assert r["speedup_vs_tracik"] > 0
    json.dumps(r)
