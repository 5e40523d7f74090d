"""The furniture scene families of `tscli.env.scenes` (shelf, open_box, cage, and the table's
on/under shares): their boxes lie where the family puts them, and they are drawn per episode
from the seed alone."""

from __future__ import annotations

import copy

import pytest
import torch

from tscli.env import scenes as S
from tscli.env.episode_random import EpisodeDraws, episode_keys
from tscli.env.reach_env import ReachEnv
from tscli.env.target_pool import draw_episodes
from tscli.recipe.load import load_recipe
from tscli.robots.registry import get_pack

ROBOT = "crx10ia"
B = 256


@pytest.fixture(scope="module")
def scene() -> S.EpisodeScene:
    cfg = copy.deepcopy(load_recipe("recipes/cells.toml").env)
    cfg.robots, cfg.robot_weights, cfg.num_envs = [ROBOT], [], 4
    env = ReachEnv(cfg, [get_pack(ROBOT)])
    robot = env.robots[0]
    start_q, start, target, target_q = draw_episodes(robot, env.pools[0], B, cfg.targets,
                                                     torch.Generator().manual_seed(3))
    return S.EpisodeScene(robot, start_q, target_q, start, target, cfg.obstacles.clearance_m, 12)


def draws(seed: int = 0) -> EpisodeDraws:
    return EpisodeDraws(episode_keys(seed, ROBOT, torch.arange(B)), "obstacles")


def local(pose: torch.Tensor, point: torch.Tensor) -> torch.Tensor:
    """A point (B, 3) in the frames of boxes (B, C, 4, 4): (B, C, 3)."""
    rel = point[:, None] - pose[..., :3, 3]
    return (pose[..., :3, :3].transpose(-1, -2) @ rel[..., None])[..., 0]


def inside(pose: torch.Tensor, half: torch.Tensor, point: torch.Tensor) -> torch.Tensor:
    """(B, C) whether the point lies in box c."""
    return (local(pose, point).abs() <= half).all(-1)


