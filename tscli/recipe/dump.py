"""A Recipe back to the recipe's TOML layout: the "resolved recipe" that dry-run prints and runs store."""

from __future__ import annotations

import dataclasses
from typing import Any

from tscli.recipe.layout import MOVED_KEYS, TERM_TABLES, TOP_TABLES, get_path, table_fields
from tscli.recipe.schema import Recipe
from tscli.recipe.toml_text import dumps
from tscli.toml_reader import is_table_type


def _table_dict(obj: Any, table: str) -> dict[str, Any]:
    """The keys a recipe table writes for one dataclass instance (sub-tables nested as dicts)."""
    out: dict[str, Any] = {}
    for f, hint in table_fields(table, type(obj)):
        value = getattr(obj, f.name)
        if is_table_type(hint):
            out[f.name] = _table_dict(value, f"{table}.{f.name}")
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def recipe_to_dict(recipe: Recipe) -> dict[str, Any]:
    """Every key of the recipe with its resolved value, in the recipe's layout (see `layout`)."""
    out: dict[str, Any] = {}
    for table, (_, attrs) in TOP_TABLES.items():
        value = get_path(recipe, attrs)
        if table == "phases":
            out[table] = [_table_dict(phase, table) for phase in value]
        else:
            out[table] = _table_dict(value, table)
    for kind in TERM_TABLES:
        out[kind] = {name: dataclasses.asdict(params) for name, params in getattr(recipe.env, kind).items()}
    assert all(key.split(".")[-1] not in out["env"] for key in MOVED_KEYS)
    return out


def dump_recipe(recipe: Recipe, header: str = "") -> str:
    """The resolved recipe as TOML text, which `load_recipe` reads back to an equal Recipe.

    Args:
        header: comment lines put first (each line gets a "# ").
    """
    lines = "".join(f"# {line}\n" for line in header.splitlines()) if header else ""
    return lines + dumps(recipe_to_dict(recipe))


__all__ = ["dump_recipe", "recipe_to_dict"]
