"""The interactive 3-D replay (`tscli.replay`): the HTML file is self-contained and holds every
robot × controller, the targets and the flagged steps; a real headless Chromium opens it with
every non-`file:` request refused, shows the 3-D view and plays it (tests/browser.py)."""

from __future__ import annotations

import base64
import json
import re

import msgspec
import numpy as np
import pytest
import trimesh
import zstandard

from browser import open_replay
from conftest import cell_setups, run_main
from tscli.replay.meshes import MAX_LINK_FACES, decimate, link_visuals
from tscli.replay.simulation import (BLOCKED_RGB, HOLD_S, NEAR_RGB, frame_times, rows_at, simulation_replay,
                                     step_flags, trace_segments)
from tscli.robots.registry import discover

DOWN = "[1.0, 0.0, 0.0, 0.0]"
# Two robots: the crx10ia's joint line from "left" to "right" runs through the post (flagged
# steps); the gofa5 stands a metre away.
CELL = f"""name = "post"

[[robots]]
id = "crx10ia"
base_position_m = [0.10, -0.05, 0.0]
base_quat_xyzw = [0.0, 0.0, 0.25881905, 0.96592583]

[[robots]]
id = "gofa5"
base_position_m = [0.10, -0.95, 0.0]

[[cell.obstacles]]
name = "post"
shape = "box"
size_m = [0.10, 0.10, 0.50]
position_m = [0.70, 0.05, 0.25]

[[targets]]
name = "left"
position_m = [0.70, 0.40, 0.35]
quat_xyzw = {DOWN}

[[targets]]
name = "right"
position_m = [0.70, -0.30, 0.35]
quat_xyzw = {DOWN}
dwell_s = 0.5

[tool]
tcp_position_m = [0.0, 0.0, 0.04]
"""


def recording(html: str) -> dict:
    """The viser recording embedded in a replay file: durationSeconds, messages [[t, message]], ..."""
    data = base64.b64decode(re.search(r'__VISER_EMBED_DATA__="([^"]+)"', html).group(1))
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=int.from_bytes(data[:8], "little"))
    size = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8:8 + size])


def node_names(rec: dict) -> set[str]:
    return {m["name"] for _, m in rec["messages"] if isinstance(m, dict) and "name" in m}


@pytest.fixture(scope="module")
def post_sim(tmp_path_factory):
    """The joint_path run of the post cell (library calls, as the CLI makes them) and its replay file."""
    from tscli.simulate.runner import simulate

    tmp = tmp_path_factory.mktemp("replay")
    process, setups = cell_setups(tmp / "post.toml", CELL)
    result = simulate(process, setups, ["joint_path"])
    path = tmp / "replay.html"
    path.write_text(simulation_replay(result, clearance_m=0.02), encoding="utf-8")
    return result, path


def test_flags_frames_and_trace_colours():
    flags = step_flags(np.array([False, True, False, False]), np.array([0.5, -0.01, 0.005, 0.3]), 0.01)
    assert flags.tolist() == [0, 2, 1, 0]
    seg, colors = trace_segments(np.arange(12.0).reshape(4, 3), flags, (1, 2, 3))
    assert seg.shape == (3, 2, 3) and (seg[1, 0] == [3, 4, 5]).all()
    assert colors[0, 0].tolist() == list(BLOCKED_RGB) and colors[1, 1].tolist() == list(NEAR_RGB)
    assert colors[2, 0].tolist() == [1, 2, 3]
    ts = frame_times(2.0, 0.05)
    assert ts[0] == 0 and ts[-1] == 2.0 and np.allclose(np.diff(ts), 0.05)
    assert len(frame_times(100.0, 0.05, max_frames=50)) == 50
    assert rows_at(np.array([0.0, 0.1, 0.1, 0.4]), np.array([0.0, 0.05, 0.1, 0.39, 9.0])).tolist() == [0, 0, 2, 2, 3]


def test_link_meshes_are_decimated_to_the_budget():
    sphere = trimesh.creation.icosphere(subdivisions=5)  # 20480 faces
    small = decimate(sphere, 1000)
    assert 200 < len(small.faces) <= 1000
    assert abs(small.volume - sphere.volume) / sphere.volume < 0.05
    registry = discover(())
    for pack in registry.packs.values():
        links = [link.link for link in pack.links]
        visuals = link_visuals(pack, links)
        assert [v.link for v in visuals] == links, pack.id
        assert all(0 < len(v.faces) <= MAX_LINK_FACES and v.source == "visual" for v in visuals)


