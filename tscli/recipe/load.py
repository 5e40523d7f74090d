"""`load_recipe`: read a recipe file, apply `--set` overrides, validate everything, return a Recipe."""

from __future__ import annotations

import copy
import os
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
                     default_name: str = "recipe", files: dict[str, str] | None = None) -> Recipe:
    """A validated Recipe from an already parsed TOML document.

    Args:
        raw: the parsed document (not modified).
        source: how the recipe is named in messages (its file path).
        overrides: `--set` arguments, "key.path=value", applied in order before validation.
        default_name: `run.name` when the recipe leaves it empty.
        files: key path → the file of an `extends` chain that wrote it (`recipe_key_files`):
            a problem of a key from another file than `source` names that file.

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
    # A key that failed its type check kept its default (a list: the whole list): do not also report
    # its range, nor a consistency check that read it.
    typed = [p.key.split("[", 1)[0] for p in problems]
    problems += [p for p in check_recipe(recipe)
                 if not any(is_under(p.key, key) or any(is_under(i, key) or is_under(key, i) for i in p.inputs)
                            for key in typed)]
    raise_problems(problems, source, origins, files)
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


def read_recipe_document(path: Path) -> dict[str, Any]:
    """The parsed recipe at `path` with its `extends = "other.toml"` chain resolved (the path is
    relative to the file that names it); `extends` itself is removed.

    Raises:
        RecipeError: a file in the chain is missing or not TOML, `extends` is not a string, or the
            chain comes back to a file it started from.
    """
    return _merged(read_recipe_layers(path))


def _merged(layers: list[tuple[Path, dict[str, Any]]]) -> dict[str, Any]:
    """The documents of `read_recipe_layers`, each merged over the one before."""
    raw = layers[0][1]
    for _, child in layers[1:]:
        raw = merge_recipes(raw, child)
    return raw


def read_recipe_layers(path: Path, _chain: tuple[Path, ...] = ()) -> list[tuple[Path, dict[str, Any]]]:
    """The files of `path`'s `extends` chain and their parsed documents (`extends` removed), the
    root first and `path` last. A parent is named by the child's folder joined with its `extends`
    value, normalised ("recipes/best.toml"). Errors as `read_recipe_document`."""
    raw = _read_toml(path)
    if "extends" not in raw:
        return [(path, raw)]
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
    named = Path(os.path.normpath(path.parent / parent))
    return read_recipe_layers(named if named.resolve() == base_path else base_path, chain) + [(path, raw)]


def recipe_key_files(layers: list[tuple[Path, dict[str, Any]]]) -> dict[str, str]:
    """Key path ("ppo.learning_rate", "phases") → the file of `read_recipe_layers` whose value the
    merged document holds: the last file that sets it. Tables are followed into their keys; any
    other value (an array such as [[phases]] too) is one key, as `merge_recipes` merges."""
    files: dict[str, str] = {}

    def walk(table: dict[str, Any], prefix: str, file: str) -> None:
        for key, value in table.items():
            path = f"{prefix}.{key}" if prefix else key
            if isinstance(value, dict):
                files.pop(path, None)  # a value of the parent replaced by a table
                walk(value, path, file)
            else:
                for old in [p for p in files if p.startswith(path + ".") or p.startswith(path + "[")]:
                    del files[old]  # a table of the parent replaced by a value
                files[path] = file
    for file, raw in layers:
        walk(raw, "", str(file))
    return files


def load_recipe(path: str | Path, overrides: Iterable[str] = ()) -> Recipe:
    """Read (following `extends`), override and validate a recipe file; `run.name` defaults to the
    file's stem.

    Raises:
        RecipeError: a file is missing or not TOML, or the recipe has problems (all listed).
    """
    path = Path(path)
    layers = read_recipe_layers(path)
    files = recipe_key_files(layers) if len(layers) > 1 else None
    return recipe_from_dict(_merged(layers), str(path), overrides, default_name=path.stem, files=files)
