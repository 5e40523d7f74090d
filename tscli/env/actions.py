"""Actions: the policy's (dx, dy, dz, droll, dpitch, dyaw) in [-1, 1] → a commanded tool pose.

An action term turns the policy's action into the executed step in action units (and the joints
the IK starts from); the env scales the step by the current phase into the commanded pose. A
recipe names one term in an `[actions.<name>]` table: `task_space_delta` (the paper's: the step
is the action) or `joint_path_residual` (a residual policy on a joint-path base step).

Frame (documented in docs/environment.md): translation is along the axes of the robot's base
frame; the rotation (droll, dpitch, dyaw) is a rotation vector in the base frame applied about
the tool origin, i.e. R_cmd = exp([ω]×) · R_tool. Commands are relative to the pose the tool
actually has (not to the last command), so IK shortfalls never accumulate.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import torch

from tscli.env.goal import GoalJoints
from tscli.env.terms import NoParams, ResidualParams
from tscli.ik.global_ik import GlobalIK
from tscli.kinematics.rotations import pose_error, so3_exp

if TYPE_CHECKING:
    from tscli.env.config import PhaseConfig
    from tscli.env.state import EnvState



def phase_at(phases: list[PhaseConfig], step: int) -> int:
    """Index of the phase in force at global env step `step` (the last one after the end)."""
    for i, phase in enumerate(phases):
        if step < phase.until_step:
            return i
    return len(phases) - 1


def action_scales(phase: PhaseConfig, reach: torch.Tensor, scale_by_reach: bool) -> tuple[torch.Tensor, float]:
    """Per-env max translation (B,) in metres and the max rotation in radians for a phase."""
    translation = torch.full_like(reach, phase.max_translation_m)
    if scale_by_reach:
        translation = translation * reach
    return translation, math.radians(phase.max_rotation_deg)


def commanded_pose(tool_pose: torch.Tensor, action: torch.Tensor, max_translation: torch.Tensor,
                   max_rotation: float) -> torch.Tensor:
    """The commanded tool pose (B, 4, 4) for actions (B, 6) in [-1, 1] from the tool pose (B, 4, 4).

    Args:
        max_translation: (B,) metres at action ±1.
        max_rotation: radians at action ±1.
    """
    a = action
    out = tool_pose.clone()
    out[:, :3, 3] += a[:, :3] * max_translation[:, None]
    out[:, :3, :3] = so3_exp(a[:, 3:] * max_rotation) @ tool_pose[:, :3, :3]
    return out


def error_in_action_units(error: torch.Tensor, max_translation: torch.Tensor, max_rotation: float) -> torch.Tensor:
    """A pose error (B, 6) (position; rotation vector, base frame) as the linear action that would
    close it in one step, clipped to [-1, 1] (B, 6): the inverse of `commanded_pose`.

    Args:
        max_translation: (B,) metres at action ±1. max_rotation: radians at action ±1.
    """
    return _in_action_units(error, max_translation, max_rotation).clamp(-1.0, 1.0)


def _in_action_units(error: torch.Tensor, max_translation: torch.Tensor, max_rotation: float) -> torch.Tensor:
    """A pose error (B, 6) divided by the phase's step per axis, unclipped (B, 6)."""
    return torch.cat([error[:, :3] / max_translation[:, None], error[:, 3:] / max_rotation], dim=-1)


def straight_step(error: torch.Tensor, max_translation: torch.Tensor, max_rotation: float) -> torch.Tensor:
    """The step straight at the target (B, 6) in linear action units for a pose error (B, 6):
    translation and rotation scaled together so that both arrive on the same step and the tool
    moves along the straight line (a per-axis clip would bend the path); at most 1 on every axis.

    Args:
        max_translation: (B,) metres at action ±1. max_rotation: radians at action ±1.
    """
    units = _in_action_units(error, max_translation, max_rotation)
    return units / units.abs().amax(dim=1, keepdim=True).clamp_min(1.0)


