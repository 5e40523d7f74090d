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


OLD_REWARD_DEFAULTS: dict[str, float] = {
    "position_progress": 10.0, "orientation_progress": 2.0, "self_collision": 1.0, "obstacle_collision": 1.0,
    "tool_collision": 1.0, "workspace_violation": 0.5, "joint_limit": 0.5, "ik_failure": 0.1, "success_bonus": 10.0,
    "fine_shaping": 0.1, "fine_progress": 0.0, "fine_distance_m": 0.02, "fine_angle_deg": 5.0, "proximity": 0.0,
    "proximity_distance_m": 0.05, "step_cost": 0.01,
}
"""The old [reward] table's keys and defaults: a weight of 0 was a term switched off."""

OLD_OBSERVATION_FLAGS = {"observe_probes": "direction_probes", "observe_action_probes": "action_probes",
                         "observe_stall": "steps_without_progress"}
"""Old [env] switches → the observation term each added."""

OLD_ENV_TERM_KEYS = ("obs_fine_distance_m", "obs_fine_angle_deg", "obstacle_observations", "terminate_on",
                     "action_base", "residual_gain", "residual_fade_steps", *OLD_OBSERVATION_FLAGS)


def _old_reward_values(rewards: dict[str, Any]) -> dict[str, Any]:
    """A [rewards] term table as the old [reward] table's flat keys (absent terms: weight 0)."""
    flat = {key: (0.0 if key in REWARD_WEIGHTS else value) for key, value in OLD_REWARD_DEFAULTS.items()}
    for name, params in rewards.items():
        if isinstance(params, dict):
            flat[name] = params.get("weight", 0.0)
            if name in ("fine_shaping", "fine_progress"):
                flat["fine_distance_m"] = params.get("distance_m", flat["fine_distance_m"])
                flat["fine_angle_deg"] = params.get("angle_deg", flat["fine_angle_deg"])
            if name == "proximity":
                flat["proximity_distance_m"] = params.get("distance_m", flat["proximity_distance_m"])
    return flat


REWARD_WEIGHTS = ("position_progress", "orientation_progress", "self_collision", "obstacle_collision",
                  "tool_collision", "workspace_violation", "joint_limit", "ik_failure", "success_bonus",
                  "fine_shaping", "fine_progress", "proximity", "step_cost")
"""The weights among OLD_REWARD_DEFAULTS (the rest are term parameters)."""


def _translate_terms(raw: dict[str, Any], notices: list[str], problems: list[Problem]) -> None:
    """[reward] and the old [env] term keys → [rewards], [observations], [terminations], [actions],
    applied over the tables already there (or the defaults)."""
    from tscli.recipe.layout import default_term_tables

    env = raw.get("env") if isinstance(raw.get("env"), dict) else {}
    old_reward = raw.get("reward")
    if isinstance(old_reward, dict):
        raw.pop("reward")
        base = raw.get("rewards") if isinstance(raw.get("rewards"), dict) else None
        flat = _old_reward_values(base) if base is not None else dict(OLD_REWARD_DEFAULTS)
        flat.update(old_reward)
        rewards: dict[str, Any] = {}
        for name in REWARD_WEIGHTS:
            weight = flat.get(name, 0.0)
            if isinstance(weight, (int, float)) and weight == 0:
                continue
            rewards[name] = {"weight": weight}
            if name in ("fine_shaping", "fine_progress"):
                rewards[name].update(distance_m=flat["fine_distance_m"], angle_deg=flat["fine_angle_deg"])
            if name == "proximity":
                rewards[name]["distance_m"] = flat["proximity_distance_m"]
        unknown = [k for k in old_reward if k not in OLD_REWARD_DEFAULTS]
        for key in unknown:
            problems.append(Problem(f"reward.{key}", "unknown key of the old [reward] table",
                                    "write the reward terms as [rewards.<name>] tables with a weight"))
        raw["rewards"] = rewards
        notices.append("[reward] → [rewards.<term>] (a weight of 0: the term left out)")
    if not any(key in env for key in OLD_ENV_TERM_KEYS):
        return
    observations = raw.get("observations") if isinstance(raw.get("observations"), dict) else None
    observations = dict(observations) if observations is not None else default_term_tables("observations")
    for flag, term in OLD_OBSERVATION_FLAGS.items():
        if flag in env:
            if env.pop(flag) is True:
                observations.setdefault(term, {})
            else:
                observations.pop(term, None)
            notices.append(f"env.{flag} → observations.{term}")
    if "obstacle_observations" in env:
        count = env.pop("obstacle_observations")
        if count == 0:
            observations.pop("nearest_obstacles", None)
        else:
            observations["nearest_obstacles"] = {"count": count}
        notices.append("env.obstacle_observations → observations.nearest_obstacles.count")
    for old, (term, key) in {"obs_fine_distance_m": ("target_position_fine", "scale_m"),
                             "obs_fine_angle_deg": ("target_rotation_fine", "scale_deg")}.items():
        if old in env:
            value = env.pop(old)
            if term in observations:
                observations[term] = {**observations[term], key: value}
            notices.append(f"env.{old} → observations.{term}.{key}")
    raw["observations"] = {name: observations[name] for name in _ordered(observations)}
    if "terminate_on" in env:
        kinds = env.pop("terminate_on")
        raw["terminations"] = {kind: {} for kind in kinds} if isinstance(kinds, list) else kinds
        notices.append("env.terminate_on → [terminations.<event>]")
    if any(key in env for key in ("action_base", "residual_gain", "residual_fade_steps")):
        base = env.pop("action_base", None)
        gain, fade = env.pop("residual_gain", None), env.pop("residual_fade_steps", None)
        current = raw.get("actions") if isinstance(raw.get("actions"), dict) else {"task_space_delta": {}}
        if base == "joint_path" or (base is None and "joint_path_residual" in current):
            params = dict(current.get("joint_path_residual", {}))
            if gain is not None:
                params["gain"] = gain
            if fade is not None:
                params["fade_steps"] = fade
            raw["actions"] = {"joint_path_residual": params}
        elif base in (None, "none"):
            raw["actions"] = {"task_space_delta": {}}
        else:
            problems.append(Problem("env.action_base", f"= {toml_value(base)}: this action base was removed",
                                    "use [actions.task_space_delta] or [actions.joint_path_residual]"))
        notices.append("env.action_base, env.residual_* → [actions.<term>]")


def _ordered(observations: dict[str, Any]) -> list[str]:
    from tscli.recipe.layout import term_registry

    order = list(term_registry("observations"))
    return sorted(observations, key=lambda name: order.index(name) if name in order else len(order))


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
    _translate_terms(raw, notices, problems)
    return raw, notices, problems
