"""Time parameterization (`tscli.simulate.timing`) against closed forms, its limits at sampled
points, and `simulate`'s retimed cycle time, CSV kinematics and JointTrajectory JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import run_main
from tscli.simulate.timing import DEFAULT_RAMP_S, JointLimits, joint_limits, retime_path
from tscli.simulate.trajectory import edge_times, read_trajectory_kinematics

V, A, J = 2.0, 5.0, 50.0


def limits(n: int, v=V, a=A, j=None) -> JointLimits:
    return JointLimits(np.full(n, v), np.full(n, a), None if j is None else np.full(n, j), "test")


def trapezoid_time(d: float, v: float, a: float) -> float:
    """Rest to rest over d: trapezoidal (cruise at v) or triangular."""
    return d / v + v / a if d >= v * v / a else 2 * math.sqrt(d / a)


@pytest.mark.parametrize("d", [3.0, 0.5])  # with a cruise, and triangular (never at the velocity limit)
def test_one_joint_rest_to_rest_matches_the_trapezoid(d):
    path = np.array([[0.0, 0.3, 0.0], [d, 0.3, 0.0]])
    timed = retime_path(path, limits(3))
    assert timed.duration == pytest.approx(trapezoid_time(d, V, A), rel=1e-2)
    assert timed.duration == pytest.approx(trapezoid_time(d, V, A), rel=1e-9)  # Ruckig is exact on a line
    np.testing.assert_allclose(timed.positions[[0, -1]], path)
    np.testing.assert_allclose(timed.velocities[[0, -1]], 0.0, atol=1e-9)
    assert np.all(np.abs(timed.velocities) <= V + 1e-9) and np.all(np.abs(timed.accelerations) <= A + 1e-9)
    assert np.all(timed.positions[:, 1:] == path[0, 1:])  # the other joints stay put


def test_one_joint_jerk_limited_matches_the_s_curve():
    d = 3.0  # v >= a^2 / j and d >= v (v / a + a / j): the S-curve reaches a and v
    timed = retime_path(np.array([[0.0], [d]]), limits(1, j=J))
    assert timed.duration == pytest.approx(d / V + V / A + A / J, rel=1e-2)
    jerk = np.diff(timed.accelerations[:, 0]) / np.diff(timed.times)
    assert np.all(np.abs(jerk) <= J * (1 + 1e-6))
    assert timed.duration > trapezoid_time(d, V, A)  # jerk limits cost time


def test_two_joint_synchronous_move_stays_on_the_line():
    q0, q1 = np.array([0.0, 0.0]), np.array([2.0, -1.0])
    lim = JointLimits(np.array([2.0, 0.6]), np.array([5.0, 4.0]), None, "test")
    timed = retime_path(np.stack([q0, q1]), lim)
    length = float(np.linalg.norm(q1 - q0))
    share = np.abs(q1 - q0) / length
    v_s, a_s = float(np.min(lim.velocity / share)), float(np.min(lim.acceleration / share))
    assert timed.duration == pytest.approx(trapezoid_time(length, v_s, a_s), rel=1e-9)
    # both joints move together along the line and arrive together; joint 2 is the velocity-bound one
    s = (timed.positions - q0) @ (q1 - q0) / length ** 2
    np.testing.assert_allclose(timed.positions, q0 + s[:, None] * (q1 - q0), atol=1e-12)
    assert np.abs(timed.velocities[:, 1]).max() == pytest.approx(0.6, rel=1e-9)
    assert np.all(np.abs(timed.velocities) <= lim.velocity + 1e-9)
    assert np.all(np.abs(timed.accelerations) <= lim.acceleration + 1e-9)


def test_a_curved_path_respects_the_limits_at_sampled_points_and_is_slower_than_velocity_only():
    theta = np.linspace(0.0, math.pi, 120)
    corner = np.concatenate([np.linspace([0.0, 0.0, 0.0], [1.0, 0.0, 0.2], 40),
                             np.linspace([1.0, 0.0, 0.2], [1.0, 1.2, 0.4], 40)[1:]])
    lim = JointLimits(np.array([2.0, 3.0, 1.0]), np.array([5.0, 10.0, 3.0]), None, "test")
    for path in (np.stack([np.cos(theta), np.sin(theta), 0.3 * theta], 1), corner):
        timed = retime_path(path, lim, sample_s=0.002)
        assert timed.method == "toppra"
        assert np.all(np.abs(timed.velocities) <= lim.velocity * (1 + 2e-3))
        assert np.all(np.abs(timed.accelerations) <= lim.acceleration * (1 + 2e-3))
        np.testing.assert_allclose(timed.positions[[0, -1]], path[[0, -1]])
        # the spline through the points stays close to them
        nearest = np.abs(timed.positions[:, None, :] - path[None]).max(axis=2).min(axis=1)
        assert nearest.max() < 0.02
        velocity_only = float(edge_times(torch.as_tensor(path), torch.as_tensor(lim.velocity)).sum())
        assert timed.duration > velocity_only


def test_duplicate_points_and_no_motion():
    assert retime_path(np.zeros((4, 2)), limits(2)).duration == 0.0
    twice = retime_path(np.array([[0.0], [0.0], [1.0], [1.0]]), limits(1))
    assert twice.method == "ruckig" and twice.duration == pytest.approx(trapezoid_time(1.0, V, A))


def test_a_pack_without_acceleration_limits_gets_the_stated_estimate():
    from tscli.robots.registry import get_pack
    import dataclasses

    pack = dataclasses.replace(get_pack("gofa5"), acceleration=None, limits_source="")
    lim = joint_limits(pack)
    np.testing.assert_allclose(lim.acceleration, np.asarray(pack.velocity) / DEFAULT_RAMP_S)
    assert lim.source.startswith("estimate:") and lim.jerk is None
    assert joint_limits(get_pack("gofa5")).source == get_pack("gofa5").limits_source


# ---------------------------------------------------------------- simulate end to end

CELL = """name = "two"
[[robots]]
id = "gofa5"
[[targets]]
name = "a"
position_m = [0.55, 0.25, 0.45]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
dwell_s = 0.2
[[targets]]
name = "b"
position_m = [0.55, -0.25, 0.45]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
[[targets]]
name = "c"
position_m = [0.55, -0.25, 0.35]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
motion = "linear"
"""


def simulate(tmp_path: Path, capsys, monkeypatch, *args: str) -> tuple[Path, dict]:
    cell = tmp_path / "two.toml"
    cell.write_text(CELL)
    out = tmp_path / ("out" + "".join(a.strip("-") for a in args))
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", out, "--no-report", "--controller",
                            "joint_path,planner", *args)
    assert code == 0, err
    return out, json.loads((out / "results.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from test_simulate import _Capture

    mp = pytest.MonkeyPatch()
    try:
        tmp = tmp_path_factory.mktemp("timing")
        retimed = simulate(tmp, _Capture(), mp)
        velocity = simulate(tmp, _Capture(), mp, "--timing", "velocity")
    finally:
        mp.undo()
    return retimed, velocity


def test_retimed_cycle_time_is_slower_and_reports_the_velocity_only_figure(runs):
    (_, retimed), (_, velocity) = runs
    for name in ("joint_path", "planner"):
        new = retimed["robots"]["gofa5"]["controllers"][name]
        old = velocity["robots"]["gofa5"]["controllers"][name]
        assert new["completed"] and old["completed"]
        assert new["timing"] == "retimed" and old["timing"] == "velocity"
        assert old["cycle_time_s"] == pytest.approx(old["cycle_time_velocity_s"])
        assert new["cycle_time_velocity_s"] == pytest.approx(old["cycle_time_s"], rel=1e-6)
        assert new["cycle_time_s"] > old["cycle_time_s"]
        assert new["cycle_time_s"] == pytest.approx(sum(s["time_s"] for s in new["segments"]))
    limits_doc = retimed["robots"]["gofa5"]["limits"]
    assert limits_doc["source"].startswith("estimate:") and len(limits_doc["acceleration_rad_s2"]) == 6


def test_csv_velocities_and_accelerations_respect_the_limits(runs):
    from tscli.robots.registry import get_pack

    (out, doc), _ = runs
    pack = get_pack("gofa5")
    for name in ("joint_path", "planner"):
        entry = doc["robots"]["gofa5"]["controllers"][name]
        names, times, targets, q, _, v, a = read_trajectory_kinematics(out / entry["trajectory_csv"])
        assert tuple(names) == pack.joint_names and v is not None and a is not None
        assert np.all(np.abs(v) <= np.asarray(pack.velocity) * (1 + 2e-3))
        assert np.all(np.abs(a) <= np.asarray(pack.acceleration) * (1 + 2e-3))
        assert times[-1] == pytest.approx(entry["cycle_time_s"], abs=1e-6)
        # the velocities are those of the positions: their integral over a step is the step
        moving = np.diff(times) > 0
        mid = (v[1:] + v[:-1]) / 2 * np.diff(times)[:, None]
        np.testing.assert_allclose(mid[moving], np.diff(q, axis=0)[moving], atol=2e-3)


def test_joint_trajectory_json_has_the_message_shape_and_the_csv_rows(runs):
    (out, doc), _ = runs
    entry = doc["robots"]["gofa5"]["controllers"]["planner"]
    msg = json.loads((out / entry["trajectory_json"]).read_text())
    names, times, _, q, _, v, a = read_trajectory_kinematics(out / entry["trajectory_csv"])
    assert msg["joint_names"] == names and len(names) == 6
    t = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in msg["points"]])
    assert np.all(np.diff(t) > 0) and all(0 <= p["time_from_start"]["nanosec"] < 10 ** 9 for p in msg["points"])
    keep = np.concatenate([[True], np.diff(times) > 0])
    np.testing.assert_allclose(t, times[keep], atol=1e-6)
    np.testing.assert_allclose([p["positions"] for p in msg["points"]], q[keep], atol=1e-8)
    np.testing.assert_allclose([p["velocities"] for p in msg["points"]], v[keep], atol=1e-8)
    np.testing.assert_allclose([p["accelerations"] for p in msg["points"]], a[keep], atol=1e-8)


def test_unknown_timing_is_one_line(tmp_path, capsys, monkeypatch):
    cell = tmp_path / "two.toml"
    cell.write_text(CELL)
    code, out, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", tmp_path / "o", "--timing", "fast")
    assert code == 2 and "--timing fast" in err and "\n" not in err.strip(), err
    assert not (tmp_path / "o").exists()


def test_the_fit_table_shows_the_velocity_only_figure_beside_a_retimed_cycle_time(runs):
    from tscli.simulate.report import fit_header, ranked_rows

    (_, retimed), (_, velocity) = runs
    header = fit_header(retimed)
    assert header[3:5] == ["cycle time", "velocity-only"] and "velocity-only" not in fit_header(velocity)
    for doc in (retimed, velocity):
        assert all(len(row) == len(fit_header(doc)) for row in ranked_rows(doc))
    row = next(r for r in ranked_rows(retimed) if r[0] == "joint_path")
    entry = retimed["robots"]["gofa5"]["controllers"]["joint_path"]
    assert row[3] == f"{entry['cycle_time_s']:.2f} s" and row[4] == f"{entry['cycle_time_velocity_s']:.2f} s"


def joint_cell(start_deg: list[float], goal_deg: list[float]) -> str:
    return (f'name = "one_joint"\n\n[[robots]]\nid = "gofa5"\nstart_joints_deg = {start_deg}\n\n'
            f'[[targets]]\nname = "goal"\njoints_deg = {goal_deg}\n')


@pytest.mark.parametrize("moves", [{0: 60.0}, {0: 10.0}, {0: 50.0, 3: -40.0}],
                         ids=["one joint, cruise", "one joint, triangular", "two joints, synchronous"])
def test_a_cell_with_a_joint_target_times_its_move_by_the_closed_form(tmp_path, capsys, monkeypatch, moves):
    """`simulate` of a cell whose only target is a joint target: joint_path's cycle time is the
    trapezoid of the move along its joint line under the pack's limits (each joint's limit over
    its share of the line, the tightest taken), within 1 %."""
    from tscli.robots.registry import get_pack

    pack = get_pack("gofa5")
    start = [round(math.degrees(v), 3) for v in pack.home]
    goal = list(start)
    for j, d in moves.items():
        goal[j] += d
    cell = tmp_path / "one_joint.toml"
    cell.write_text(joint_cell(start, goal))
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "joint_path", "-o", tmp_path / "out",
                            "--json", tmp_path / "r.json", "--no-report", "--no-replay", "--program", "none")
    assert code == 0, err
    entry = json.loads((tmp_path / "r.json").read_text())["robots"]["gofa5"]["controllers"]["joint_path"]
    assert entry["completed"]
    delta = np.radians(np.asarray(goal) - np.asarray(start))
    length = float(np.linalg.norm(delta))
    share = np.abs(delta) / length
    lim = joint_limits(pack)
    moving = share > 0
    v_s = float(np.min(lim.velocity[moving] / share[moving]))
    a_s = float(np.min(lim.acceleration[moving] / share[moving]))
    assert entry["cycle_time_s"] == pytest.approx(trapezoid_time(length, v_s, a_s), rel=1e-2)
    assert entry["segments"][0]["parameterization"] == "ruckig"
