"""Blending zones (`zone_m`) and linear TCP speed (`speed_mm_s`) in `taskspace simulate`: a blended
corner is faster than the exact stop and its TCP passes within the zone; a blend that collides
falls back to the exact stop; a linear segment at a set speed against the closed form; the exact-stop
rules; bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import polyline_distance, run_main
from tscli.robots.registry import get_pack
from tscli.simulate.report import SEGMENT_HEADER, segment_rows
from tscli.simulate.timing import joint_limits
from tscli.simulate.trajectory import read_trajectory_kinematics

ROBOT = "crx10ia"
DOWN = "[1.0, 0.0, 0.0, 0.0]"
# A thin rod as the tool, the TCP at its tip 15 cm below the flange: near the TCP only the rod can touch.
ROD_TOOL = ('[tool]\ntcp_position_m = [0.0, 0.0, 0.15]\n'
            'capsules = [{ p0_m = [0.0, 0.0, 0.0], p1_m = [0.0, 0.0, 0.15], radius_m = 0.005 }]\n')
CORNER = np.array([0.65, 0.0, 0.35])


def target(name: str, position, extra: str = "") -> str:
    return f'[[targets]]\nname = "{name}"\nposition_m = {list(position)}\nquat_xyzw = {DOWN}\n{extra}\n'


def v_cell(zone: float, obstacle: str = "") -> str:
    """Three targets in a V at one height, the corner at CORNER with zone_m = zone."""
    return (f'[[robots]]\nid = "{ROBOT}"\n\n' + obstacle + target("a", [0.45, 0.25, 0.35])
            + target("b", CORNER.tolist(), f"zone_m = {zone}") + target("c", [0.45, -0.25, 0.35]) + ROD_TOOL)


def simulate(tmp_path: Path, capsys, monkeypatch, body: str, name: str, *args: str) -> tuple[dict, Path]:
    """`simulate` of the cell (joint_path; exit 0 asserted): its controller entry and CSV path."""
    cell = tmp_path / f"{name}.toml"
    cell.write_text(f'name = "{name}"\n' + body)
    out = tmp_path / f"out-{name}"
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "joint_path", "-o", out,
                            "--json", tmp_path / f"{name}.json", "--no-report", "--no-replay", *args)
    assert code == 0, err
    doc = json.loads((tmp_path / f"{name}.json").read_text())
    return doc["robots"][ROBOT]["controllers"]["joint_path"], out / f"{ROBOT}-joint_path.csv"


def test_a_blended_corner_is_faster_and_its_tcp_stays_in_the_zone(tmp_path, capsys, monkeypatch):
    zone = 0.1
    exact, exact_csv = simulate(tmp_path, capsys, monkeypatch, v_cell(0.0), "exact")
    blended, blended_csv = simulate(tmp_path, capsys, monkeypatch, v_cell(zone), "blended")
    assert exact["completed"] and blended["completed"] and blended["collisions"] == 0
    assert blended["zones_applied"] == 1
    seg = blended["segments"][1]
    assert seg["zone"]["applied"] and seg["zone"]["reason"] is None and seg["zone"]["radius_m"] == zone
    assert blended["cycle_time_s"] < exact["cycle_time_s"] - 0.1  # no stop at b: the decelerate-accelerate is saved
    assert blended["cycle_time_velocity_s"] == pytest.approx(exact["cycle_time_velocity_s"])  # exact stops, no accel.

    # from the CSVs, independently of results.json: the robot passes b without stopping, within the zone ...
    _, t, targets, q, tcp, vel, _ = read_trajectory_kinematics(blended_csv)
    p = tcp[:, :3]
    distance = np.linalg.norm(p - CORNER, axis=1)
    closest = int(distance.argmin())
    assert distance[closest] <= zone
    assert distance[closest] == pytest.approx(seg["zone"]["pass_distance_m"], abs=1e-6)
    assert seg["position_error_m"] == pytest.approx(distance[closest], abs=1e-6)
    assert np.abs(vel[closest]).max() > 0.1  # rad/s: moving through the corner
    # ... and wherever it leaves the exact path (farther than 1 mm from the exact TCP path), it is inside the zone
    _, _, _, _, tcp_exact, vel_exact, _ = read_trajectory_kinematics(exact_csv)
    off = polyline_distance(p, tcp_exact[:, :3]) > 0.001
    assert off.any() and distance[off].max() <= zone
    # the exact path stops at b
    b_end = int(np.linalg.norm(tcp_exact[:, :3] - CORNER, axis=1).argmin())
    assert np.linalg.norm(tcp_exact[b_end, :3] - CORNER) < 1e-3 and np.abs(vel_exact[b_end]).max() < 1e-9
    # the blended trajectory keeps the joint limits
    limits = joint_limits(get_pack(ROBOT))
    assert np.all(np.abs(vel) <= limits.velocity * (1 + 2e-3))
    # the report's segment table says how the zone went
    cells = segment_rows(blended)[1]
    assert cells[SEGMENT_HEADER.index("zone")] == f"0.1 m: passed at {seg['zone']['pass_distance_m'] * 1000:.1f} mm"
    assert segment_rows(exact)[1][SEGMENT_HEADER.index("zone")] == ""


def test_a_blend_that_would_hit_an_obstacle_falls_back_to_the_exact_stop(tmp_path, capsys, monkeypatch):
    zone = 0.1
    exact, exact_csv = simulate(tmp_path, capsys, monkeypatch, v_cell(0.0), "exact")
    _, blended_csv = simulate(tmp_path, capsys, monkeypatch, v_cell(zone), "blended")
    # a pin where the blend cuts the corner farthest from the exact path, against the rod 3 cm above the TCP
    p = read_trajectory_kinematics(blended_csv)[4][:, :3]
    p_exact = read_trajectory_kinematics(exact_csv)[4][:, :3]
    gap = polyline_distance(p, p_exact)
    cut = p[int(gap.argmax())]
    radius = 0.4 * float(gap.max())
    pin = (f'[[cell.obstacles]]\nname = "pin"\nshape = "sphere"\nradius_m = {radius:.6f}\n'
           f'position_m = [{cut[0]:.6f}, {cut[1]:.6f}, {cut[2] + 0.03:.6f}]\n\n')
    exact_pin, _ = simulate(tmp_path, capsys, monkeypatch, v_cell(0.0, pin), "exact-pin")
    fallback, _ = simulate(tmp_path, capsys, monkeypatch, v_cell(zone, pin), "blended-pin")
    assert exact_pin["completed"] and exact_pin["collisions"] == 0  # the exact path misses the pin
    assert fallback["completed"] and fallback["collisions"] == 0 and fallback["zones_applied"] == 0
    zone_entry = fallback["segments"][1]["zone"]
    assert zone_entry["applied"] is False and zone_entry["reason"] == "collision"
    assert segment_rows(fallback)[1][SEGMENT_HEADER.index("zone")] == "0.1 m: exact (collision)"
    assert fallback["cycle_time_s"] == pytest.approx(exact["cycle_time_s"], rel=1e-9)


def test_exact_stop_rules_are_reported(tmp_path, capsys, monkeypatch):
    body = (f'[[robots]]\nid = "{ROBOT}"\n\n' + target("a", [0.45, 0.25, 0.35])
            + target("dwell", [0.55, 0.1, 0.35], "zone_m = 0.05\ndwell_s = 0.2")
            + target("before_line", [0.55, -0.1, 0.35], "zone_m = 0.05")
            + target("line", [0.55, -0.2, 0.35], 'zone_m = 0.05\nmotion = "linear"')
            + target("last", [0.45, -0.25, 0.35], "zone_m = 0.05") + ROD_TOOL)
    entry, _ = simulate(tmp_path, capsys, monkeypatch, body, "rules")
    assert entry["completed"] and entry["zones_applied"] == 0
    reasons = [s["zone"] and s["zone"]["reason"] for s in entry["segments"]]
    assert reasons == [None, "dwell", "next_linear", "linear_move", "last_target"]
    velocity, _ = simulate(tmp_path, capsys, monkeypatch, v_cell(0.1), "velocity", "--timing", "velocity")
    assert velocity["segments"][1]["zone"]["reason"] == "velocity_timing"
    assert velocity["cycle_time_s"] == pytest.approx(velocity["cycle_time_velocity_s"])


LINE_START, LINE_END = [0.5, 0.1, 0.4], [0.5, -0.1, 0.4]  # 0.2 m


def line_cell(speed: float) -> str:
    return (f'[[robots]]\nid = "{ROBOT}"\n\n' + target("a", LINE_START)
            + target("b", LINE_END, f'motion = "linear"\nspeed_mm_s = {speed}'))


def test_a_linear_segment_runs_at_its_tcp_speed(tmp_path, capsys, monkeypatch):
    v = 50.0
    entry, csv = simulate(tmp_path, capsys, monkeypatch, line_cell(v), "line")
    seg = entry["segments"][1]
    assert seg["reached"] and seg["speed_mm_s"] == v and seg["speed_held"] is True
    _, t, targets, q, tcp, _, _ = read_trajectory_kinematics(csv)
    rows = np.array([name == "b" for name in targets])
    rows[np.argmax(rows) - 1] = True  # the segment starts at the last row of a
    t, q, p = t[rows], q[rows], tcp[rows, :3]
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    assert length == pytest.approx(0.2, abs=1e-4)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t) * 1000.0  # mm/s per 10 ms sample
    # the plateau is the requested speed: the median sample at it, none above it (TOPP-RA's slack, 2e-3)
    assert np.median(speed) == pytest.approx(v, rel=1e-3)
    assert speed.max() <= v * (1 + 2e-3)
    assert seg["tcp_speed_max_mm_s"] == pytest.approx(v, rel=2e-3)
    # closed form: a trapezoid in the TCP's arc length, L / v + v / a, where the TCP's acceleration
    # a is at least what the slowest joint allows at the largest joint rate per TCP metre on the line
    rate = np.abs(np.diff(q, axis=0)) / np.linalg.norm(np.diff(p, axis=0), axis=1)[:, None]  # rad per m
    a_tcp = float(np.min(joint_limits(get_pack(ROBOT)).acceleration / rate.max(axis=0)))  # m/s²
    duration = seg["time_s"]
    assert duration == pytest.approx(t[-1] - t[0], abs=1e-6)
    assert 0.2 / (v / 1000) <= duration <= 0.2 / (v / 1000) + (v / 1000) / a_tcp + 0.02  # + 2 samples of slack
    assert seg["time_velocity_s"] == pytest.approx(0.2 / (v / 1000), rel=1e-3)  # velocity-only: L / v, no ramps
    assert segment_rows(entry)[1][SEGMENT_HEADER.index("TCP speed max / mean (mm/s)")].endswith("(asked 50, held)")


def test_a_speed_beyond_the_joint_limits_is_not_held(tmp_path, capsys, monkeypatch):
    entry, _ = simulate(tmp_path, capsys, monkeypatch, line_cell(20000.0), "fast")
    seg = entry["segments"][1]
    assert seg["reached"] and seg["speed_held"] is False and seg["speed_held_share"] == 0.0
    assert seg["tcp_speed_max_mm_s"] < 20000.0 * 0.98
    free, _ = simulate(tmp_path, capsys, monkeypatch, line_cell(20000.0).replace("speed_mm_s = 20000.0", ""), "free")
    # no speed_mm_s: as fast as the joint limits allow, the same as an unreachable speed
    assert free["segments"][1]["speed_mm_s"] is None and free["segments"][1]["speed_held"] is None
    assert free["segments"][1]["time_s"] == pytest.approx(seg["time_s"], rel=1e-3)


@pytest.mark.parametrize("text, key, says", [
    (target("a", LINE_START, "zone_m = 0.05") + target("b", LINE_END), "targets[0].zone_m", "on the first target"),
    (target("a", LINE_START) + target("b", LINE_END, "zone_m = -0.05"), "targets[1].zone_m", "must be >= 0"),
    (target("a", LINE_START) + target("b", LINE_END, 'motion = "linear"\nspeed_mm_s = 0'), "targets[1].speed_mm_s",
     "must be > 0"),
    (target("a", LINE_START) + target("b", LINE_END, "speed_mm_s = 50"), "targets[1].speed_mm_s",
     'write motion = "linear"'),
], ids=["zone on the first target", "negative zone", "zero speed", "speed on a free target"])
def test_bad_zone_or_speed_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch, text, key, says):
    cell = tmp_path / "bad.toml"
    cell.write_text(f'[[robots]]\nid = "{ROBOT}"\n\n' + text)
    out = tmp_path / "out"
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", out, "--json", tmp_path / "r.json")
    assert code == 2
    lines = [line for line in err.splitlines() if line.startswith(f"{cell}: {key}: ")]
    assert len(lines) == 1 and says in lines[0] and "; fix: " in lines[0], err
    assert "Traceback" not in err + stdout
    assert not out.exists() and not (tmp_path / "r.json").exists()
