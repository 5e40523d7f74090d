"""Evaluation metrics of one robot, computed from a log of finished episodes (pure functions).

An episode log is a mapping field → (N,) array with the fields of
`tscli.env.metrics.EPISODE_FIELDS` (success, final_distance_m, final_angle_deg, length,
collision, self_collision, ..., path_length_m, cycle_time_s), one entry per episode. Flags are
0/1 per episode: whether the event happened at least once during it. The definitions are
documented in docs/eval-and-report.md; keep the two in step.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

Z_95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""

RATE_FIELDS = {
    "collision_rate": "collision",
    "self_collision_rate": "self_collision",
    "obstacle_collision_rate": "obstacle_collision",
    "tool_collision_rate": "tool_collision",
    "ik_failure_rate": "ik_failure",
    "workspace_violation_rate": "workspace_violation",
    "joint_limit_rate": "joint_limit",
}
"""Metric name → episode-log flag whose mean it is (fraction of episodes with the event)."""

TERMINATING_FLAGS = ("self_collision", "obstacle_collision", "tool_collision", "workspace_violation",
                     "joint_limit", "ik_failure")
"""Event flags that can end an episode (when listed in the recipe's [terminations])."""


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval (lo, hi) of a binomial proportion successes / n.

    centre = (p + z²/2n) / (1 + z²/n), half-width = z / (1 + z²/n) · sqrt(p(1−p)/n + z²/4n²).
    Returns (nan, nan) for n = 0.
    """
    if n <= 0:
        return (math.nan, math.nan)
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, {n}], got {successes}")
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def summary_stats(values: Sequence[float] | np.ndarray) -> dict[str, float]:
    """mean, median and p95 (linear interpolation between order statistics, numpy's default) of values (N,).

    p95 of sorted x_0..x_{N−1} is x_k + f (x_{k+1} − x_k) with k + f = 0.95 (N − 1). NaN for N = 0.
    """
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        return {"mean": math.nan, "median": math.nan, "p95": math.nan}
    return {"mean": float(x.mean()), "median": float(np.median(x)), "p95": float(np.percentile(x, 95.0))}


def _mean(x: np.ndarray) -> float:
    return float(x.mean()) if x.size else math.nan


def time_out_flags(log: Mapping[str, np.ndarray], terminate_on: Sequence[str]) -> np.ndarray:
    """(N,) bool: episodes that ended by time-out — neither success nor any event in `terminate_on`.

    The env ends an episode on the first step with success or a terminating event, so an
    episode that saw none of them ran to the time limit.
    """
    success = np.asarray(log["success"]) > 0.5
    ended = success.copy()
    for kind in terminate_on:
        ended |= np.asarray(log[kind]) > 0.5
    return ~ended


def robot_metrics(log: Mapping[str, np.ndarray], pos_tolerance_m: float, angle_tolerance_deg: float,
                  terminate_on: Sequence[str] = ()) -> dict:
    """All evaluation figures of one robot from its episode log (fields → (N,) arrays).

    Returns a JSON-ready dict: episodes, successes, success_rate, success_ci95 [lo, hi],
    final_distance_m / final_angle_deg / episode_length / path_length_m ({mean, median, p95}),
    episode_length_mean, the `RATE_FIELDS` rates, time_out_rate, path_length_mean_m,
    cycle_time_s ({mean_success, mean_all, median_success}), the tolerances, and — when the
    log has `joint_path_blocked` (eval runs with env.scene_diagnostics) — `scenes`: the share of
    scenes whose straight joint path is blocked and success/collision rates split by it.
    """
    success = np.asarray(log["success"], dtype=np.float64) > 0.5
    n = int(success.size)
    k = int(success.sum())
    lo, hi = wilson_interval(k, n)
    length = np.asarray(log["length"], dtype=np.float64)
    path = np.asarray(log["path_length_m"], dtype=np.float64)
    cycle = np.asarray(log["cycle_time_s"], dtype=np.float64)
    out = {
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else math.nan,
        "success_ci95": [lo, hi],
        "final_distance_m": summary_stats(log["final_distance_m"]),
        "final_angle_deg": summary_stats(log["final_angle_deg"]),
        "episode_length": summary_stats(length),
        "episode_length_mean": _mean(length),
    }
    for name, flag in RATE_FIELDS.items():
        out[name] = _mean(np.asarray(log[flag], dtype=np.float64))
    out["time_out_rate"] = _mean(time_out_flags(log, terminate_on).astype(np.float64)) if n else math.nan
    if "safety_filter" in log:  # fraction of episodes in which eval.safety_filter replaced a step
        out["safety_filter_rate"] = _mean(np.asarray(log["safety_filter"], dtype=np.float64))
    if "stall_handover" in log:  # fraction of episodes that eval.stall_handover handed to the base step
        out["stall_handover_rate"] = _mean(np.asarray(log["stall_handover"], dtype=np.float64))
    out["path_length_m"] = summary_stats(path)
    out["path_length_mean_m"] = _mean(path)
    out["cycle_time_s"] = {"mean_success": _mean(cycle[success]), "median_success":
                           float(np.median(cycle[success])) if k else math.nan, "mean_all": _mean(cycle)}
    out["pos_tolerance_m"] = float(pos_tolerance_m)
    out["angle_tolerance_deg"] = float(angle_tolerance_deg)
    if "joint_path_blocked" in log:
        out["scenes"] = scene_split(log)
    return out


def scene_split(log: Mapping[str, np.ndarray]) -> dict:
    """Share of scenes whose straight joint path is blocked, and success / collision rates of
    the episodes on free and on blocked scenes (NaN where there are none)."""
    blocked = np.asarray(log["joint_path_blocked"], dtype=np.float64) > 0.5
    success = np.asarray(log["success"], dtype=np.float64)
    collision = np.asarray(log["collision"], dtype=np.float64)
    return {
        "joint_path_blocked_rate": _mean(blocked.astype(np.float64)),
        "success_rate_free_path": _mean(success[~blocked]), "success_rate_blocked_path": _mean(success[blocked]),
        "collision_rate_free_path": _mean(collision[~blocked]),
        "collision_rate_blocked_path": _mean(collision[blocked]),
    }
