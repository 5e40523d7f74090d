"""Observation terms: robot-agnostic features, no joint angles (docs/environment.md lists each).

Each term is a small pure function of the env's `ObservationInputs` returning (B, width);
`OBSERVATION_TERMS` fixes their order in the policy input. Lengths are divided by the robot's
reach so one policy serves a 0.55 m and a 1.25 m arm; "fine" features, tanh(error / scale),
resolve the last millimetres and degrees that reach-scaled features squash.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

from tscli.collision.obstacles import Obstacles
from tscli.env.actions import error_in_action_units
from tscli.env.config import EVENT_KINDS, EnvConfig
from tscli.kinematics.rotations import pose_error


@dataclass
class ObservationInputs:
    """What the observation terms read, per env.

    Attributes:
        tool: (B, 4, 4) tool pose. target: (B, 4, 4) target pose. commanded: (B, 4, 4) the
        last commanded pose. reach: (B,) m. workspace_lo, workspace_hi: (B, 3) m.
        obstacles: the env obstacles (K slots). previous_action: (B, 6). events: (B, 6) float,
        the last step's feasibility events (EVENT_KINDS order). clearances: (B, 3) m, the
        last step's min obstacle, tool and self distances. obstacle_clearance: (B, K) m, the
        last step's distance from the whole body to each obstacle slot. probes: (B, 12) direction
        probe features, or (B, 0) when off. action_probes: (B, 4) action probe features, or
        (B, 0) when off. max_translation: (B,) m;
        max_rotation: rad, the current phase's action scale. time_left: (B,) in [0, 1].
        steps_without_progress: (B,) steps since the episode's best distance or angle last improved.
    """

    tool: torch.Tensor
    target: torch.Tensor
    commanded: torch.Tensor
    reach: torch.Tensor
    workspace_lo: torch.Tensor
    workspace_hi: torch.Tensor
    obstacles: Obstacles
    previous_action: torch.Tensor
    events: torch.Tensor
    clearances: torch.Tensor
    obstacle_clearance: torch.Tensor
    probes: torch.Tensor
    action_probes: torch.Tensor
    max_translation: torch.Tensor
    max_rotation: float
    time_left: torch.Tensor
    steps_without_progress: torch.Tensor


def _six_d(R: torch.Tensor) -> torch.Tensor:
    """Continuous 6-D rotation representation: the first two columns (B, 6)."""
    return torch.cat([R[:, :, 0], R[:, :, 1]], dim=-1)


def target_position(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Target minus tool position in the base frame / reach (3)."""
    return (x.target[:, :3, 3] - x.tool[:, :3, 3]) / x.reach[:, None]


