"""The recipe whose env settings an evaluation uses: the policy's run recipe, overridable."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Iterable

from tscli.env.config import EnvConfig
from tscli.policy.errors import PolicyError
from tscli.recipe.layout import TOP_TABLES
from tscli.recipe.load import load_recipe, recipe_from_dict
from tscli.recipe.schema import Recipe


def check_run_recipe(path: Path) -> None:
    """PolicyError if a run folder's recipe.toml is cut short.

    A run stores its resolved recipe (every table and key, written atomically, ending in a
    newline); a copy cut at a line boundary would still be valid TOML and silently fall back to
    defaults for what is missing. So: it must be UTF-8 TOML, end with a newline and hold every
    top-level table.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise PolicyError(f"{path}: cannot read the run's recipe ({exc.strerror or exc})") from None
    fix = "fix: restore it from a backup (taskspace train writes it when the run starts)"
    if not data.strip():
        raise PolicyError(f"{path}: the run's resolved recipe is empty; {fix}")
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise PolicyError(f"{path}: the run's resolved recipe is damaged (not UTF-8 TOML: {exc}); {fix}") from None
    missing = [t for t in TOP_TABLES if t not in doc and t != "eval"]  # runs written before [eval] lack it
    if missing or not data.endswith(b"\n"):
        what = f"lacks the table(s) {', '.join(missing)}" if missing else "does not end with a newline"
        raise PolicyError(f"{path}: the run's resolved recipe is cut short (it {what}); {fix}")


def eval_recipe(recipe_path: Path | None, overrides: Iterable[str] = ()) -> Recipe:
    """The recipe at `recipe_path` (defaults when None) with `--set` overrides, validated; a run
    folder's recipe.toml (the only kind a policy names) is checked for truncation first."""
    if recipe_path is None:
        return recipe_from_dict({}, "<recipe defaults>", overrides, default_name="eval")
    check_run_recipe(recipe_path)
    return load_recipe(recipe_path, overrides)


def robot_env_config(recipe: Recipe, robot_id: str, num_envs: int, seed: int) -> EnvConfig:
    """A copy of the recipe's env config for `num_envs` envs of one robot, seeded with `seed`,
    with per-episode scene seeds, the scene diagnostics and the two-level collision verdict
    (`env.exact_collision`) on and the success tolerances as written (no training margin)."""
    cfg = copy.deepcopy(recipe.env)
    cfg.robots = [robot_id]
    cfg.robot_weights = []
    cfg.num_envs = num_envs
    cfg.seed = seed
    for phase in cfg.phases:
        phase.success_margin = 0.0
    cfg.scene_diagnostics = True  # does not draw random numbers: scenes stay those of the seed
    cfg.episode_seeds = True  # episode i's scene from (seed, robot, i): chunks and shards are exact
    cfg.exact_collision = True  # collision verdicts on the meshes (the two-level check)
    return cfg
