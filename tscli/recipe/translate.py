"""Recipes written by older versions of taskspace (run folders' resolved recipe.toml): keys that
moved or were removed, translated to today's layout before the recipe is read.

Each translation is reported in one notice line; a value that today's code cannot express is a
problem (one line, with the fix), never silently dropped.
"""

from __future__ import annotations

import copy
from typing import Any

from tscli.recipe.problem import Problem
from tscli.recipe.toml_text import toml_value

REMOVED_KEYS: dict[str, Any] = {
    "env.action_curve": "linear",
    "env.action_probe_lookaheads": [1.0],
    "env.action_probe_toward": "clipped",
    "env.observe_limit_margins": False,
    "env.observe_body_points": False,
    "reward.axis_proximity": 0.0,
    "reward.axis_distance_m": 0.15,
}
"""Removed keys → the one value the code still implements (any other value is refused;
docs/results/README.md has what was measured)."""

LAYER_MODES = {"off": False, "eval": True}
"""Old "off"/"eval"/"always" modes of the runtime layers → `[eval]` on/off ("always", the layer in
training too, was measured and dropped)."""

MOVED_TO_EVAL: dict[str, str] = {
    "env.safety_filter": "safety_filter",
    "env.stall_handover": "stall_handover",
    "env.stall_handover_steps": "stall_handover_steps",
    "env.stall_handover_branches": "stall_handover_branches",
}
"""[env] keys of the runtime layers → their key in the [eval] table."""


def translate(raw: dict[str, Any]) -> tuple[dict[str, Any], list[str], list[Problem]]:
    """Today's layout of a parsed recipe: (translated copy, notice paths, problems)."""
    raw = copy.deepcopy(raw)
    notices: list[str] = []
    problems: list[Problem] = []
    for path, kept in REMOVED_KEYS.items():
        table, key = path.split(".")
        section = raw.get(table)
        if not isinstance(section, dict) or key not in section:
            continue
        value = section.pop(key)
        if value == kept:
            notices.append(path)
        else:
            problems.append(Problem(path, f"= {toml_value(value)}: this option was removed (only {toml_value(kept)} "
                                    "remains, what the code does now)",
                                    "remove the key (docs/results/README.md has what was measured)"))
    env = raw.get("env")
    for path, key in MOVED_TO_EVAL.items():
        old = path.split(".")[1]
        if not isinstance(env, dict) or old not in env:
            continue
        value = env.pop(old)
        if key in ("safety_filter", "stall_handover") and isinstance(value, str):
            if value not in LAYER_MODES:
                problems.append(Problem(path, f"= {toml_value(value)}: the layer now runs in eval and render only",
                                        f"write [eval] {key} = true (or false), and remove {path}"))
                continue
            value = LAYER_MODES[value]
        target = raw.setdefault("eval", {})
        if isinstance(target, dict) and key not in target:
            target[key] = value
        notices.append(f"{path} → eval.{key}")
    return raw, notices, problems
