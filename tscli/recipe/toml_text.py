"""A small TOML writer for recipes (values, tables, arrays of tables); `tomllib` reads it back."""

from __future__ import annotations

import json
import math
from typing import Any


def toml_value(value: Any) -> str:
    """One value as TOML: strings quoted, booleans lower-case, floats always with '.' or 'e'."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return json.dumps(str(value))


def _is_table_list(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def dumps(doc: dict[str, Any]) -> str:
    """A TOML document from nested dicts: scalars of a table first, then its sub-tables in order.

    Top-level values must be tables or arrays of tables (as in a recipe).
    """
    out: list[str] = []

    def table(name: str, body: dict[str, Any], header: str) -> None:
        out.append(header)
        for key, value in body.items():
            if not isinstance(value, dict) and not _is_table_list(value):
                out.append(f"{key} = {toml_value(value)}")
        out.append("")
        for key, value in body.items():
            if isinstance(value, dict):
                table(f"{name}.{key}", value, f"[{name}.{key}]")
            elif _is_table_list(value):
                for item in value:
                    table(f"{name}.{key}", item, f"[[{name}.{key}]]")

    for name, body in doc.items():
        if _is_table_list(body):
            for item in body:
                table(name, item, f"[[{name}]]")
        elif isinstance(body, dict):
            table(name, body, f"[{name}]")
        else:
            raise TypeError(f"top-level TOML value {name!r} must be a table or an array of tables")
    return "\n".join(out).rstrip() + "\n"
