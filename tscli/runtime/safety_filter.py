"""Safety filter (`[eval] safety_filter`): an infeasible step is replaced by a step already checked.

A runtime layer (`tscli.runtime.runtime.PolicyRuntime`): the eval and render stack it on a
policy; training never runs it.

A real cell checks a motion before it sends it; the paper's env ends the episode instead. The
probes of the observation (`tscli.env.probes`) have already run the IK and the whole-body check
for a few steps from the current joints (±x, ±y, ±z; the last step repeated; the step straight
at the target). When the policy's own step would collide or leave the workspace, the filter
executes the unblocked probe step that points most in the policy's direction (largest cosine in
action units, 6-D), or keeps the robot where it is when none is within 90° of it.

Collisions are then counted only where the filter found no alternative; how often it stepped
in is its own per-episode rate (`safety_filter_rate` in the eval).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from tscli.env.probes import ProbeResult
from tscli.env.reach_env import ReachEnv, StepMove, StepPlan

@dataclass
class Fallback:
    """The replacement step per env (all leading dimension B).

    Attributes:
        available: (B,) a feasible probe step within 90° of the policy's step exists.
        joints: (B, n) its IK solution (meaningless where not available).
        pose: (B, 4, 4) its commanded tool pose.
        position_error, angle_error: (B,) how far its IK solution misses that pose (m, rad).
        step: (B, 6) the step in action units.
    """

    available: torch.Tensor
    joints: torch.Tensor
    pose: torch.Tensor
    position_error: torch.Tensor
    angle_error: torch.Tensor
    step: torch.Tensor


def choose_fallback(policy_step: torch.Tensor, probes: list[ProbeResult]) -> Fallback:
    """The feasible probe step closest in direction to `policy_step` (B, 6), for every env.

    Args:
        policy_step: (B, 6) the step the policy asked for, in action units.
        probes: the latest `ProbeResult` of each probe set, all from the current joints.
    """
    steps = torch.cat([p.steps for p in probes])  # (C, B, 6)
    blocked = torch.cat([p.blocked for p in probes])
    cosine = torch.nn.functional.cosine_similarity(steps, policy_step[None].expand_as(steps), dim=-1, eps=1e-9)
    cosine = cosine.masked_fill(blocked, -2.0)
    best, pick = cosine.max(dim=0)
    envs = torch.arange(policy_step.shape[0])

    def chosen(name: str) -> torch.Tensor:
        return torch.cat([getattr(p, name) for p in probes])[pick, envs]

    return Fallback(available=best > 0.0, joints=chosen("joints"), pose=chosen("poses"),
                    position_error=chosen("position_error"), angle_error=chosen("angle_error"), step=steps[pick, envs])


class SafetyFilter:
    """The layer: replaces infeasible moves by probe steps and flags the episodes where it did.

    Attributes:
        stepped_in: (B,) bool, the filter replaced a step in the env's current episode.
        replaced: (B,) bool, it replaced the step of the last `filter` call.
    """

    name = "safety_filter"

    def __init__(self, env: ReachEnv):
        self.stepped_in = torch.zeros(env.num_envs, dtype=torch.bool)
        self.replaced = torch.zeros(env.num_envs, dtype=torch.bool)

    def filter(self, env: ReachEnv, move: StepMove) -> StepMove:
        """The move with each infeasible step that has a feasible probe step within 90° replaced by
        it (re-checked); unchanged in dynamic mode (a tracked robot has already moved) or where the
        probes were not computed for the current state."""
        self.replaced = torch.zeros(env.num_envs, dtype=torch.bool)
        if env.dynamics is not None or not env.probes_match_state:
            return move
        infeasible = move.events[:, :5].any(dim=1)
        if not infeasible.any():
            return move
        probes = [term.probes.last for term in (env.observation.get("direction_probes"),
                                                env.observation.get("action_probes")) if term is not None]
        fallback = choose_fallback(move.plan.step, probes)
        use = infeasible & fallback.available
        if not use.any():
            return move
        plan = move.plan
        joints = torch.where(use[:, None], fallback.joints.to(move.joints.dtype), move.joints)
        position_error = torch.where(use, fallback.position_error, move.position_error)
        angle_error = torch.where(use, fallback.angle_error, move.angle_error)
        with env.times.stage("feasibility"):
            _, report, tool, events = env._check(joints, position_error, angle_error)
        self.stepped_in |= use
        self.replaced = use
        new_plan = StepPlan(plan.applied, torch.where(use[:, None], fallback.step, plan.step),
                            torch.where(use[:, None, None], fallback.pose, plan.commanded), plan.warm_start)
        return StepMove(new_plan, joints, position_error, angle_error, report, tool, events)

    def flags(self) -> torch.Tensor:
        return self.stepped_in

    def episodes_ended(self, env: ReachEnv, done: torch.Tensor) -> None:
        self.stepped_in[done] = False
