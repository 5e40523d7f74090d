"""PyBullet pictures of a robot's runs in its cell (`tscli.pybullet.cell_snapshots`): the grid PNG, the
obstacles drawn, the moments shown and the GIF of actual rows."""

from __future__ import annotations

import copy
from types import SimpleNamespace as NS

import numpy as np
import pytest
import torch
from PIL import Image

from tscli.collision.obstacles import Box, Obstacles
from tscli.policy.recipe import eval_recipe
from tscli.robots.registry import get_pack
from tscli.simulate.model import Target
from tscli.pybullet import cell_snapshots as snap
from tscli.simulate.runner import simulate
from tscli.simulate.setup import RobotSetup, make_targets, robot_runtime, start_joints

RID = "crx10ia"
POST = ((0.6, 0.0, 0.4), (0.05, 0.05, 0.25))
"""A box post (centre, half-extents) between the first two targets, in the base frame."""


def target(name, position, motion="free", dwell=0.0):
    return Target(name, position, (0, 1, 0, 0), tolerance_m=0.005, tolerance_deg=2.0, dwell_s=dwell, motion=motion)


TARGETS = [target("a", (0.6, 0.3, 0.4), dwell=0.5), target("b", (0.6, -0.3, 0.4)),
           target("c", (0.6, -0.3, 0.2), "linear", dwell=0.25), target("far", (3.0, 0.0, 0.4))]


def make_setup(obstacles: bool = True) -> RobotSetup:
    recipe = eval_recipe(None)
    pack = get_pack(RID)
    base, tcp = np.eye(4), np.eye(4)
    obst = Obstacles.from_specs([[Box(*POST)]] if obstacles else [[]])
    return RobotSetup(pack, robot_runtime(pack, recipe.env, 0.0), base, torch.tensor(tcp, dtype=torch.float32), obst,
                      ["post"] if obstacles else [], start_joints(pack, None, "test"),
                      make_targets(TARGETS, base, tcp), recipe.env.control_period_s)


@pytest.fixture(scope="module")
def result():
    torch.set_num_threads(1)
    process = NS(name="t", source="t.toml", obstacles=[NS(name="post")], targets=TARGETS)
    res = simulate(process, [make_setup()], ["joint_path"])
    runs = res.robots[RID].controllers
    runs["second"] = copy.deepcopy(runs["joint_path"])  # a second row of the grid
    return res


def obstacle_red(img: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels of the obstacle colour (OBSTACLE_RGBA, lit by TinyRenderer)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 90) & (r > 2 * g) & (r > 2 * b) & (abs(g - b) < 25)


def test_segment_end_rows_follow_the_rows_of_each_target(result):
    setup = result.robots[RID].setup
    c = result.robots[RID].controllers["joint_path"]
    ends = snap.segment_end_rows(setup, c)
    segs = c.summary["segments"]
    assert [s["target"] for s in segs] == ["a", "b", "c", "far"]
    assert ends[-1] == len(c.rows) - 1
    start = 0
    for seg, end in zip(segs, ends):
        if seg["steps"] == 0:  # no rows of its own: it ends where the previous segment ended
            assert end == start
        else:
            assert all(t == seg["target"] for t in c.row_targets[start + 1:end + 1])
            assert end + 1 == len(c.rows) or c.row_targets[end + 1] != seg["target"]
        start = end
    assert snap.moment_targets(1) == [] and snap.moment_targets(4) == [0, 1, 2]
    assert snap.moment_targets(10) == [2, 5, 8]


@pytest.fixture(scope="module")
def written(result, tmp_path_factory):
    """The files snapshot_robot writes with gif, and their folder."""
    folder = tmp_path_factory.mktemp("figures")
    return snap.snapshot_robot(result, RID, folder, gif=True), folder