def test_blocked_rows_match_the_collisions(post_sim):
    result, _ = post_sim
    crx = result.robots["crx10ia"].controllers["joint_path"]
    assert crx.summary["collisions"] > 0
    assert crx.blocked.shape == (len(crx.rows),) and not crx.blocked[0]
    assert int(crx.blocked.sum()) == crx.summary["collisions"]
    assert not result.robots["gofa5"].controllers["joint_path"].blocked.any()


def test_replay_file_is_self_contained_and_holds_the_scene(post_sim):
    result, path = post_sim
    html = path.read_text()
    assert not re.findall(r"""<(?:script|link|img)[^>]+(?:src|href)=["'](?!data:)""", html)
    assert not [u for u in re.findall(r"https?://[^\s\"'<>)]+", html) if u != "http://www.w3.org/2000/svg"]
    rec = recording(html)
    names = node_names(rec)
    for rid in ("crx10ia", "gofa5"):
        assert f"/robots/{rid}/joint_path/trace" in names
        assert any(n.startswith(f"/robots/{rid}/joint_path/arm/") and n.endswith("/mesh") for n in names)
    assert "/robots/crx10ia/joint_path/flagged" in names and "/robots/gofa5/joint_path/flagged" not in names
    assert {"/cell/targets/left/label", "/cell/targets/right/label", "/cell/obstacles/post"} <= names
    end = max(c.times[-1] for r in result.robots.values() for c in r.controllers.values())
    assert rec["durationSeconds"] == pytest.approx(end + HOLD_S, abs=1e-6)
    assert path.stat().st_size < 3_000_000


def test_simulate_writes_the_replay_and_the_report_links_it(tmp_path, capsys, monkeypatch):
    cell = tmp_path / "post.toml"
    cell.write_text(CELL.replace('[[robots]]\nid = "gofa5"\nbase_position_m = [0.10, -0.95, 0.0]\n', ""))
    code, out, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "joint_path", "-o",
                              tmp_path / "out")
    assert code == 0, err
    assert (tmp_path / "out" / "replay.html").stat().st_size > 100_000
    assert "[replay.html](replay.html)" in (tmp_path / "out" / "report.md").read_text()
    assert "replay.html" in out
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "joint_path", "-o",
                            tmp_path / "bare", "--no-report", "--no-replay")
    assert code == 0, err
    assert not (tmp_path / "bare" / "replay.html").exists()
    assert json.loads((tmp_path / "bare" / "results.json").read_text())["robots"]


def red_pixels(image: np.ndarray) -> int:
    """Pixels of the robot's 'blocked' tint (strong red, little green and blue)."""
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return int(((r > 120) & (g < 0.45 * r) & (b < 0.45 * r) & (r - g > 70)).sum())


def test_replay_plays_in_a_real_browser(post_sim, tmp_path):
    result, path = post_sim
    crx = result.robots["crx10ia"].controllers["joint_path"]
    flagged_times = crx.times[crx.blocked]
    t_flag = 0.5 * float(flagged_times[0] + flagged_times[-1])  # a frame inside the flagged stretch
    with open_replay(path) as page:
        page.show_time(0.0)
        start = page.canvas_image()
        page.show_time(t_flag)
        flagged = page.canvas_image()
        page.screenshot(tmp_path / "flagged.png")
        assert page.refused == [], page.refused
    for image in (start, flagged):
        assert image.shape[0] > 300 and image.shape[1] > 500
        assert image.reshape(-1, 3).std(0).max() > 20  # not blank: the scene is drawn
    changed = np.abs(start.astype(int) - flagged.astype(int)).max(-1) > 40
    assert changed.mean() > 0.002  # the robots moved between the two times
    assert red_pixels(flagged) > red_pixels(start) + 200  # the robot turned red at the flagged step


def test_eval_html_replays_the_recorded_episodes(tmp_path, capsys, monkeypatch):
    from tscli.policy.source import SHARED_POLICY_DIR

    out = tmp_path / "eval.html"
    code, stdout, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia,gofa5", "--run", SHARED_POLICY_DIR,
                                 "--episodes", "3", "--set", "env.episode_length=25", "--html", out)
    assert code == 0, err
    assert "eval.html" in stdout
    names = node_names(recording(out.read_text()))
    for rid in ("crx10ia", "gofa5"):
        assert {f"/robots/{rid}/episode{e}/target/label" for e in range(3)} <= names
        assert f"/robots/{rid}/episode0/trace" in names
        assert any(n.startswith(f"/robots/{rid}/arm/") and n.endswith("/mesh") for n in names)
    # an existing file is kept without --force; a folder is refused in one line
    code, _, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", SHARED_POLICY_DIR,
                            "--episodes", "1", "--html", out)
    assert code == 2 and "--force" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", SHARED_POLICY_DIR,
                            "--episodes", "1", "--html", tmp_path)
    assert code == 2 and "is a folder" in err
