"""Raw TOML dict → typed `Recipe` through `tscli.toml_reader`, reporting unknown keys, missing
keys and wrong types.

Values that fail their type check are left at their defaults and reported; range and
consistency checks are `tscli.recipe.validate`'s job.
"""

from __future__ import annotations

from typing import Any

from tscli.env.terms import term_problems
from tscli.recipe.layout import MOVED_KEYS, TERM_TABLES, TOP_TABLES, all_keys, term_registry
from tscli.recipe.schema import Recipe
from tscli.toml_reader import INVALID, Problem, TomlReader, did_you_mean, toml_value


def _elsewhere(table: str, key: str) -> str | None:
    """The fix for a key of another recipe table: where a key of that name lives."""
    homes = [s.path for s in all_keys() if s.name == key]
    if not homes:
        return None
    table_of = homes[0].rsplit(".", 1)[0].replace("[]", "")
    return f"'{key}' belongs in {table_of}: did you mean '{homes[0].replace('[]', '[0]')}'?"


def recipe_reader() -> TomlReader:
    """The reader of recipe tables: "is required", did-you-mean with the table ("ppo.gamma"), moved keys."""
    return TomlReader(missing="is required", qualified=True, elsewhere=_elsewhere, moved=MOVED_KEYS)


def convert_terms(raw: Any, kind: str, reader: TomlReader) -> Any:
    """A term table (`[rewards]`: name → its parameter table) as name → parameter dataclass, in the
    term order; unknown names get a did-you-mean, each term's parameters are type-checked and then
    checked by the term itself. A term set to `false` is left out (how `--set` removes one)."""
    if not isinstance(raw, dict):
        reader.problem(kind, f"expected a table of terms, got {toml_value(raw)}",
                       f"write each term as its own [{kind}.<name>] table")
        return INVALID
    registry = term_registry(kind)
    found: dict[str, Any] = {}
    for name, value in raw.items():
        path = f"{kind}.{name}"
        if value is False:
            continue
        if name not in registry:
            close = did_you_mean(name, registry)
            reader.problem(path, f"is not a known {kind[:-1]} term",
                           f"did you mean '{kind}.{close}'?" if close else f"use one of: {', '.join(registry)}")
            continue
        if kind == "rewards" and isinstance(value, (int, float)) and not isinstance(value, bool):
            reader.problem(path, f"expected a table, got {toml_value(value)}",
                           f"write {name} = {{ weight = {toml_value(float(value))} }}")
            continue
        params = reader.table(value, registry[name], path, path)
        if params is INVALID:
            continue
        for key, message, fix in term_problems(params):
            reader.problem(f"{path}.{key}", message, fix)
        found[name] = params
    if kind == "actions" and len(found) != 1 and not any(p.key.startswith("actions.") for p in reader.problems):
        reader.problem("actions", f"lists {len(found)} action terms",
                       f"list exactly one, e.g. [actions.task_space_delta] (terms: {', '.join(registry)})")
        return INVALID
    return {name: found[name] for name in registry if name in found}


def build_recipe(raw: dict[str, Any]) -> tuple[Recipe, list[Problem]]:
    """A Recipe from a parsed TOML document, and the key/type problems found on the way.

    Tables are applied in layout order ([run], [env], [[phases]], [ppo], [eval], then the term
    tables) whatever their order in the file, so [[phases]] and the terms land in the final `env`.
    """
    reader = recipe_reader()
    recipe = Recipe()
    for table in raw:
        if table not in TOP_TABLES and table not in TERM_TABLES:
            reader.unknown(table, table, "", [*TOP_TABLES, *TERM_TABLES], "unknown table")
    for table, (cls, attrs) in TOP_TABLES.items():
        if table not in raw:
            continue
        hint = list[cls] if table == "phases" else cls  # type: ignore[valid-type]
        converted = reader.value(raw[table], hint, table, table)
        if converted is INVALID:
            continue
        target: Any = recipe
        for attr in attrs[:-1]:
            target = getattr(target, attr)
        setattr(target, attrs[-1], converted)
    for kind in TERM_TABLES:  # after [env], which they are part of
        if kind in raw:
            terms = convert_terms(raw[kind], kind, reader)
            if terms is not INVALID:
                setattr(recipe.env, kind, terms)
    return recipe, reader.problems
