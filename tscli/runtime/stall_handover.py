"""Stall handover (`[eval] stall_handover`): a stalled residual policy hands over to its base step.

A runtime layer (`tscli.runtime.runtime.PolicyRuntime`) for policies with joint-path residual
actions (the `joint_path_residual` action term). A deterministic policy that overrides a base step
that would reach the target (drifting away, or cycling between two poses) would otherwise do so
until the time-out. Once an episode has made no progress for `stall_handover_steps` steps (the
env's `steps_without_progress`: no new best distance by 1 mm or angle by 0.5°) and the
joint-space line from the current joints to the goal joints is clear of obstacles,
self-collision, the floor and the workspace bounds (by the env's own verdict: the two-level one
under `env.exact_collision`, else the capsules), the base step takes over for the rest of the
episode: the policy's share is 0. A base step into a blocked line would end in a collision where
the stalled policy would only time out. Where the line is blocked, every `stall_handover_steps`
stalled steps `stall_handover_branches` other IK solutions of the target are tried
(`clear_branch`); the quickest with a clear line that fits in the episode becomes the goal.
"""

from __future__ import annotations

import torch

from tscli.collision.obstacles import Obstacles
from tscli.env.actions import JointPathResidual
from tscli.env.reach_env import ReachEnv
from tscli.env.robot_runtime import RobotRuntime
from tscli.env.joint_line import joint_line, joint_path_blocked
from tscli.ik.global_ik import GlobalIK
from tscli.kinematics.rotations import pose_error
from tscli.runtime.config import EvalConfig


class StallHandover:
    """The layer.

    Attributes:
        steps: stalled steps before it acts. branches: other IK solutions tried where blocked.
        handed_over: (B,) bool, the base step has taken over the env's current episode.
    """

    name = "stall_handover"

    def __init__(self, env: ReachEnv, cfg: EvalConfig):
        if not isinstance(env.action, JointPathResidual):
            raise ValueError("the stall handover needs the joint_path_residual action term")
        self.steps = cfg.stall_handover_steps
        self.branches = cfg.stall_handover_branches
        self.handed_over = torch.zeros(env.num_envs, dtype=torch.bool)

    def policy_share(self, env: ReachEnv) -> torch.Tensor:
        """Hand over the envs that stalled with a clear line (see the module docstring); the factor
        (B,) on the policy's share of the step: 0 where handed over, else 1."""
        self._hand_over(env)
        return (~self.handed_over).to(torch.float32)

    def _hand_over(self, env: ReachEnv) -> None:
        stalled = (env.steps_without_progress >= self.steps) & ~self.handed_over
        if not stalled.any():
            return
        max_translation, max_rotation = env.step_scales()
        for r, robot in enumerate(env.robots):
            ids = stalled[robot.envs].nonzero().flatten() + robot.envs.start
            if ids.numel() == 0:
                continue
            n = robot.kinematics.dof
            action = env.action
            blocked = joint_path_blocked(robot, env.q[ids, :n], action.goal_q[ids, :n], env.obstacles.select(ids),
                                         workspace=True, exact=env.cfg.exact_collision)
            self.handed_over[ids[~blocked]] = True
            retry = ids[blocked & (env.steps_without_progress[ids] % self.steps == 0)]
            if retry.numel() == 0 or self.branches == 0:
                continue
            reach = None if env.ik_dt is None else robot.kinematics.velocity.to(env.q.dtype) * env.ik_dt
            goal, found = clear_branch(robot, action.goals.global_ik[r], env.q[retry, :n], env.target[retry],
                                       env.obstacles.select(retry), max_translation[retry], max_rotation, reach,
                                       env.max_episode_length - env.episode_length_buf[retry],
                                       self.branches, action.generator, exact=env.cfg.exact_collision)
            action.goal_q[retry[found], :n] = goal[found].to(action.goal_q.dtype)
            self.handed_over[retry[found]] = True

    def flags(self) -> torch.Tensor:
        return self.handed_over

    def episodes_ended(self, env: ReachEnv, done: torch.Tensor) -> None:
        self.handed_over[done] = False


def clear_branch(robot: RobotRuntime, global_ik: GlobalIK, q: torch.Tensor, target: torch.Tensor, obstacles: Obstacles,
                 max_translation: torch.Tensor, max_rotation: float, joint_reach: torch.Tensor | None,
                 steps_left: torch.Tensor, tries: int, generator: torch.Generator | None = None,
                 exact: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """Another joint goal for envs whose joint line to their goal is blocked: of `tries` global IK
    solutions of each target (random seeds, one batch), the one whose straight joint line from q
    is clear of obstacles, self-collision, the floor and the workspace bounds (`joint_line`) and
    takes the fewest steps, if that fits in the steps left. A line's steps: the tool motion
    between its samples in units of the phase's step (translation or rotation, whichever is
    more), summed, or the joints' steps at their velocity limits, whichever is more (another
    branch can be a wrist turn of half a revolution: many steps at the phase's max rotation).

    Args:
        robot: the envs' `RobotRuntime`. q: (E, n) current joints. target: (E, 4, 4) target poses.
        obstacles: (E, K) the envs' obstacles.
        max_translation: (E,) metres per step. max_rotation: radians per step.
        joint_reach: (n,) how far each joint moves in one step, or None (no limit).
        steps_left: (E,) steps before the episode's time-out.
        exact: the lines' contacts by the two-level verdict (`joint_line`); False: the capsules.

    Returns:
        goal (E, n) (meaningless where not found) and found (E,) bool.
    """
    E, n = q.shape
    rows = torch.arange(E).repeat_interleave(tries)
    solution = global_ik.solve(target[rows], generator=generator)
    goals = solution.joints.to(q.dtype)
    blocked, tool = joint_line(robot, q[rows], goals, obstacles.select(rows), workspace=True, exact=exact)
    S = tool.shape[1]
    _, moved, turned = pose_error(tool[:, :-1].reshape(-1, 4, 4), tool[:, 1:].reshape(-1, 4, 4))
    steps = torch.maximum(moved.reshape(-1, S - 1) / max_translation[rows, None],
                          turned.reshape(-1, S - 1) / max_rotation).sum(dim=1)
    if joint_reach is not None:
        steps = torch.maximum(steps, ((goals - q[rows]).abs() / joint_reach).amax(dim=1))
    usable = solution.converged & ~blocked & (steps <= steps_left[rows])
    steps = torch.where(usable, steps, torch.inf).reshape(E, tries)
    best, pick = steps.min(dim=1)
    return goals.reshape(E, tries, n)[torch.arange(E), pick], torch.isfinite(best)
