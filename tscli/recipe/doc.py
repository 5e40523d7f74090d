"""Key tables of `docs/recipes.md`, generated from the dataclasses (key, type, unit, default, meaning).

    python -m tscli.recipe.doc            # print every table's markdown, to paste into the doc

The test suite checks that every key's row in docs/recipes.md starts with the key, type and
default printed here, so the committed doc cannot drift from the code.
"""

from __future__ import annotations

import dataclasses
import inspect
import re

from tscli.recipe.layout import KeySpec, all_keys, table_names
from tscli.toml_reader import type_name
from tscli.recipe.toml_text import toml_value

_UNITS = {
    "env.workspace.half_extent_xy": "× reach",
    "env.workspace.z_max": "× reach",
    "env.targets.min_distance": "× reach",
    "env.obstacles.size_min_m": "m (× reach if scale_by_reach)",
    "env.obstacles.size_max_m": "m (× reach if scale_by_reach)",
    "env.episode_length": "steps",
    "phases[].until_step": "env steps",
    "ppo.num_steps_per_env": "steps",
    "ppo.save_interval": "iterations",
    "run.log_interval": "iterations",
    "env.sim2real.action_delay_steps": "steps",
    "reward.orientation_progress": "per rad",
    "reward.position_progress": "per reach",
}
_SUFFIX_UNITS = (("_m", "m"), ("_deg", "deg"), ("_s", "s"))


def unit(spec: KeySpec) -> str:
    """The key's unit: from the table above, else from its name's suffix, else "–"."""
    if spec.path in _UNITS:
        return _UNITS[spec.path]
    for suffix, name in _SUFFIX_UNITS:
        if spec.name.endswith(suffix):
            return name
    return "–"


def attribute_docs(cls: type) -> dict[str, str]:
    """Field name → its text in the class docstring's "Attributes:" section (joined lines)."""
    doc = inspect.getdoc(cls) or ""
    if "Attributes:" not in doc:
        return {}
    out: dict[str, str] = {}
    current: list[str] = []
    for line in doc.split("Attributes:", 1)[1].splitlines():
        match = re.match(r"^    ([a-z_0-9]+(?:, [a-z_0-9]+)*): (.*)$", line)
        if match:
            current = [match.group(2).strip()]
            for name in match.group(1).split(", "):
                out[name] = current  # type: ignore[assignment]
        elif line.startswith("        ") and current:
            current.append(line.strip())
        elif line.strip():
            current = []
    return {name: " ".join(parts) for name, parts in out.items()}  # type: ignore[arg-type]


def row_prefix(spec: KeySpec) -> str:
    """The start of a key's row: `| key | type | unit | default |`."""
    default = "required" if spec.default is dataclasses.MISSING else f"`{toml_value(spec.default)}`"
    return f"| `{spec.name}` | {type_name(spec.hint)} | {unit(spec)} | {default} |"


def markdown_table(table: str) -> str:
    """The markdown key table of one recipe table, meanings from the docstrings."""
    specs = [s for s in all_keys() if s.table == table]
    docs = attribute_docs(specs[0].owner) if specs else {}
    lines = ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
    for spec in specs:
        meaning = docs.get(spec.name, "").replace("|", "\\|")
        lines.append(f"{row_prefix(spec)} {meaning} |")
    return "\n".join(lines)


def main() -> None:
    for table in table_names():
        header = "[[phases]]" if table == "phases" else f"[{table}]"
        print(f"### `{header}`\n\n{markdown_table(table)}\n")


if __name__ == "__main__":
    main()
