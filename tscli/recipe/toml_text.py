"""A small TOML writer for recipes (tables, arrays of tables; values by `toml_value`); `tomllib` reads it back."""

from __future__ import annotations

from typing import Any

from tscli.toml_reader import toml_value

__all__ = ["dumps", "toml_value"]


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