def joint_path_step(q: torch.Tensor, goal_q: torch.Tensor, tool: torch.Tensor, error: torch.Tensor, fk,
                    max_translation: torch.Tensor,
                    max_rotation: float, joint_reach: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The step (B, 6) in linear action units that follows the joint-space line from q (B, n) to
    goal_q (B, n), a joint solution of the target: the tool moves to the pose of q + α·(goal_q − q),
    with α = 1 / k and k the steps the straight step would need, or the joints' reach per step
    would need, whichever is more, rounded up: the tool arrives when the straight line would (or
    when the joints can), in equal steps, and lands on the target's pose on the last one (rather
    than stopping a fraction of a step short, inside the tolerance, as a full step would). A
    joint-space line stays inside the joint limits (both ends are) and keeps the arm's
    configuration, where a straight tool path near a singularity can spin a joint to its limit.

    Args:
        tool: (B, 4, 4) the tool pose at q. error: (B, 6) pose error tool → target (`pose_error`).
        fk: joints (B, n) → tool poses (B, 4, 4).
        max_translation: (B,) metres at action ±1. max_rotation: radians at action ±1.
        joint_reach: (B, n) how far each joint can move in one step, or None (no limit).

    Returns:
        The step (B, 6) and the joints on the line it is the tool motion of (B, n): the IK starts
        from them, since near a singularity a small tool motion has many joint motions and
        the IK from q would take the smallest, not the line's.
    """
    delta = goal_q - q
    steps = _in_action_units(error, max_translation, max_rotation).abs().amax(dim=1)
    if joint_reach is not None:
        steps = torch.maximum(steps, (delta.abs() / joint_reach).amax(dim=1))
    alpha = 1.0 / steps.clamp_min(1.0).ceil()
    via_q = q + alpha[:, None] * delta
    return straight_step(pose_error(tool, fk(via_q))[0], max_translation, max_rotation), via_q


def residual_share(error: torch.Tensor, max_translation: torch.Tensor, max_rotation: float,
                   fade_steps: float) -> torch.Tensor:
    """How much of the policy's action a residual step takes (B,), for the pose error (B, 6) to the
    target: clamp((k − 1) / fade_steps, 0, 1) with k the straight steps left (fractional), so
    nothing within one step of the target (the base step lands on it) and all of it from
    1 + fade_steps steps out; fade_steps = 0: all of it everywhere.
    """
    if fade_steps <= 0:
        return torch.ones(error.shape[0], dtype=error.dtype)
    steps_left = _in_action_units(error, max_translation, max_rotation).abs().amax(dim=1)
    return ((steps_left - 1.0) / fade_steps).clamp(0.0, 1.0)


def residual_step(policy_step: torch.Tensor, base_step: torch.Tensor, gain: float,
                  share: torch.Tensor) -> torch.Tensor:
    """The executed step (B, 6) of a residual policy: the base step (B, 6; `joint_path_step`) plus
    `gain` × share (B,; `residual_share`) × the policy's action (B, 6), clipped to [-1, 1] (a gain of 2 lets the policy reverse a full base step; a zero
    action follows the base path).
    """
    return (base_step + gain * share[:, None] * policy_step).clamp(-1.0, 1.0)


class TaskSpaceDelta:
    """The paper's action: the executed step is the policy's action, from the current joints."""

    def __init__(self, env: EnvState, p: NoParams):
        pass

    def reset(self, env: EnvState, ids: torch.Tensor) -> None:
        """Nothing to prepare for new episodes."""

    def plan(self, env: EnvState, action: torch.Tensor, max_translation: torch.Tensor, max_rotation: float,
             policy_share: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The step (B, 6) for actions (B, 6), and None: the IK starts from the current joints."""
        return action, None

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


class JointPathResidual:
    """A residual policy on the joint-path base step: the executed step is the base step plus
    gain × share × the action, clipped (`residual_step`). At each reset the target pose is solved for
    the joints nearest the start (`tscli.env.goal`); the base step follows the joint-space line from
    the current joints to them (`joint_path_step`), which keeps the arm's configuration where a
    straight tool path near a singularity spins a joint to its limit. A zero action reaches the
    target; the policy learns the detours.

    Attributes:
        gain, fade_steps: see `ResidualParams`.
        goals: the goal solver. goal_q: (B, n_max) each env's goal joints.
        generator: the goal solver's random stream (its own: the scenes stay those of the seed).
    """

    def __init__(self, env: EnvState, p: ResidualParams):
        self.gain, self.fade_steps = p.gain, p.fade_steps
        self.goals = GoalJoints(env.ik.kin, [GlobalIK(r.kinematics) for r in env.robots])
        self.goal_q = torch.zeros(env.num_envs, env.n_max)
        self.generator = torch.Generator().manual_seed(env.cfg.seed + 1)

    def reset(self, env: EnvState, ids: torch.Tensor) -> None:
        """Solve the goal joints of the envs `ids` (R,) that start new episodes."""
        self.goal_q[ids] = self.goals.solve(ids, env.target[ids], env.q[ids], self.generator)

    def base_step(self, env: EnvState, error: torch.Tensor, max_translation: torch.Tensor,
                  max_rotation: float) -> tuple[torch.Tensor, torch.Tensor]:
        """The step (B, 6) a zero action takes for the pose error tool → target (B, 6), and the joints
        (B, n) on the joint line the IK starts from."""
        reach = None if env.ik_dt is None else env.ik.kin.velocity * env.ik_dt
        return joint_path_step(env.q, self.goal_q, env.tool, error, env.ik.kin.fk, max_translation, max_rotation,
                               reach)

    def plan(self, env: EnvState, action: torch.Tensor, max_translation: torch.Tensor, max_rotation: float,
             policy_share: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """The step (B, 6) and the IK's start joints (B, n) for actions (B, 6); `policy_share` (B,)
        scales the policy's share (a runtime layer's; None: 1)."""
        error = pose_error(env.tool, env.target)[0]
        share = residual_share(error, max_translation, max_rotation, self.fade_steps)
        if policy_share is not None:
            share = share * policy_share
        base, warm_start = self.base_step(env, error, max_translation, max_rotation)
        return residual_step(action, base, self.gain, share), warm_start

    def state_dict(self) -> dict:
        return {"goal_q": self.goal_q.clone(), "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.goal_q = state["goal_q"].clone()
        self.generator.set_state(state["generator"])


ACTION_TERMS: dict[str, tuple[type, type]] = {
    "task_space_delta": (TaskSpaceDelta, NoParams),
    "joint_path_residual": (JointPathResidual, ResidualParams),
}
"""Action term name → (class built as `cls(env, params)`, parameter dataclass)."""
