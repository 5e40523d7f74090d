"""TinyRenderer snapshots show the robot, obstacles and target frame; PNG and GIF files are written."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from tscli.collision.obstacles import BOX, SPHERE
from tscli.robots.registry import get_pack
from tscli.pybullet.errors import SimError
from tscli.pybullet.render import Renderer, save_png, write_gif
from tscli.pybullet.world import PyBulletWorld, pack_reach

W, H = 200, 150


@pytest.fixture(scope="module")
def scene():
    pack = get_pack("crx10ia")
    world = PyBulletWorld([pack, get_pack("gofa5")], visuals=True)
    world.set_configuration(0, pack.home)
    yield world, Renderer(world), pack_reach(pack)
    world.close()


def changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    return int((np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 60).sum())


def strong(img: np.ndarray, channel: int) -> int:
    """Pixels where one channel clearly dominates (saturated red, green or blue)."""
    x = img.astype(int)
    others = [c for c in range(3) if c != channel]
    return int(((x[..., channel] > 120) & (x[..., channel] > 2 * x[..., others].max(axis=-1))).sum())


def test_snapshot_shape_and_robot_visible(scene):
    world, renderer, reach = scene
    img = renderer.snapshot(0, W, H)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    robot = world.robot(0)  # moved out of view: the image must change where the robot was
    base = robot.base_position
    robot.place((base[0], base[1] + 500.0, base[2]))
    try:
        empty = renderer.snapshot(0, W, H)
    finally:
        robot.place(base)
    assert changed_pixels(img, empty) > 0.02 * W * H


def test_target_frame_and_obstacles_visible(scene):
    world, renderer, reach = scene
    before = renderer.snapshot(0, W, H)
    target = np.eye(4)
    target[:3, 3] = (0.5 * reach, -0.4 * reach, 0.3 * reach)
    world.set_target(0, target)
    with_target = renderer.snapshot(0, W, H)
    for channel in range(3):  # x red, y green, z blue
        assert strong(with_target, channel) > strong(before, channel) + 3, channel
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[0, :3, 3] = (0.3 * reach, 0.5 * reach, 0.2 * reach)
    poses[1, :3, 3] = (-0.4 * reach, -0.2 * reach, 0.5 * reach)
    world.set_obstacles(0, [BOX, SPHERE], poses, [[0.08 * reach] * 3, [0.08 * reach, 0, 0]])
    with_obstacles = renderer.snapshot(0, W, H)
    assert changed_pixels(with_target, with_obstacles) > 100
    assert strong(with_obstacles, 0) > strong(with_target, 0) + 50  # red obstacles
    world.set_target(0, None)
    world.set_obstacles(0, [], np.zeros((0, 4, 4)), np.zeros((0, 3)))
    assert changed_pixels(renderer.snapshot(0, W, H), before) < 0.002 * W * H


def test_path_and_isolation(scene):
    world, renderer, reach = scene
    before = renderer.snapshot(0, W, H)
    for k in range(10):
        world.add_path_point(0, (0.6 * reach, -0.5 * reach + 0.1 * k * reach, 0.6 * reach))
    assert changed_pixels(before, renderer.snapshot(0, W, H)) > 30
    world.clear_path(0)
    assert changed_pixels(before, renderer.snapshot(0, W, H)) < 0.002 * W * H
    # Rendering restores the other slot where it was.
    assert np.allclose(world.robot(1).base_position, (world.spacing_m, 0.0, 0.0))


def test_png_and_gif_files(tmp_path, scene):
    world, renderer, _ = scene
    frames = []
    for k in range(3):
        q = np.array(world.packs[0].home)
        q[0] += 0.4 * k
        world.set_configuration(0, q)
        frames.append(renderer.snapshot(0, W, H))
    png = save_png(frames[0], tmp_path / "sub" / "a.png")
    assert np.array_equal(np.asarray(Image.open(png).convert("RGB")), frames[0])
    gif = write_gif(frames, tmp_path / "a.gif", fps=5)
    with Image.open(gif) as im:
        assert im.n_frames == 3 and im.size == (W, H)
        assert im.info["duration"] == 200
    with pytest.raises(SimError, match="uint8"):
        save_png(frames[0].astype(float), tmp_path / "b.png")
    with pytest.raises(SimError, match="at least one frame"):
        write_gif([], tmp_path / "c.gif")


@pytest.mark.parametrize("width, height", [(15, 100), (100, 15), (4097, 16), (16, 4097)])
def test_snapshot_sizes_outside_the_bounds_are_refused(scene, width, height):
    world, renderer, _ = scene
    with pytest.raises(SimError, match=rf"image size {width}x{height}: each side must be 16 to 4096 pixels"):
        renderer.snapshot(0, width, height)
