"""`EnvState`: what the MDP's terms (actions, observations, rewards) may read of the env.

The terms are written against this protocol, not against `ReachEnv`, so they depend on the
env's state and never on its internals; `ReachEnv` (and the runtime's layers) provide it. B is
the batch of envs, n the largest dof of its robots, K the obstacle slots per env.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import torch

if TYPE_CHECKING:
    from tscli.collision.multi import MultiRobotCollision
    from tscli.collision.obstacles import Obstacles
    from tscli.env.config import EnvConfig
    from tscli.env.robot_runtime import RobotRuntime
    from tscli.ik.incremental import IncrementalIK


class EnvState(Protocol):
    """The env's state as the terms see it.

    Attributes:
        cfg: the env's config.
        num_envs: B.
        robots: one `RobotRuntime` per robot of the batch (its kinematics, collision model, env slice).
        ik: the step IK over the whole batch (its `kin` is the `MultiRobotKinematics`).
        collision: the feasibility check over the whole batch.
        ik_dt: the control period the IK's velocity box uses (s), None when joint velocity is not limited.
        q: (B, n) joints.
        tool, target, commanded: (B, 4, 4) tool pose, target pose, the last commanded tool pose (base frame).
        reach: (B,) each env's robot reach (m).
        workspace_lo, workspace_hi: (B, 3) each env's workspace box (base frame, m).
        obstacles: (B, K) the obstacles.
        previous_action, previous_step: (B, 6) the last applied policy action and executed step (action units).
        events: (B, E) the last step's feasibility events (0/1, `tscli.env.events.EVENT_KINDS` order).
        clearances: (B, 3) the last step's obstacle, tool and floor clearance (m).
        obstacle_clearance: (B, K) the body's clearance to each obstacle (m).
        episode_length_buf: (B,) steps taken in the episode.
        max_episode_length: steps per episode.
        steps_without_progress: (B,) steps since the last new best distance or angle.
        step_time: (B,) the last step's joint time at the velocity limits (s).
        action: the action term (its `base_step` is the joint-path base of the residual action).
    """

    cfg: EnvConfig
    num_envs: int
    robots: list[RobotRuntime]
    ik: IncrementalIK
    collision: MultiRobotCollision
    ik_dt: float | None
    q: torch.Tensor
    tool: torch.Tensor
    target: torch.Tensor
    commanded: torch.Tensor
    reach: torch.Tensor
    workspace_lo: torch.Tensor
    workspace_hi: torch.Tensor
    obstacles: Obstacles
    previous_action: torch.Tensor
    previous_step: torch.Tensor
    events: torch.Tensor
    clearances: torch.Tensor
    obstacle_clearance: torch.Tensor
    episode_length_buf: torch.Tensor
    max_episode_length: int
    steps_without_progress: torch.Tensor
    step_time: torch.Tensor
    action: Any

    def step_scales(self) -> tuple[torch.Tensor, float]:
        """The current phase's largest step: translation (B,) in m per env, rotation in rad."""
        ...
