"""Reward terms (paper Fig. 4c), each a small pure function with its weight in `RewardConfig`.

The reward of a step is Σ weight_k · term_k(step); penalties are terms with negative sign so
that every weight in a recipe is a positive number. Each weighted term is also logged on its
own (`Episode_Reward/<name>` in TensorBoard).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

from tscli.env.config import EVENT_KINDS, RewardConfig


@dataclass
class StepOutcome:
    """What one step did, per env (all (B,)).

    Attributes:
        distance_before, distance: tool-to-target distance before and after the step (m).
        angle_before, angle: orientation error before and after (rad).
        reach: the env robot's reach (m), to make position progress robot-independent.
        events: event kind → bool, the step's feasibility events (see config.EVENT_KINDS).
        success: reached the target within the tolerances this step.
        clearance: distance from the body (links and tool) to the nearest obstacle (m), +inf if none.
    """

    distance_before: torch.Tensor
    distance: torch.Tensor
    angle_before: torch.Tensor
    angle: torch.Tensor
    reach: torch.Tensor
    events: dict[str, torch.Tensor]
    success: torch.Tensor
    clearance: torch.Tensor | None = None


def position_progress(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
    """Distance gained this step, in units of the robot's reach."""
    return (s.distance_before - s.distance) / s.reach


def orientation_progress(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
    """Orientation error removed this step (rad)."""
    return s.angle_before - s.angle


def success_bonus(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
    """1 on the step that reaches the target."""
    return s.success.float()


def _fine_potential(distance: torch.Tensor, angle: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    return torch.exp(-distance / cfg.fine_distance_m - angle / math.radians(cfg.fine_angle_deg))


def fine_shaping(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
    """Dense reward that peaks at the target pose: exp(−d/d0 − θ/θ0).

    Paid every step, so a policy can earn it by parking just outside the tolerances until the
    time-out instead of finishing (measured: the best policy of 2026-12-13 did exactly that in
    most of its time-outs); `fine_progress` is the potential-based form without that optimum."""
    return _fine_potential(s.distance, s.angle, cfg)


def fine_progress(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
    """Change of the fine potential exp(−d/d0 − θ/θ0) this step (potential-based shaping: its sum
    over an episode is φ(end) − φ(start) ≤ 1, whatever the path, so hovering earns nothing)."""
    return _fine_potential(s.distance, s.angle, cfg) - _fine_potential(s.distance_before, s.angle_before, cfg)


def proximity(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
    """−(1 − clearance / proximity_distance_m) while an obstacle is closer than that (0 otherwise):
    warns before a collision, which the collision penalty alone only punishes after."""
    if s.clearance is None or cfg.proximity_distance_m <= 0:
        return torch.zeros_like(s.distance)
    return -(1.0 - s.clearance / cfg.proximity_distance_m).clamp(0.0, 1.0)


def step_cost(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
    """−1 every step (shorter episodes are better)."""
    return -torch.ones_like(s.distance)


def _event_penalty(kind: str) -> Callable[[StepOutcome, RewardConfig], torch.Tensor]:
    def penalty(s: StepOutcome, cfg: RewardConfig) -> torch.Tensor:
        return -s.events[kind].float()

    penalty.__name__ = kind
    penalty.__doc__ = f"−1 on a step with a {kind.replace('_', ' ')} event."
    return penalty


REWARD_TERMS: dict[str, Callable[[StepOutcome, RewardConfig], torch.Tensor]] = {
    "position_progress": position_progress,
    "orientation_progress": orientation_progress,
    **{kind: _event_penalty(kind) for kind in EVENT_KINDS},
    "success_bonus": success_bonus,
    "fine_shaping": fine_shaping,
    "fine_progress": fine_progress,
    "proximity": proximity,
    "step_cost": step_cost,
}
"""Term name → function; the name is also the RewardConfig field holding its weight."""


def compute_reward(s: StepOutcome, cfg: RewardConfig) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Total reward (B,) and each weighted term (B,) by name."""
    terms = {name: getattr(cfg, name) * fn(s, cfg) for name, fn in REWARD_TERMS.items()}
    total = torch.stack(list(terms.values())).sum(dim=0)
    return total, terms