def test_cell_png_is_a_grid_of_controllers_by_moments_with_the_obstacle_drawn(written):
    names, folder = written
    assert names == [f"{RID}-cell.png", f"{RID}-joint_path.gif"]
    img = np.asarray(Image.open(folder / names[0]).convert("RGB"))
    columns = 2 + len(snap.moment_targets(len(TARGETS)))  # start, after a, b, c, end
    assert img.shape == (snap.TITLE_HEIGHT + 2 * snap.TILE_HEIGHT, columns * snap.TILE_WIDTH, 3)
    for row in range(2):
        for col in range(columns):
            y0, x0 = snap.TITLE_HEIGHT + row * snap.TILE_HEIGHT, col * snap.TILE_WIDTH
            tile = img[y0:y0 + snap.TILE_HEIGHT, x0:x0 + snap.TILE_WIDTH]
            assert obstacle_red(tile).sum() > 300, (row, col)  # the post is in every tile
    # both rows hold the same run: the same pictures
    top = img[snap.TITLE_HEIGHT:snap.TITLE_HEIGHT + snap.TILE_HEIGHT, :, :]
    bottom = img[snap.TITLE_HEIGHT + snap.TILE_HEIGHT:, :, :]
    assert np.abs(top[40:].astype(int) - bottom[40:].astype(int)).max() == 0


def test_the_obstacle_is_where_the_camera_projects_it_and_absent_from_an_empty_cell(result, capfd):
    c = result.robots[RID].controllers["joint_path"]
    q = c.rows[0]
    with snap.CellView(make_setup(), 320, 240) as full, snap.CellView(make_setup(False), 320, 240) as empty:
        full.aim(snap.framing(full, {"j": c}, {"j": [0]}))
        r = empty.renderer
        r.look_at, r.distance_m, r.camera.yaw_deg = full.renderer.look_at, full.renderer.distance_m, \
            full.renderer.camera.yaw_deg  # the same camera
        with_post, without = full.render(q, []), empty.render(q, [])
        view, proj = full.renderer.matrices(0, 320, 240)
        assert capfd.readouterr() == ("", "")  # PyBullet's C-level chatter does not reach the user
        # a ray through the post is hidden by it, one beside it is not
        assert full.hidden(np.array([3.0, 0.0, 0.4]), np.array([[0.0, 0.0, 0.4]]), by_robot=False) == 1
        assert full.hidden(np.array([3.0, 0.0, 0.4]), np.array([[0.0, 1.0, 0.4]]), by_robot=False) == 0
    # the post's centre, projected: the post (its side facing the camera) is drawn there
    centre = np.array(POST[0])
    mat = np.asarray(proj).reshape(4, 4).T @ np.asarray(view).reshape(4, 4).T
    clip = mat @ np.append(centre, 1.0)
    u = int((clip[0] / clip[3] * 0.5 + 0.5) * 320)
    v = int((0.5 - clip[1] / clip[3] * 0.5) * 240)
    patch = (slice(v - 3, v + 4), slice(u - 3, u + 4))
    assert obstacle_red(with_post[patch]).mean() > 0.9
    assert obstacle_red(without[patch]).mean() == 0.0
    assert obstacle_red(with_post).sum() - obstacle_red(without).sum() > 500


def test_gif_frames_are_the_runs_rows_at_real_time(result, written):
    names, folder = written
    c = result.robots[RID].controllers["joint_path"]
    rows = snap.gif_rows(len(c.rows))
    assert len(rows) <= snap.GIF_MAX_FRAMES and rows[0] == 0 and rows[-1] == len(c.rows) - 1
    gif = Image.open(folder / names[1])
    assert gif.n_frames == len(rows) and gif.size == (snap.TILE_WIDTH, snap.TILE_HEIGHT)
    durations = []
    for k in range(gif.n_frames):
        gif.seek(k)
        durations.append(gif.info["duration"])
    gaps = np.maximum(np.diff(c.times[rows]) * 1000, snap.GIF_MIN_FRAME_MS)  # each frame shown until the next row's time
    assert np.allclose(durations[:-1], gaps, atol=10) and durations[-1] == snap.GIF_HOLD_MS
    frames = snap.gif_rows(1000)
    assert len(frames) <= snap.GIF_MAX_FRAMES and frames[0] == 0 and frames[-1] == 999
    assert max(np.diff(frames)) == min(np.diff(frames[:-1]))


def test_the_policy_run_is_the_gif_when_there_is_one():
    assert snap.gif_controller({"joint_path": 1, "policy": 2, "planner": 3}) == "policy"
    assert snap.gif_controller({"planner": 3, "joint_path": 1}) == "planner"
    assert snap.gif_controller({}) is None
