"""ppo.init_noise_std_rotation_scale: the rotation actions' initial std, validated and applied."""

from __future__ import annotations

import pytest
import torch

from tscli.env.terms import DEFAULT_OBSERVATIONS
from tscli.env.reach_env import ReachEnv
from tscli.errors import TaskspaceError
from tscli.recipe.load import recipe_from_dict
from tscli.robots.registry import discover
from tscli.train.runner import TaskspaceRunner


def _recipe(tmp_path, **ppo):
    raw = {
        "run": {"name": "noise", "output_dir": str(tmp_path), "torch_threads": 1},
        "env": {"num_envs": 4, "robots": ["lrmate200id4s"], "episode_length": 10,
                "obstacles": {"max_count": 0}, "targets": {"pool_size": 64}},
        "phases": [{"name": "fine", "max_translation_m": 0.6, "max_rotation_deg": 20.0, "until_step": 64}],
        "observations": {name: {} for name in DEFAULT_OBSERVATIONS if name != "nearest_obstacles"},
        "ppo": {"num_steps_per_env": 16, "num_mini_batches": 4, "actor_hidden_dims": [8], "critic_hidden_dims": [8],
                **ppo},
    }
    return recipe_from_dict(raw, source="<noise>")


@pytest.mark.parametrize("scale, expected", [(1.0, [0.02] * 6), (10.0, [0.02] * 3 + [0.2] * 3)])
def test_rotation_actions_start_at_the_scaled_std(tmp_path, scale, expected):
    recipe = _recipe(tmp_path, init_noise_std=0.02, init_noise_std_rotation_scale=scale)
    env = ReachEnv(recipe.env, [discover().get("lrmate200id4s")])
    runner = TaskspaceRunner(env, recipe, tmp_path)
    std = runner.alg.actor.distribution.std_param.detach()
    assert torch.allclose(std, torch.tensor(expected), rtol=1e-6)


@pytest.mark.parametrize("bad", [0.0, -2.0])
def test_a_scale_that_is_not_positive_is_refused(tmp_path, bad):
    with pytest.raises(TaskspaceError, match="ppo.init_noise_std_rotation_scale"):
        _recipe(tmp_path, init_noise_std_rotation_scale=bad)
