"""The `[scenes]` generators: what their obstacles look like, and that they keep the rules of
the random ones (clear of the body at start and target, per-episode draws)."""

from __future__ import annotations

import copy

import pytest
import torch

from tscli.env.scenes import SCENE_TERMS
from tscli.env.reach_env import ReachEnv
from tscli.recipe.load import load_recipe
from tscli.robots.registry import get_pack

ROBOT = "crx10ia"


def env_with(scenes: dict, num_envs: int = 64, seed: int = 0, episode_seeds: bool = False) -> ReachEnv:
    recipe = load_recipe("recipes/cells.toml")
    cfg = copy.deepcopy(recipe.env)
    cfg.robots, cfg.robot_weights, cfg.num_envs, cfg.seed = [ROBOT], [], num_envs, seed
    cfg.scenes = scenes
    cfg.episode_seeds = episode_seeds
    cfg.scene_diagnostics = True
    return ReachEnv(cfg, [get_pack(ROBOT)])


@pytest.mark.parametrize("name", [n for n in SCENE_TERMS if n != "random_primitives"])
def test_generated_obstacles_are_clear_of_start_and_target(name):
    env = env_with({name: SCENE_TERMS[name].params()})
    robot = env.robots[0]
    assert env.obstacles.valid.any(dim=1).float().mean() > 0.6  # most episodes get some
    for q in (env.q, env.target_q):
        report, _ = robot.check(q, env.obstacles, scene=True)
        assert (report.obstacle_clearance[env.obstacles.valid] >= env.cfg.obstacles.clearance_m - 1e-6).all()


def test_table_tops_lie_below_the_body_and_guards_block_the_line_more_often():
    tables = env_with({"table": SCENE_TERMS["table"].params()}, num_envs=128)
    report, _ = tables.robots[0].check(tables.target_q, None)
    lowest = report.min_floor_distance  # floor at 0
    valid = tables.obstacles.valid
    top = tables.obstacles.pose[..., 2, 3] + tables.obstacles.size[..., 2]
    assert (top[valid[:, 0], 0] < lowest[valid[:, 0]]).all()  # the target's table is under the arm
    guards = env_with({"guard": SCENE_TERMS["guard"].params()}, num_envs=128)
    primitives = env_with({"random_primitives": SCENE_TERMS["random_primitives"].params()}, num_envs=128)
    assert guards.joint_path_blocked.float().mean() > 2 * primitives.joint_path_blocked.float().mean()


def test_the_mix_follows_the_weights_and_episode_seeds_hold():
    mix = {"random_primitives": SCENE_TERMS["random_primitives"].params(weight=1.0),
           "bin": SCENE_TERMS["bin"].params(weight=1.0)}
    a = env_with(mix, num_envs=48, episode_seeds=True)
    b = env_with(mix, num_envs=16, episode_seeds=True)  # other batch: the first 16 episodes are the same
    for field in ("pose", "size", "valid"):
        assert torch.equal(getattr(a.obstacles, field)[:16], getattr(b.obstacles, field))
    # bins are boxes only; random scenes hold spheres and cylinders as well
    round_ones = ((a.obstacles.kind != 0) & a.obstacles.valid).any(1).float().mean()
    only_random = env_with({"random_primitives": SCENE_TERMS["random_primitives"].params()}, num_envs=48)
    all_random = ((only_random.obstacles.kind != 0) & only_random.obstacles.valid).any(1).float().mean()
    assert 0.2 * all_random < round_ones < 0.8 * all_random


def test_a_recipe_without_scenes_keeps_the_random_primitives(tmp_path):
    recipe = load_recipe("recipes/best.toml")
    assert recipe.env.scenes == {}
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "%s"\n[scenes]\ntabel = { weight = 1.0 }\n' % (
        (__import__("pathlib").Path("recipes/best.toml").resolve())))
    with pytest.raises(Exception) as info:
        load_recipe(bad)
    assert "did you mean 'scenes.table'" in str(info.value)
