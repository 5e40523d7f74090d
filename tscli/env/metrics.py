"""Per-robot episode metrics: what `extras["log"]`, metrics.jsonl and eval report.

Rates are per episode: `collision_rate` is the fraction of finished episodes in which any
robot link or the tool touched an obstacle or the robot itself at least once; the other
`*_rate` figures likewise for their own event. Distances and angles are the final tool error of
each finished episode.
"""

from __future__ import annotations

import math

import torch

from tscli.env.events import EVENT_KINDS

EPISODE_FIELDS = ("success", "final_distance_m", "final_angle_deg", "length", "return",
                  "collision", "self_collision", "obstacle_collision", "tool_collision",
                  "ik_failure", "workspace_violation", "joint_limit", "path_length_m", "cycle_time_s",
                  "joint_path_blocked", "safety_filter", "stall_handover")
"""Per-episode values recorded when an episode ends (`joint_path_blocked` is 0 unless
`env.scene_diagnostics`; `safety_filter` is 1 if the runtime's safety filter replaced a step;
`stall_handover` is 1 if the runtime's stall handover gave the episode to the base step)."""


def episode_record(success, distance, angle, length, ret, events_seen, path_length, cycle_time,
                   joint_path_blocked=None, flags: dict[str, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """The EPISODE_FIELDS of the finished episodes, each (E,) float.

    Args:
        events_seen: (E, 6) bool, whether each EVENT_KINDS event happened during the episode.
        path_length: (E,) tool path length (m).
        cycle_time: (E,) estimated motion time (s): per step, the largest |Δq_j| / v_j (joints
            moving synchronously, the slowest at its velocity limit), summed over the episode.
        joint_path_blocked: (E,) bool, the scene's straight joint path was blocked (None: zeros).
        flags: per-episode flags (E,) bool of the runtime layers by field name (`safety_filter`:
            the filter replaced at least one step; `stall_handover`: the base step took over from a
            stalled policy); a field without a flag is 0.
    """
    seen = {kind: events_seen[:, i].float() for i, kind in enumerate(EVENT_KINDS)}
    collision = (events_seen[:, :3].any(dim=1)).float()
    return {
        "success": success.float(), "final_distance_m": distance, "final_angle_deg": angle * (180 / math.pi),
        "length": length.float(), "return": ret, "collision": collision, **seen, "path_length_m": path_length,
        "cycle_time_s": cycle_time,
        "joint_path_blocked": (torch.zeros_like(path_length) if joint_path_blocked is None
                               else joint_path_blocked.float()),
        **{name: (flags[name].float() if flags and name in flags else torch.zeros_like(path_length))
           for name in ("safety_filter", "stall_handover")},
    }


class EpisodeMetrics:
    """Accumulates finished episodes per robot until `drain()` is called.

    Attributes:
        robot_ids: robots of the env, in slice order.
        episodes: robot id → list of per-episode records (dict of (E,) tensors).
    """

    def __init__(self, robot_ids: list[str]):
        self.robot_ids = list(robot_ids)
        self.episodes: dict[str, list[dict[str, torch.Tensor]]] = {r: [] for r in self.robot_ids}

    def add(self, robot_id: str, record: dict[str, torch.Tensor]) -> None:
        if record["success"].numel():
            self.episodes[robot_id].append({k: v.detach().cpu() for k, v in record.items()})

    def episodes_of(self, robot_id: str) -> dict[str, torch.Tensor]:
        """All recorded episodes of a robot since the last drain, fields concatenated."""
        parts = self.episodes[robot_id]
        if not parts:
            return {k: torch.zeros(0) for k in EPISODE_FIELDS}
        return {k: torch.cat([p[k] for p in parts]) for k in parts[0]}

    def summary(self) -> dict[str, dict[str, float]]:
        """Robot id → means of the episodes recorded (only robots with episodes)."""
        out = {}
        for robot_id in self.robot_ids:
            ep = self.episodes_of(robot_id)
            n = ep["success"].numel()
            if n == 0:
                continue
            out[robot_id] = {
                "episodes": n,
                "success_rate": float(ep["success"].mean()),
                "final_distance_m": float(ep["final_distance_m"].mean()),
                "final_angle_deg": float(ep["final_angle_deg"].mean()),
                "episode_length": float(ep["length"].mean()),
                "return": float(ep["return"].mean()),
                "collision_rate": float(ep["collision"].mean()),
                "self_collision_rate": float(ep["self_collision"].mean()),
                "obstacle_collision_rate": float(ep["obstacle_collision"].mean()),
                "tool_collision_rate": float(ep["tool_collision"].mean()),
                "ik_failure_rate": float(ep["ik_failure"].mean()),
                "workspace_violation_rate": float(ep["workspace_violation"].mean()),
                "joint_limit_rate": float(ep["joint_limit"].mean()),
            }
        return out

    def drain(self) -> dict[str, dict[str, float]]:
        """`summary()`, then forget the recorded episodes."""
        out = self.summary()
        self.episodes = {r: [] for r in self.robot_ids}
        return out
