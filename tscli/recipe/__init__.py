"""Training recipes: TOML schema, loading with `--set` overrides, validation, rsl-rl mapping.

    recipe = load_recipe("recipes/paper.toml", ["ppo.learning_rate=1e-3"])
    train_cfg = to_rsl_rl_config(recipe)
"""

from tscli.recipe.dump import dump_recipe, recipe_to_dict
from tscli.recipe.load import load_recipe, recipe_from_dict
from tscli.recipe.rsl_rl_config import OBS_GROUP, to_rsl_rl_config
from tscli.recipe.schema import PPOConfig, Recipe, RunConfig

__all__ = ["OBS_GROUP", "PPOConfig", "Recipe", "RunConfig", "dump_recipe", "load_recipe", "recipe_from_dict",
           "recipe_to_dict", "to_rsl_rl_config"]
