"""Per-episode scene seeds (`env.episode_seeds`): an episode's scene depends only on (seed, robot, index)."""

from __future__ import annotations

import torch

from tscli.env.episode_random import EpisodeDraws, GeneratorDraws, episode_keys, mix64, mix_int
from tscli.env.reach_env import EpisodeNumbers, ReachEnv
from tscli.policy.loaded import load_run
from tscli.eval.results import evaluate
from tscli.eval.settings import EvalSettings
from tscli.recipe.load import recipe_from_dict
from tscli.robots.registry import discover

SHORT = ["env.episode_length=12"]


def splitmix_reference(x: int) -> int:
    """splitmix64's mixer on Python ints (the published constants), as unsigned 64-bit."""
    m = (1 << 64) - 1
    z = (x + 0x9E3779B97F4A7C15) & m
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
    return z ^ (z >> 31)


def test_mixer_matches_splitmix64_on_int64_bit_patterns():
    for x in (0, 1, 12345, (1 << 63) - 1, 1 << 63, (1 << 64) - 1, 0xDEADBEEFCAFEBABE):
        assert mix_int(x) & ((1 << 64) - 1) == splitmix_reference(x)
    t = torch.tensor([3, -5], dtype=torch.int64)
    assert [int(v) & ((1 << 64) - 1) for v in mix64(t)] == [splitmix_reference(3), splitmix_reference(-5 & ((1 << 64) - 1))]


def test_episode_draws_of_a_row_do_not_depend_on_the_other_rows():
    keys = episode_keys(1000, "crx10ia", torch.arange(40))
    whole = EpisodeDraws(keys, "targets")
    u, n, i = whole.rand(torch.arange(40), 3, 2), whole.randn(torch.arange(40), 5), whole.randint(2, 7, torch.arange(40), 4)
    part = EpisodeDraws(keys[[31, 4]], "targets")
    rows = torch.arange(2)
    assert torch.equal(part.rand(rows, 3, 2), u[[31, 4]])
    assert torch.equal(part.randn(rows, 5), n[[31, 4]])
    assert torch.equal(part.randint(2, 7, rows, 4), i[[31, 4]])
    assert 0.0 <= float(u.min()) and float(u.max()) < 1.0 and int(i.min()) >= 2 and int(i.max()) <= 6
    # other stream, seed or robot: other numbers
    assert not torch.equal(EpisodeDraws(keys, "obstacles").rand(torch.arange(40), 3, 2), u)
    assert not torch.equal(EpisodeDraws(episode_keys(1001, "crx10ia", torch.arange(40)), "targets")
                           .rand(torch.arange(40), 3, 2), u)
    assert not torch.equal(EpisodeDraws(episode_keys(1000, "gofa5", torch.arange(40)), "targets")
                           .rand(torch.arange(40), 3, 2), u)
    big = EpisodeDraws(episode_keys(0, "x", torch.arange(4000)), "n").randn(torch.arange(4000), 10)
    assert abs(float(big.mean())) < 0.01 and abs(float(big.std()) - 1.0) < 0.01


def test_generator_draws_are_the_plain_generator_calls():
    g1, g2 = torch.Generator().manual_seed(4), torch.Generator().manual_seed(4)
    d = GeneratorDraws(g1)
    rows = torch.arange(6)
    assert torch.equal(d.rand(rows, 4, 3).reshape(24, 3), torch.rand(24, 3, generator=g2))
    assert torch.equal(d.randn(rows, 4, 3).reshape(24, 3), torch.randn(24, 3, generator=g2))
    assert torch.equal(d.randint(1, 4, rows, 1), torch.randint(1, 4, (6, 1), generator=g2))


def _env(num_envs: int, first: list[int], episode_seeds: bool = True) -> ReachEnv:
    recipe = recipe_from_dict({"env": {"num_envs": num_envs, "robots": ["crx10ia"], "episode_seeds": episode_seeds,
                                       "obstacles": {"min_count": 1}, "targets": {"pool_size": 256}}},
                              "<test>", default_name="t")
    return ReachEnv(recipe.env, [discover().get("crx10ia")], episodes=EpisodeNumbers(torch.tensor(first), 1))


def _scene(env: ReachEnv, e: int) -> list[torch.Tensor]:
    o = env.obstacles
    return [env.q[e], env.target[e], o.kind[e], o.pose[e], o.size[e], o.valid[e]]


def test_scene_of_an_episode_is_the_same_in_any_batch_and_after_any_history():
    a = _env(6, [0, 10, 20, 30, 40, 50])
    b = _env(2, [21, 40])
    # env 2 of `a` moves on to episode 21 after a reset of its own, env 1 and 5 reset too
    mask = torch.zeros(6, dtype=torch.bool)
    mask[[1, 2, 5]] = True
    a._reset_envs(mask)
    assert a.episode_id.tolist() == [0, 11, 21, 30, 40, 51]
    for ea, eb in ((2, 0), (4, 1)):
        for x, y in zip(_scene(a, ea), _scene(b, eb)):
            assert torch.equal(x, y)
    assert not torch.equal(a.target[0], a.target[3])
    assert int(a.obstacles.valid.sum()) >= 6  # min_count 1: every scene has an obstacle


def test_without_episode_seeds_the_scene_depends_on_the_batch():
    stream = [_env(6, list(range(6)), episode_seeds=False), _env(2, [0, 1], episode_seeds=False)]
    keyed = [_env(6, list(range(6))), _env(2, [0, 1])]
    assert not torch.equal(stream[0].target[:2], stream[1].target)  # one stream drawn for 6 envs, or for 2
    assert torch.equal(keyed[0].target[:2], keyed[1].target)


def test_more_episodes_keep_the_first_ones_and_chunks_are_independent(tiny_run):
    policy = load_run(tiny_run)
    five = evaluate(policy, ["gofa5"], EvalSettings(episodes=5, seed=3, max_envs=5, chunk_episodes=5,
                                                    overrides=SHORT))["robots"]["gofa5"]
    ten = evaluate(policy, ["gofa5"], EvalSettings(episodes=10, seed=3, max_envs=5, chunk_episodes=5,
                                                   overrides=SHORT))["robots"]["gofa5"]
    assert ten["chunks"] == 2 and five["chunks"] == 1
    for field in ("success", "final_distance_m", "length", "path_length_m"):
        assert ten["episodes_detail"][field][:5] == five["episodes_detail"][field]
    assert ten["episodes_detail"]["env_index"] == [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    assert ten["episodes_detail"]["final_distance_m"][5:] != five["episodes_detail"]["final_distance_m"]
