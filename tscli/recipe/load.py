"""`load_recipe`: read a recipe file, apply `--set` overrides, validate everything, return a Recipe."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any, Iterable

from tscli.errors import RecipeError
from tscli.recipe.convert import build_recipe
from tscli.recipe.layout import TERM_TABLES, default_term_tables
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
    for kind in TERM_TABLES:  # `--set rewards.proximity.weight=1` on a recipe that keeps the defaults
        if kind not in raw and any(o.tokens[0] == kind for o in parsed):
            raw[kind] = default_term_tables(kind)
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


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RecipeError(f"{path}: recipe file not found; fix: check the path (shipped recipes are in recipes/)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RecipeError(f"{path}: cannot read the recipe ({exc}); fix: pass a readable UTF-8 TOML file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RecipeError(f"{path}: not valid TOML ({exc}); fix: correct the syntax at that line") from None


def merge_recipes(base: dict[str, Any], child: dict[str, Any]) -> dict[str, Any]:
    """`child` over `base`: tables merge key by key (recursively); any other value, including the
    [[phases]] array, replaces the base's whole."""
    out = copy.deepcopy(base)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_recipes(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_recipe_document(path: Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The parsed recipe at `path` with its `extends = "other.toml"` chain resolved (the path is
    relative to the file that names it); `extends` itself is removed.

    Raises:
        RecipeError: a file in the chain is missing or not TOML, `extends` is not a string, or the
            chain comes back to a file it started from.
    """
    raw = _read_toml(path)
    if "extends" not in raw:
        return raw
    parent = raw.pop("extends")
    if not isinstance(parent, str) or not parent.strip():
        raise RecipeError(f"{path}: extends: expected the path of a recipe file, got {parent!r}; "
                          'fix: write e.g. extends = "best.toml" (relative to this file)')
    base_path = (path.parent / parent).resolve()
    chain = _chain + (path.resolve(),)
    if base_path in chain:
        raise RecipeError(f"{path}: extends: {parent!r} leads back to {base_path.name} "
                          f"({' -> '.join(p.name for p in chain + (base_path,))}); fix: remove the cycle")
    if not base_path.is_file():
        raise RecipeError(f"{path}: extends: {parent!r} is not a file ({base_path}); fix: name an existing "
                          "recipe, relative to this file")
    return merge_recipes(read_recipe_document(base_path, chain), raw)


def load_recipe(path: str | Path, overrides: Iterable[str] = ()) -> Recipe:
    """Read (following `extends`), override and validate a recipe file; `run.name` defaults to the
    file's stem.

    Raises:
        RecipeError: a file is missing or not TOML, or the recipe has problems (all listed).
    """
    path = Path(path)
    return recipe_from_dict(read_recipe_document(path), str(path), overrides, default_name=path.stem)