def target_position_fine(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """tanh((target − tool position) / obs_fine_distance_m) (3)."""
    return torch.tanh((x.target[:, :3, 3] - x.tool[:, :3, 3]) / cfg.obs_fine_distance_m)


def target_in_action_units(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """The pose error in units of the current phase's action scale, clipped to [−1, 1] (6):
    the action that would close the gap in one step if the IK followed exactly."""
    e, _, _ = pose_error(x.tool, x.target)
    return error_in_action_units(e, x.max_translation, x.max_rotation)


def target_orientation(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """6-D representation of R_target · R_toolᵀ (identity = 1 0 0 0 1 0) (6)."""
    return _six_d(x.target[:, :3, :3] @ x.tool[:, :3, :3].transpose(1, 2))


def target_rotation_fine(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """tanh(log(R_target · R_toolᵀ) / obs_fine_angle) (3), base frame."""
    e, _, _ = pose_error(x.tool, x.target)
    return torch.tanh(e[:, 3:] / math.radians(cfg.obs_fine_angle_deg))


def tool_in_workspace(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Tool position mapped to [−1, 1] across the workspace box (3)."""
    centre = (x.workspace_lo + x.workspace_hi) / 2
    half = (x.workspace_hi - x.workspace_lo) / 2
    return (x.tool[:, :3, 3] - centre) / half


def tool_orientation(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """6-D representation of the tool orientation in the base frame (6)."""
    return _six_d(x.tool[:, :3, :3])


def workspace_bounds(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Distance to each of the 6 workspace faces / reach, clipped to [0, 1] (6)."""
    p = x.tool[:, :3, 3]
    d = torch.cat([p - x.workspace_lo, x.workspace_hi - p], dim=-1) / x.reach[:, None]
    return d.clamp(0.0, 1.0)


OBSTACLE_FEATURES = 11
"""Features per obstacle slot in `nearest_obstacles`."""


def _nearest_slots(x: ObservationInputs, cfg: EnvConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Slot order (B, K') of the K' = min(K, slots) obstacles nearest to the tool, their valid flags."""
    rel = x.obstacles.pose[:, :, :3, 3] - x.tool[:, None, :3, 3]
    dist = torch.where(x.obstacles.valid, rel.norm(dim=-1), torch.full_like(rel[..., 0], float("inf")))
    order = dist.argsort(dim=1)[:, : cfg.obstacle_observations]
    return order, torch.gather(x.obstacles.valid, 1, order)


def _take(t: torch.Tensor, order: torch.Tensor) -> torch.Tensor:
    """Rows of t (B, K, ...) in `order` (B, K')."""
    B = order.shape[0]
    return torch.gather(t, 1, order.view(B, -1, *([1] * (t.dim() - 2))).expand(-1, -1, *t.shape[2:]))


def _pad_slots(feats: torch.Tensor, K: int) -> torch.Tensor:
    """(B, K', F) → (B, K·F), zero slots appended when the scene has fewer than K slots."""
    B, k, F = feats.shape
    if k < K:
        feats = torch.cat([feats, feats.new_zeros(B, K - k, F)], dim=1)
    return feats.reshape(B, K * F)


def nearest_obstacles(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """K nearest obstacles to the tool, padded: rel. centre / reach (3), size / reach (3),
    kind one-hot (3), present flag (1), body clearance / reach clipped to [−1, 1] (1) → (11 K)."""
    K = cfg.obstacle_observations
    obs = x.obstacles
    B = x.tool.shape[0]
    if K == 0:
        return x.tool.new_zeros(B, 0)
    if obs.count == 0:
        return x.tool.new_zeros(B, OBSTACLE_FEATURES * K)
    order, valid = _nearest_slots(x, cfg)
    valid = valid.float()
    rel = (obs.pose[:, :, :3, 3] - x.tool[:, None, :3, 3]) / x.reach[:, None, None]
    kinds = torch.nn.functional.one_hot(_take(obs.kind, order), 3).float()
    clearance = (_take(x.obstacle_clearance, order) / x.reach[:, None]).clamp(-1.0, 1.0)
    feats = torch.cat([_take(rel, order), _take(obs.size, order) / x.reach[:, None, None], kinds, valid[..., None],
                       clearance[..., None]], dim=-1)
    return _pad_slots(feats * valid[..., None], K)


def direction_probes(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Whether a step along ±x, ±y, ±z (base frame) would be blocked (6), and tanh(clearance of
    that probe pose / 5 cm) (6) (`tscli.env.probes`); width 0 unless `env.observe_probes`."""
    return x.probes


def action_probes(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Whether repeating the last step, and whether the step straight at the target (clipped to
    the phase's scale), would be blocked (2), and tanh(clearance there / 5 cm) (2)
    (`tscli.env.probes`); width 0 unless `env.observe_action_probes`."""
    return x.action_probes


def clearances(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Last step's min obstacle, tool and self distances / reach, clipped to [−1, 1] (3)."""
    return (x.clearances / x.reach[:, None]).clamp(-1.0, 1.0)


def previous_action(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """The action of the last step (6)."""
    return x.previous_action


def ik_tracking_error(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Commanded minus achieved pose of the last step, / the phase's action scale (6)."""
    e, _, _ = pose_error(x.tool, x.commanded)
    return error_in_action_units(e, x.max_translation, x.max_rotation)


def last_events(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Feasibility events of the last step, 0/1 in EVENT_KINDS order (6)."""
    return x.events


def action_scale(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """The phase's max translation / reach and max rotation / π (2)."""
    return torch.stack([x.max_translation / x.reach, torch.full_like(x.reach, x.max_rotation / math.pi)], dim=-1)


def robot_scale(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """The robot's reach in metres (1): the only robot-specific number the policy sees."""
    return x.reach[:, None]


STALL_STEPS = 20
"""`steps_without_progress` saturates at this many steps."""


def steps_without_progress(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Steps since the tool last came closer to the target than ever before in the episode (by
    1 mm or 0.5°), min(steps, 20) / 20 (1); width 0 unless `env.observe_stall`."""
    if not cfg.observe_stall:
        return x.tool.new_zeros(x.tool.shape[0], 0)
    return (x.steps_without_progress.float().clamp(max=STALL_STEPS) / STALL_STEPS)[:, None]


def time_left(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """Fraction of the episode still left (1)."""
    return x.time_left[:, None]


OBSERVATION_TERMS: dict[str, Callable[[ObservationInputs, EnvConfig], torch.Tensor]] = {
    "target_position": target_position,
    "target_position_fine": target_position_fine,
    "target_in_action_units": target_in_action_units,
    "target_orientation": target_orientation,
    "target_rotation_fine": target_rotation_fine,
    "tool_in_workspace": tool_in_workspace,
    "tool_orientation": tool_orientation,
    "workspace_bounds": workspace_bounds,
    "nearest_obstacles": nearest_obstacles,
    "direction_probes": direction_probes,
    "action_probes": action_probes,
    "clearances": clearances,
    "previous_action": previous_action,
    "ik_tracking_error": ik_tracking_error,
    "last_events": last_events,
    "action_scale": action_scale,
    "robot_scale": robot_scale,
    "time_left": time_left,
    "steps_without_progress": steps_without_progress,
}
"""Term name → function, in the order of the observation vector."""



def compute_observations(x: ObservationInputs, cfg: EnvConfig) -> torch.Tensor:
    """The policy observation (B, D): every term of OBSERVATION_TERMS, concatenated."""
    return torch.cat([fn(x, cfg) for fn in OBSERVATION_TERMS.values()], dim=-1)
