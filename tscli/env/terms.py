"""The MDP terms' parameters and the default terms of a recipe: the leaf the env config stands on.

A term's parameters are a dataclass filled from its recipe table (`[rewards.proximity]`,
`[observations.nearest_obstacles]`, ...): the recipe loader reports unknown keys (with a
did-you-mean among the dataclass's fields) and wrong types, then calls the instance's
`problems()`, if it has one, for its ranges: a list of (key, what is wrong, fix). The term
functions and their registries (name → function, parameter dataclass) live in actions.py,
observations.py, rewards.py and terminations.py, which import this module and nothing imports
back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass
class NoParams:
    """A term without parameters (its recipe table is empty)."""


def term_problems(params: object) -> list[tuple[str, str, str]]:
    """The (key, message, fix) range problems a term's parameters report (none if it checks nothing)."""
    check = getattr(params, "problems", None)
    return list(check()) if callable(check) else []


@dataclass
class ResidualParams:
    """Parameters of `joint_path_residual`.

    Attributes:
        gain: how strongly the action moves the step away from the base step (2 lets an action
            cancel or reverse a full base step).
        fade_steps: the policy's share fades out near the target: × clamp((k − 1) / fade_steps,
            0, 1), k the straight steps left, so with 1 the base step alone makes the last step
            (it lands on the target) and the policy has all of it from two steps out; 0: all of
            it everywhere (`residual_share`).
    """

    gain: float = 2.0
    fade_steps: float = 0.0

    def problems(self) -> list[tuple[str, str, str]]:
        out = []
        if not self.gain > 0:
            out.append(("gain", f"= {self.gain} must be > 0", "e.g. gain = 2.0"))
        if not self.fade_steps >= 0:
            out.append(("fade_steps", f"= {self.fade_steps} must be >= 0", "e.g. fade_steps = 1.0"))
        return out


@dataclass
class FinePosition:
    """Attributes: scale_m: length scale of tanh(error / scale) (m)."""

    scale_m: float = 0.02

    def problems(self) -> list[tuple[str, str, str]]:
        return [] if self.scale_m > 0 else [("scale_m", f"= {self.scale_m} must be > 0", "e.g. scale_m = 0.02")]


@dataclass
class FineRotation:
    """Attributes: scale_deg: angle scale of tanh(error / scale) (deg)."""

    scale_deg: float = 5.0

    def problems(self) -> list[tuple[str, str, str]]:
        return [] if self.scale_deg > 0 else [("scale_deg", f"= {self.scale_deg} must be > 0", "e.g. scale_deg = 5.0")]


@dataclass
class NearestObstacleCount:
    """Attributes: count: K, the obstacles nearest the tool that are observed (≤ env.obstacles.max_count)."""

    count: int = 3

    def problems(self) -> list[tuple[str, str, str]]:
        return [] if self.count >= 0 else [("count", f"= {self.count} must be >= 0", "e.g. count = 3")]


@dataclass
class LineSamples:
    """Attributes: samples: configurations checked along the joint line (≥ 2; the ends included)."""

    samples: int = 8

    def problems(self) -> list[tuple[str, str, str]]:
        return [] if self.samples >= 2 else [("samples", f"= {self.samples} must be >= 2", "e.g. samples = 8")]


def _weight_problems(weight: float) -> list[tuple[str, str, str]]:
    if weight >= 0:
        return []
    return [("weight", f"= {weight} is negative",
             "weights are magnitudes (the term carries its sign); use a value >= 0, or leave the term out")]


@dataclass
class Weight:
    """Attributes: weight: the term's weight (≥ 0)."""

    weight: float

    def problems(self) -> list[tuple[str, str, str]]:
        return _weight_problems(self.weight)


@dataclass
class FineWeight:
    """Attributes: weight (≥ 0); distance_m, angle_deg: the scales d₀, θ₀ of exp(−d/d₀ − θ/θ₀)."""

    weight: float
    distance_m: float = 0.02
    angle_deg: float = 5.0

    def problems(self) -> list[tuple[str, str, str]]:
        out = _weight_problems(self.weight)
        if not self.distance_m > 0:
            out.append(("distance_m", f"= {self.distance_m} must be > 0", "e.g. distance_m = 0.02"))
        if not self.angle_deg > 0:
            out.append(("angle_deg", f"= {self.angle_deg} must be > 0", "e.g. angle_deg = 5.0"))
        return out


@dataclass
class ProximityWeight:
    """Attributes: weight (≥ 0); distance_m: the clearance below which the penalty starts (m)."""

    weight: float
    distance_m: float = 0.05

    def problems(self) -> list[tuple[str, str, str]]:
        out = _weight_problems(self.weight)
        if not self.distance_m > 0:
            out.append(("distance_m", f"= {self.distance_m} must be > 0", "e.g. distance_m = 0.05"))
        return out


def default_actions() -> dict[str, Any]:
    """The action term of a recipe without an [actions] table."""
    return {"task_space_delta": NoParams()}


DEFAULT_OBSERVATIONS = ("target_position", "target_position_fine", "target_in_action_units", "target_orientation",
                        "target_rotation_fine", "tool_in_workspace", "tool_orientation", "workspace_bounds",
                        "nearest_obstacles", "clearances", "previous_action", "ik_tracking_error", "last_events",
                        "action_scale", "robot_scale", "time_left")
"""The terms of a recipe without an [observations] table (each with its default parameters)."""

_OBSERVATION_PARAMS = {"target_position_fine": FinePosition, "target_rotation_fine": FineRotation,
                       "nearest_obstacles": NearestObstacleCount}
"""The default observation terms that take parameters (the others take none)."""


def default_observations() -> dict[str, Any]:
    """DEFAULT_OBSERVATIONS with default parameters, as a recipe's `observations`."""
    return {name: _OBSERVATION_PARAMS.get(name, NoParams)() for name in DEFAULT_OBSERVATIONS}


def default_rewards() -> dict[str, Any]:
    """The terms of a recipe without a [rewards] table, with their parameters."""
    return {"position_progress": Weight(10.0), "orientation_progress": Weight(2.0),
            "self_collision": Weight(1.0), "obstacle_collision": Weight(1.0), "tool_collision": Weight(1.0),
            "workspace_violation": Weight(0.5), "joint_limit": Weight(0.5), "ik_failure": Weight(0.1),
            "success_bonus": Weight(10.0), "fine_shaping": FineWeight(0.1, distance_m=0.02, angle_deg=5.0),
            "step_cost": Weight(0.01)}


DEFAULT_TERMINATIONS = ("self_collision", "obstacle_collision", "tool_collision")
"""The terms of a recipe without a [terminations] table."""


def default_terminations() -> dict[str, Any]:
    return {name: NoParams() for name in DEFAULT_TERMINATIONS}
