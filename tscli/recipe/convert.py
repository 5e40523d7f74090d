"""Raw TOML dict → typed `Recipe`, reporting unknown keys, missing keys and wrong types.

Values that fail their type check are left at their defaults and reported; range and
consistency checks are `tscli.recipe.validate`'s job.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from typing import Any

from tscli.env.terms import term_problems
from tscli.recipe.layout import (MOVED_KEYS, TERM_TABLES, TOP_TABLES, all_keys, field_default, is_table_type,
                                 table_fields, term_registry, type_name)
from tscli.recipe.problem import Problem
from tscli.recipe.schema import Recipe
from tscli.recipe.toml_text import toml_value

_INVALID = object()


def _suggest(key: str, table: str, valid: list[str]) -> str:
    """The fix for an unknown key: the closest key of the table, or where a key of that name lives."""
    close = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
    if not close:  # an abbreviation spelled out: [enviroment] for [env]
        close = [name for name in valid if len(name) >= 3 and key.lower().startswith(name)][:1]
    prefix = f"{table}." if table else ""
    if close:
        return f"did you mean '{prefix}{close[0]}'?"
    elsewhere = [s.path for s in all_keys() if s.name == key]
    if elsewhere:
        return f"'{key}' belongs in {elsewhere[0].rsplit('.', 1)[0].replace('[]', '')}: did you mean '{elsewhere[0].replace('[]', '[0]')}'?"
    shown = ", ".join(valid)
    return f"remove it; valid keys{' in [' + table + ']' if table else ''}: {shown}"


def _article(noun: str) -> str:
    """ "integer" → "an integer", "list of strings" → "a list of strings"."""
    return ("an " if noun[:1] in "aeiou" else "a ") + noun


def _example(path: str, hint: Any, default: Any) -> str:
    """An example assignment for a key, from its default when it has one."""
    leaf = path.rsplit(".", 1)[-1]
    if default is dataclasses.MISSING or default == [] or default == ():
        samples = {int: "1", float: "0.5", str: '"name"', bool: "true"}
        args = typing.get_args(hint)
        value = samples.get(hint) or (f"[{samples.get(args[0], '1')}]" if args else "...")
    else:
        value = toml_value(default)
    return value if leaf.endswith("]") else f"{leaf} = {value}"


def convert_value(value: Any, hint: Any, path: str, default: Any, problems: list[Problem]) -> Any:
    """A TOML value checked (and converted) against a field type, or `_INVALID` after a problem."""
    def wrong() -> object:
        got = type_name(type(value)) if not isinstance(value, (dict, list)) else ("table" if isinstance(value, dict) else "list")
        want = _article(type_name(hint))
        problems.append(Problem(path, f"expected {want}, got {_article(got)} {toml_value(value)}",
                                f"write {want}, e.g. {_example(path, hint, default)}"))
        return _INVALID

    if hint is bool:
        return value if isinstance(value, bool) else wrong()
    if hint is int:
        if isinstance(value, bool):
            return wrong()
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
            return int(value)
        return wrong()
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                problems.append(Problem(path, f"= {toml_value(value)} is not a finite number",
                                        f"write a finite number, e.g. {_example(path, hint, default)}"))
                return _INVALID
            return float(value)
        return wrong()
    if hint is str:
        return value if isinstance(value, str) else wrong()
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (list, tuple):
        if not isinstance(value, list):
            return wrong()
        item_hint = args[0]
        items = []
        for i, item in enumerate(value):
            if is_table_type(item_hint):
                items.append(convert_table(item, item_hint, path.replace("[]", ""), f"{path}[{i}]", problems))
            else:
                items.append(convert_value(item, item_hint, f"{path}[{i}]", dataclasses.MISSING, problems))
        if any(item is _INVALID for item in items):
            return _INVALID
        return tuple(items) if origin is tuple else items
    raise TypeError(f"recipe layout has no converter for {hint!r} at {path}")


def convert_table(raw: Any, cls: type, table: str, path: str, problems: list[Problem]) -> Any:
    """A dataclass instance from a TOML table; missing keys take defaults, required ones are reported.

    Args:
        raw: the TOML value found for the table.
        cls: the dataclass it fills.
        table: the table's layout name ("env.obstacles", "phases"), for moved-key lookups.
        path: the key path shown in messages ("env.obstacles", "phases[2]").
    """
    if not isinstance(raw, dict):
        problems.append(Problem(path, f"expected a table, got {toml_value(raw)}",
                                f"write it as a [{table}] table" if table != "phases" else
                                "write each phase as a [[phases]] table"))
        return _INVALID
    fields = table_fields(table, cls)
    names = [f.name for f, _ in fields]
    values: dict[str, Any] = {}
    for key, value in raw.items():
        key_path = f"{path}.{key}"
        if f"{table}.{key}" in MOVED_KEYS:
            problems.append(Problem(key_path, "is not a key of this table", MOVED_KEYS[f"{table}.{key}"]))
            continue
        if key not in names:
            problems.append(Problem(key_path, "unknown key", _suggest(key, table, names)))
            continue
        f, hint = fields[names.index(key)]
        if is_table_type(hint):
            converted = convert_table(value, hint, f"{table}.{key}", key_path, problems)
        else:
            converted = convert_value(value, hint, key_path, field_default(f), problems)
        if converted is not _INVALID:
            values[key] = converted
    for f, hint in fields:
        if f.name not in raw and field_default(f) is dataclasses.MISSING:
            problems.append(Problem(f"{path}.{f.name}", "is required",
                                    f"add {_example(f.name, hint, dataclasses.MISSING)} to [{'[phases]' if table == 'phases' else table}]"))
    if any(field_default(f) is dataclasses.MISSING and f.name not in values for f, _ in fields):
        return _INVALID
    return cls(**values)


def convert_terms(raw: Any, kind: str, problems: list[Problem]) -> Any:
    """A term table (`[rewards]`: name → its parameter table) as name → parameter dataclass, in the
    term order; unknown names get a did-you-mean, each term's parameters are type-checked and then
    checked by the term itself. A term set to `false` is left out (how `--set` removes one)."""
    if not isinstance(raw, dict):
        problems.append(Problem(kind, f"expected a table of terms, got {toml_value(raw)}",
                                f"write each term as its own [{kind}.<name>] table"))
        return _INVALID
    registry = term_registry(kind)
    found: dict[str, Any] = {}
    for name, value in raw.items():
        path = f"{kind}.{name}"
        if value is False:
            continue
        if name not in registry:
            close = difflib.get_close_matches(name, list(registry), n=1, cutoff=0.6)
            problems.append(Problem(path, f"is not a known {kind[:-1]} term",
                                    f"did you mean '{kind}.{close[0]}'?" if close else
                                    f"use one of: {', '.join(registry)}"))
            continue
        if kind == "rewards" and isinstance(value, (int, float)) and not isinstance(value, bool):
            problems.append(Problem(path, f"expected a table, got {toml_value(value)}",
                                    f"write {name} = {{ weight = {toml_value(float(value))} }}"))
            continue
        params = convert_table(value, registry[name], path, path, problems)
        if params is _INVALID:
            continue
        problems.extend(Problem(f"{path}.{key}", message, fix) for key, message, fix in term_problems(params))
        found[name] = params
    if kind == "actions" and len(found) != 1 and not any(p.key.startswith("actions.") for p in problems):
        problems.append(Problem("actions", f"lists {len(found)} action terms",
                                f"list exactly one, e.g. [actions.task_space_delta] (terms: {', '.join(registry)})"))
        return _INVALID
    return {name: found[name] for name in registry if name in found}


def build_recipe(raw: dict[str, Any]) -> tuple[Recipe, list[Problem]]:
    """A Recipe from a parsed TOML document, and the key/type problems found on the way.

    Tables are applied in layout order ([run], [env], [[phases]], [ppo], [eval], then the term
    tables) whatever their order in the file, so [[phases]] and the terms land in the final `env`.
    """
    problems: list[Problem] = []
    recipe = Recipe()
    for table in raw:
        if table not in TOP_TABLES and table not in TERM_TABLES:
            problems.append(Problem(table, "unknown table", _suggest(table, "", [*TOP_TABLES, *TERM_TABLES])))
    for table, (cls, attrs) in TOP_TABLES.items():
        if table not in raw:
            continue
        value = raw[table]
        if table == "phases":
            if not isinstance(value, list):
                problems.append(Problem("phases", f"expected an array of tables, got {toml_value(value)}",
                                        "write each phase as its own [[phases]] table (double brackets)"))
                continue
            converted = convert_value(value, list[cls], "phases", dataclasses.MISSING, problems)  # type: ignore[valid-type]
        else:
            converted = convert_table(value, cls, table, table, problems)
        if converted is _INVALID:
            continue
        target: Any = recipe
        for attr in attrs[:-1]:
            target = getattr(target, attr)
        setattr(target, attrs[-1], converted)
    for kind in TERM_TABLES:  # after [env], which they are part of
        if kind in raw:
            terms = convert_terms(raw[kind], kind, problems)
            if terms is not _INVALID:
                setattr(recipe.env, kind, terms)
    return recipe, problems
