"""Reward terms (paper Fig. 4c): each a small function `term(step, params)` with its weight and
parameters in the recipe's `[rewards.<name>]` table.

The reward of a step is Σ weight_k · term_k(step) over the terms the recipe lists (a term not
listed is not computed), in the order of `REWARD_TERMS`; penalties are terms with negative sign
so that every weight is a positive number. Each weighted term is also logged on its own
(`/reward/<name>` in TensorBoard). `register_reward_term` adds one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import torch

from tscli.env.events import EVENT_KINDS
from tscli.env.terms import FineWeight, ProximityWeight, Weight

if TYPE_CHECKING:
    from tscli.env.state import EnvState


@dataclass
class StepOutcome:
    """What one step did, per env (all (B,)).

    Attributes:
        distance_before, distance: tool-to-target distance before and after the step (m).
        angle_before, angle: orientation error before and after (rad).
        reach: the env robot's reach (m), to make position progress robot-independent.
        events: event kind → bool, the step's feasibility events (see events.EVENT_KINDS).
        success: reached the target within the tolerances this step.
        clearance: distance from the body (links and tool) to the nearest obstacle (m), +inf if none.
        env: the env after the step, for terms that need more of its state (None in unit tests).
    """

    distance_before: torch.Tensor
    distance: torch.Tensor
    angle_before: torch.Tensor
    angle: torch.Tensor
    reach: torch.Tensor
    events: dict[str, torch.Tensor]
    success: torch.Tensor
    clearance: torch.Tensor | None = None
    env: EnvState | None = None


def position_progress(s: StepOutcome, p: Weight) -> torch.Tensor:
    """Distance gained this step, in units of the robot's reach."""
    return (s.distance_before - s.distance) / s.reach


def orientation_progress(s: StepOutcome, p: Weight) -> torch.Tensor:
    """Orientation error removed this step (rad)."""
    return s.angle_before - s.angle


def success_bonus(s: StepOutcome, p: Weight) -> torch.Tensor:
    """1 on the step that reaches the target."""
    return s.success.float()


def _fine_potential(distance: torch.Tensor, angle: torch.Tensor, p: FineWeight) -> torch.Tensor:
    return torch.exp(-distance / p.distance_m - angle / math.radians(p.angle_deg))


def fine_shaping(s: StepOutcome, p: FineWeight) -> torch.Tensor:
    """Dense reward that peaks at the target pose: exp(−d/d₀ − θ/θ₀), paid every step (a policy can
    earn it by parking just outside the tolerances; `fine_progress` has no such optimum)."""
    return _fine_potential(s.distance, s.angle, p)


def fine_progress(s: StepOutcome, p: FineWeight) -> torch.Tensor:
    """Change of the fine potential exp(−d/d₀ − θ/θ₀) this step (potential-based shaping: its sum
    over an episode is φ(end) − φ(start) ≤ 1, whatever the path, so hovering earns nothing)."""
    return _fine_potential(s.distance, s.angle, p) - _fine_potential(s.distance_before, s.angle_before, p)


def proximity(s: StepOutcome, p: ProximityWeight) -> torch.Tensor:
    """−(1 − clearance / distance_m) while an obstacle is closer than that (0 otherwise): warns
    before a collision, which the collision penalty alone only punishes after."""
    if s.clearance is None:
        return torch.zeros_like(s.distance)
    return -(1.0 - s.clearance / p.distance_m).clamp(0.0, 1.0)


def motion_time(s: StepOutcome, p: Weight) -> torch.Tensor:
    """−(the step's synchronous joint motion time / the control period): a step with its slowest
    joint at the velocity limit for one period costs 1; summed, the episode's cycle time."""
    return -s.env.step_time / s.env.cfg.control_period_s


def residual_magnitude(s: StepOutcome, p: Weight) -> torch.Tensor:
    """−mean of the squared action (B, 6): with residual actions, what the policy adds to its base
    step."""
    return -s.env.previous_action.pow(2).mean(dim=1)


def residual_on_clear_line(s: StepOutcome, p: Weight) -> torch.Tensor:
    """−mean of the squared action (B, 6) on steps taken where the `base_path_clear` observation
    read 1: where the joint line to the goal is clear, a zero action gets there in the base's
    time; the policy pays for leaving it only there, not for the detours a blocked line needs."""
    return s.env.observation.get("base_path_clear").last * residual_magnitude(s, p)


def step_cost(s: StepOutcome, p: Weight) -> torch.Tensor:
    """−1 every step (shorter episodes are better)."""
    return -torch.ones_like(s.distance)


def _event_penalty(kind: str) -> Callable[[StepOutcome, Weight], torch.Tensor]:
    def penalty(s: StepOutcome, p: Weight) -> torch.Tensor:
        return -s.events[kind].float()

    penalty.__name__ = kind
    penalty.__doc__ = f"−1 on a step with a {kind.replace('_', ' ')} event."
    return penalty


@dataclass(frozen=True)
class RewardTerm:
    """A registered term: `fn(step, params)` and its parameter dataclass (with a `weight`)."""

    fn: Callable[[StepOutcome, Any], torch.Tensor]
    params: type = Weight


REWARD_TERMS: dict[str, RewardTerm] = {
    "position_progress": RewardTerm(position_progress),
    "orientation_progress": RewardTerm(orientation_progress),
    **{kind: RewardTerm(_event_penalty(kind)) for kind in EVENT_KINDS},
    "success_bonus": RewardTerm(success_bonus),
    "fine_shaping": RewardTerm(fine_shaping, FineWeight),
    "fine_progress": RewardTerm(fine_progress, FineWeight),
    "proximity": RewardTerm(proximity, ProximityWeight),
    "step_cost": RewardTerm(step_cost),
    "motion_time": RewardTerm(motion_time),
    "residual_magnitude": RewardTerm(residual_magnitude),
    "residual_on_clear_line": RewardTerm(residual_on_clear_line),
}
"""Term name → term, in the order the weighted terms are summed."""

def register_reward_term(name: str, fn: Callable[[StepOutcome, Any], torch.Tensor], params: type = Weight) -> None:
    """Add a term (summed last); a recipe then lists it as `[rewards.<name>]` with its weight.
    Raises ValueError if the name is taken."""
    if name in REWARD_TERMS:
        raise ValueError(f"reward term {name!r} exists already")
    REWARD_TERMS[name] = RewardTerm(fn, params)


def compute_reward(s: StepOutcome, rewards: dict[str, Any]) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Total reward (B,) and each weighted term (B,) by name, for the listed terms (name → params)."""
    terms = {name: rewards[name].weight * term.fn(s, rewards[name])
             for name, term in REWARD_TERMS.items() if name in rewards}
    total = torch.stack(list(terms.values())).sum(dim=0) if terms else torch.zeros_like(s.distance)
    return total, terms