def extent_in(frame: torch.Tensor, pose: torch.Tensor, half: torch.Tensor, exists: torch.Tensor):
    """Corners of the existing boxes in `frame` (B, 4, 4): their lower and upper bounds (B, 3)."""
    signs = torch.tensor([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=pose.dtype)
    corners = pose[..., None, :3, :3] @ (signs[None, None, :, :, None] * half[:, :, None, :, None])
    corners = corners[..., 0] + pose[..., None, :3, 3]  # (B, C, 8, 3)
    rel = (frame[:, None, None, :3, :3].transpose(-1, -2) @ (corners - frame[:, None, None, :3, 3])[..., None])[..., 0]
    big = torch.full_like(rel, float("inf"))
    lo = torch.where(exists[..., None, None], rel, big).flatten(1, 2).amin(1)
    hi = torch.where(exists[..., None, None], rel, -big).flatten(1, 2).amax(1)
    return lo, hi


def test_a_shelf_holds_the_target_between_two_boards_with_its_front_open_to_the_robot(scene):
    pose, half, exists = S.shelf(scene, draws(), torch.arange(B))
    tool = scene.target[:, :3, 3]
    assert not (inside(pose, half, tool) & exists).any()  # the target is in no board or panel
    lo, hi = extent_in(pose[:, 0], pose, half, exists)
    p = local(pose[:, :1], tool)[:, 0]
    assert ((p > lo) & (p < hi)).all()  # inside the bookcase's volume
    # the board under the target's top face lies under the hand, the one over it above: between two boards
    top_under = pose[:, 3, 2, 3] + half[:, 3, 2]
    bottom_over = pose[:, 4, 2, 3] - half[:, 4, 2]
    hand = S.hand_heights(scene)
    assert (top_under[exists[:, 3]] <= hand[exists[:, 3], 0] - scene.clearance_m + 1e-5).all()
    assert (bottom_over >= hand[:, 1] + scene.clearance_m - 1e-5).all()
    assert (pose[:, 5, 2, 3] > pose[:, 4, 2, 3]).all() and (pose[exists[:, 6], 6, 2, 3] < pose[exists[:, 6], 3, 2, 3]).all()
    # the back lies farther from the base than the target, the open front nearer: it faces the robot
    back = pose[:, 0, :2, 3].norm(dim=-1)
    assert (back > tool[:, :2].norm(dim=-1)).float().mean() > 0.95
    floor = scene.robot.collision.config.floor_z or 0.0
    assert torch.allclose(pose[:, 1, 2, 3] - half[:, 1, 2], torch.full((B,), floor), atol=1e-5)  # stands on the floor


def test_an_open_box_holds_the_target_with_one_face_open(scene):
    pose, half, exists = S.open_box(scene, draws(), torch.arange(B))
    tool = scene.target[:, :3, 3]
    assert not (inside(pose, half, tool) & exists).any()
    assert (exists[:, 4] ^ exists[:, 5]).all() and exists[:, :4].all()  # the front or the lid is open
    assert 0.3 < exists[:, 5].float().mean() < 0.7
    everything = torch.ones_like(exists)
    lo, hi = extent_in(pose[:, 0], pose, half, everything)
    p = local(pose[:, :1], tool)[:, 0]
    assert ((p > lo) & (p < hi)).all()  # inside the box
    front, back = pose[:, 4, :2, 3].norm(dim=-1), pose[:, 1, :2, 3].norm(dim=-1)
    assert (front < back).float().mean() > 0.95  # the open side is the one facing the robot


def test_a_cage_surrounds_the_target_with_gaps(scene):
    pose, half = S.cage(scene, draws(), torch.arange(B))
    tool = scene.target[:, :3, 3]
    assert not inside(pose, half, tool).any()
    everything = torch.ones(B, 12, dtype=torch.bool)
    lo, hi = extent_in(pose[:, 0], pose, half, everything)
    p = local(pose[:, :1], tool)[:, 0]
    assert ((p > lo) & (p < hi)).all()
    # the posts and bars cover only a small part of the cage's side faces: there are ways in
    side_area = 2 * (hi[:, 2] - lo[:, 2]) * ((hi[:, 0] - lo[:, 0]) + (hi[:, 1] - lo[:, 1]))
    bars = 4 * half[..., 0] * half[..., 2]  # x-z face of every box; posts and bars are thin in one axis
    assert (bars.sum(1) < 0.5 * side_area).all()


def test_the_table_can_put_its_top_just_under_or_over_the_target(scene):
    under = S.TableParams(under_fraction=1.0)
    pose, half = S.table(scene, draws(), torch.arange(B), under)
    z = scene.target[:, 2, 3]
    assert ((pose[:, 0, 2, 3] - half[:, 0, 2] - z) >= 0.03 * scene.robot.reach - 1e-5).all()
    on = S.TableParams(on_fraction=1.0)
    pose, half = S.table(scene, draws(), torch.arange(B), on)
    gap = z - (pose[:, 0, 2, 3] + half[:, 0, 2])
    assert (gap >= 0.01 * scene.robot.reach - 1e-5).all() and (gap <= 0.06 * scene.robot.reach + 1e-5).all()
    # without the shares the table draws what it drew before (same numbers, no extra draws)
    plain = S.table(scene, draws(), torch.arange(B))
    zero = S.table(scene, draws(), torch.arange(B), S.TableParams())
    assert torch.equal(plain[0], zero[0])
    assert S.TableParams(on_fraction=0.6, under_fraction=0.6).problems()


@pytest.mark.parametrize("name", ["shelf", "open_box", "cage"])
def test_families_are_reproducible_by_seed_and_kept_clear(scene, name):
    generate = {"shelf": S.shelf, "open_box": S.open_box, "cage": S.cage}[name]
    a, b, c = (generate(scene, draws(seed), torch.arange(B)) for seed in (0, 0, 1))
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert not torch.equal(a[0], c[0])
    term = S.SCENE_TERMS[name]
    got = term.obstacles(scene, draws(), term.params(), None)
    assert got.valid.any(1).float().mean() > 0.9
    for q in (scene.start_q, scene.target_q):
        report, _ = scene.robot.check(q, got, scene=True)
        assert (report.obstacle_clearance[got.valid] >= scene.clearance_m - 1e-6).all()
