"""MDP terms: a term defined here, listed in a recipe, is computed and trained with; one left out is not."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest
import torch

from test_train import tiny_recipe
from tscli.env import observations, rewards
from tscli.env.reach_env import ReachEnv
from tscli.errors import RecipeError
from tscli.recipe.load import recipe_from_dict
from tscli.recipe.dump import dump_recipe
from tscli.robots.registry import discover
from tscli.train.trainer import train_run


@dataclass
class HeightParams:
    """Attributes: weight (≥ 0); floor_m: height below which the tool is penalised."""

    weight: float
    floor_m: float = 0.3

    def problems(self):
        return [] if self.floor_m > 0 else [("floor_m", f"= {self.floor_m} must be > 0", "e.g. floor_m = 0.3")]


def tool_height(env: ReachEnv, p) -> torch.Tensor:
    """The tool's height above the base / reach (1)."""
    return (env.tool[:, 2, 3] / env.reach)[:, None]


def stay_high(s: rewards.StepOutcome, p: HeightParams) -> torch.Tensor:
    """−1 per step while the tool is below floor_m above the base."""
    return -(s.env.tool[:, 2, 3] < p.floor_m).float()


@pytest.fixture
def custom_terms(monkeypatch):
    monkeypatch.setitem(observations.OBSERVATION_TERMS, "tool_height", observations.ObservationTerm(tool_height))
    monkeypatch.setitem(rewards.REWARD_TERMS, "stay_high", rewards.RewardTerm(stay_high, HeightParams))


def _recipe(tmp_path, extra: dict):
    raw = tiny_recipe(tmp_path, 48 * 16 * 3)
    doc = dump_recipe(raw)
    import tomllib

    parsed = tomllib.loads(doc)
    for kind, terms in extra.items():
        parsed[kind].update(terms)
    return recipe_from_dict(parsed, "<terms>")


def test_a_term_defined_in_a_test_is_listed_computed_and_trained_with(tmp_path, custom_terms):
    plain = _recipe(tmp_path / "plain", {})
    recipe = _recipe(tmp_path / "custom", {"observations": {"tool_height": {}},
                                           "rewards": {"stay_high": {"weight": 2.0, "floor_m": 0.25}}})
    assert recipe.env.rewards["stay_high"] == HeightParams(2.0, 0.25)
    registry = discover()
    env_plain = ReachEnv(plain.env, [registry.get("lrmate200id4s")])
    env = ReachEnv(recipe.env, [registry.get("lrmate200id4s")])
    width = env.get_observations()["policy"].shape[1]
    assert width == env_plain.get_observations()["policy"].shape[1] + 1  # listed: computed
    assert torch.allclose(env.get_observations()["policy"][:, -1], env.tool[:, 2, 3] / env.reach)
    _, _, _, extras = env.step(torch.zeros(env.num_envs, 6))
    assert "/reward/stay_high" in extras["log"] and "/reward/stay_high" not in env_plain.step(
        torch.zeros(env.num_envs, 6))[3]["log"]
    run = train_run(recipe, name="custom")
    meta = json.loads((run.run_dir / "export/policy.json").read_text())
    assert meta["observation_dim"] == width and meta["observation_terms"][-1] == "tool_height"
    assert "stay_high" in (run.run_dir / "recipe.toml").read_text()  # the run records its terms
    lines = (run.run_dir / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == 3


def test_a_term_checks_its_own_parameters(tmp_path, custom_terms):
    with pytest.raises(RecipeError) as info:
        _recipe(tmp_path, {"rewards": {"stay_high": {"weight": 1.0, "floor_m": -1.0}}})
    assert "rewards.stay_high.floor_m: = -1.0 must be > 0; fix: e.g. floor_m = 0.3" in str(info.value)
    with pytest.raises(RecipeError) as info:
        _recipe(tmp_path, {"rewards": {"stay_high": {"weight": 1.0, "floor": 0.2}}})
    assert "rewards.stay_high.floor: unknown key; fix: did you mean 'rewards.stay_high.floor_m'?" in str(info.value)


def test_a_term_left_out_is_not_computed(tmp_path, monkeypatch):
    calls = {"n": 0}

    def counted(env, p):
        calls["n"] += 1
        return env.tool.new_zeros(env.num_envs, 1)

    monkeypatch.setitem(observations.OBSERVATION_TERMS, "counted", observations.ObservationTerm(counted))
    recipe = _recipe(tmp_path, {})
    env = ReachEnv(recipe.env, [discover().get("lrmate200id4s")])
    env.step(torch.zeros(env.num_envs, 6))
    assert calls["n"] == 0
