"""The recipe whose env settings an evaluation uses: the policy's run recipe, overridable."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Iterable

from tscli.env.config import EnvConfig
from tscli.recipe.load import load_recipe, recipe_from_dict
from tscli.recipe.schema import Recipe


def eval_recipe(recipe_path: Path | None, overrides: Iterable[str] = ()) -> Recipe:
    """The recipe at `recipe_path` (defaults when None) with `--set` overrides, validated."""
    if recipe_path is None:
        return recipe_from_dict({}, "<recipe defaults>", overrides, default_name="eval")
    return load_recipe(recipe_path, overrides)


def robot_env_config(recipe: Recipe, robot_id: str, num_envs: int, seed: int) -> EnvConfig:
    """A copy of the recipe's env config for `num_envs` envs of one robot, seeded with `seed`,
    with the scene diagnostics on, the success tolerances as written (no training margin) and a
    safety filter and a stall handover of mode "eval" switched on."""
    cfg = copy.deepcopy(recipe.env)
    cfg.robots = [robot_id]
    cfg.robot_weights = []
    cfg.num_envs = num_envs
    cfg.seed = seed
    for phase in cfg.phases:
        phase.success_margin = 0.0
    cfg.scene_diagnostics = True  # does not draw random numbers: scenes stay those of the seed
    if cfg.safety_filter == "eval":
        cfg.safety_filter = "always"
    if cfg.stall_handover == "eval":
        cfg.stall_handover = "always"
    return cfg
