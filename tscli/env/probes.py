"""Direction probes: what the whole body would touch if the tool moved along ±x, ±y, ±z.

The policy sees no joint angles, so it cannot know where its elbow is; most collisions of the
best policy were links far from the tool (eval scene diagnostics). A probe answers, in task
space, the question the policy needs: "would a step this way collide?" For each env, the tool
pose is shifted by ±`step` along each base axis (orientation kept), the incremental IK runs
from the current joints, and the feasibility check runs on the result — one heterogeneous
batch of 6·B for all robots. Off by default (`env.observe_probes`): it costs about one more
IK solve and feasibility check per step, at six times the batch.
"""

from __future__ import annotations

import torch

from tscli.collision.multi import MultiRobotCollision
from tscli.collision.obstacles import Obstacles
from tscli.ik.incremental import IncrementalIK, IncrementalIKConfig
from tscli.kinematics.multi import MultiRobotKinematics

DIRECTIONS = torch.tensor([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
"""Probe directions (6, 3) in the base frame: +x, −x, +y, −y, +z, −z."""

PROBE_FEATURES = 12
"""Observation width: 6 blocked flags, 6 clearances."""


class DirectionProbes:
    """Probe IK and feasibility for B envs (see the module docstring).

    Attributes:
        ik: incremental IK over the 6·B probe batch (element d·B + b is env b, direction d).
        collision: the matching heterogeneous feasibility check.
        clearance_scale_m: clearances are reported as tanh(clearance / clearance_scale_m).
    """

    def __init__(self, kinematics: MultiRobotKinematics, collision: MultiRobotCollision, ik_iterations: int,
                 clearance_scale_m: float = 0.05):
        index = kinematics.robot_index.repeat(len(DIRECTIONS))
        self.ik = IncrementalIK(MultiRobotKinematics(kinematics.kinematics, index),
                                IncrementalIKConfig(max_iterations=ik_iterations))
        self.collision = MultiRobotCollision(collision.models, index)
        self.clearance_scale_m = clearance_scale_m

    def __call__(self, q: torch.Tensor, tool: torch.Tensor, obstacles: Obstacles, step: torch.Tensor,
                 dt: float | None = None) -> torch.Tensor:
        """Probe features (B, 12): per direction 1.0 if the probe step is blocked (a collision,
        workspace or floor violation) else 0.0, then tanh(clearance / scale) of the probe pose.

        Args:
            q: (B, n) current padded joints. tool: (B, 4, 4) current tool poses.
            obstacles: (B, K) obstacles. step: (B,) probe length (m).
        """
        D = len(DIRECTIONS)
        B = q.shape[0]
        target = tool.repeat(D, 1, 1)
        offset = (DIRECTIONS[:, None, :] * step[None, :, None]).reshape(D * B, 3)
        target[:, :3, 3] += offset
        result = self.ik.solve(q.repeat(D, 1), target, dt=dt)
        poses = self.ik.kin.link_poses(result.joints)
        report = self.collision.check(poses, None, obstacles.repeat(D))
        blocked = report.collision | report.workspace_violation | report.floor_violation
        clearance = torch.stack([report.min_obstacle_distance, report.min_tool_distance,
                                 report.min_self_distance]).amin(dim=0).nan_to_num(posinf=1e3)
        features = torch.cat([blocked.float().reshape(D, B).T,
                              torch.tanh(clearance / self.clearance_scale_m).reshape(D, B).T], dim=1)
        return features
