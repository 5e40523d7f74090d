"""`load_recipe`: read a recipe file, apply `--set` overrides, validate everything, return a Recipe."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any, Iterable

from tscli.errors import RecipeError
from tscli.recipe.convert import build_recipe
from tscli.recipe.overrides import apply_overrides, parse_override
from tscli.recipe.problem import is_under, raise_problems
from tscli.recipe.schema import Recipe
from tscli.recipe.validate import check_recipe


def recipe_from_dict(raw: dict[str, Any], source: str = "<recipe>", overrides: Iterable[str] = (),
                     default_name: str = "recipe") -> Recipe:
    """A validated Recipe from an already parsed TOML document.

    Args:
        raw: the parsed document (not modified).
        source: how the recipe is named in messages (its file path).
        overrides: `--set` arguments, "key.path=value", applied in order before validation.
        default_name: `run.name` when the recipe leaves it empty.

    Raises:
        RecipeError: listing every problem (bad `--set`, unknown key, wrong type, out-of-range
            or inconsistent value), one line each.
    """
    raw = copy.deepcopy(raw)
    parsed = [parse_override(arg) for arg in overrides]
    origins = apply_overrides(raw, parsed)
    recipe, problems = build_recipe(raw)
    typed = [p.key for p in problems]
    # A key that failed its type check kept its default: do not also report its range.
    problems += [p for p in check_recipe(recipe) if not any(is_under(p.key, key) for key in typed)]
    raise_problems(problems, source, origins)
    if not recipe.run.name:
        recipe.run.name = default_name
    recipe.env.seed = recipe.run.seed
    return recipe


def load_recipe(path: str | Path, overrides: Iterable[str] = ()) -> Recipe:
    """Read, override and validate a recipe file; `run.name` defaults to the file's stem.

    Raises:
        RecipeError: the file is missing or not TOML, or the recipe has problems (all listed).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RecipeError(f"{path}: recipe file not found; fix: check the path (shipped recipes are in recipes/)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RecipeError(f"{path}: cannot read the recipe ({exc}); fix: pass a readable UTF-8 TOML file") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RecipeError(f"{path}: not valid TOML ({exc}); fix: correct the syntax at that line") from None
    return recipe_from_dict(raw, str(path), overrides, default_name=path.stem)
