"""The straight joint-space line between two configurations, checked against the scene.

    blocked = joint_path_blocked(robot, q0, q1, obstacles)   # (B,) bool, q0 q1 (B, n)

Used by the scene diagnostics, the `base_path_clear` observation and the stall handover.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from tscli.collision.obstacles import Obstacles
    from tscli.env.robot_runtime import RobotRuntime


def joint_path_blocked(robot: RobotRuntime, start_q: torch.Tensor, target_q: torch.Tensor, obstacles: Obstacles,
                       samples: int = 24, workspace: bool = False, exact: bool = False) -> torch.Tensor:
    """(B,) bool: the straight joint-space path start_q → target_q (B, n), sampled at `samples`
    points, touches an obstacle or the robot itself, or with `workspace` also leaves the workspace
    or goes below the floor (a scene diagnostic: a blocked straight path does not make a scene
    unsolvable, but marks the scenes where a detour is needed; the stall handover needs a path
    that every step of can be taken). exact: contacts decided by the two-level verdict (as the
    steps of an env with `exact_collision`); False: by the capsules alone."""
    return joint_line(robot, start_q, target_q, obstacles, samples, workspace, exact)[0]


def joint_line(robot: RobotRuntime, start_q: torch.Tensor, target_q: torch.Tensor, obstacles: Obstacles,
               samples: int = 24, workspace: bool = False, exact: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """`joint_path_blocked` (B,) and the tool poses (B, samples, 4, 4) along the line."""
    B, n = start_q.shape
    if B == 0:
        return torch.zeros(0, dtype=torch.bool), torch.zeros(0, samples, 4, 4)
    s = torch.linspace(0.0, 1.0, samples)
    q = (start_q[:, None] + s[None, :, None] * (target_q - start_q)[:, None]).reshape(B * samples, n)
    report, tool = robot.check(q, obstacles.repeat(samples, interleave=True), scene=True, exact=exact)
    blocked = report.collision
    if workspace:
        blocked = blocked | report.workspace_violation | report.floor_violation
    return blocked.reshape(B, samples).any(dim=1), tool.reshape(B, samples, 4, 4)
