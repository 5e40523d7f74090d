"""Probes: what the whole body would touch if the tool took a given step from where it is.

The policy sees no joint angles, so it cannot know where its elbow is; most collisions of the
best policy were links far from the tool (eval scene diagnostics). A probe answers, in task
space, the question the policy needs: "would this step collide?" For each env and probe step,
the incremental IK runs from the current joints and the feasibility check runs on the result,
one heterogeneous batch for all robots and probes. Two sets, both off by default:

- direction probes (observation term `direction_probes`): the tool shifted by ±`step` along each base axis,
  orientation kept (6 probes; about one more IK solve and check per step, at six times the batch);
- action probes (observation term `action_probes`): the last step repeated, and the step straight
  at the target (the pose error in the phase's action units, each axis clipped) — the two steps
  the policy is most likely to take next, rotation included, which no axis probe tries (2 probes).

Each call keeps what it tried in `last` (`ProbeResult`), which the safety filter
(`tscli.runtime.safety_filter`) falls back on.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from tscli.collision.multi import MultiRobotCollision
from tscli.collision.obstacles import Obstacles
from tscli.env.actions import commanded_pose, error_in_action_units
from tscli.ik.incremental import IncrementalIK, IncrementalIKConfig
from tscli.kinematics.multi import MultiRobotKinematics
from tscli.kinematics.rotations import pose_error

DIRECTIONS = torch.tensor([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
"""Probe directions (6, 3) in the base frame: +x, −x, +y, −y, +z, −z."""

PROBE_FEATURES = 12
"""Direction probe observation width: 6 blocked flags, 6 clearances."""

ACTION_PROBE_FEATURES = 4
"""Action probe observation width: 2 blocked flags (last step, straight at the target), 2 clearances."""


@dataclass
class ProbeResult:
    """The probe steps of one call, probe-major (D probes × B envs).

    Attributes:
        poses: (D, B, 4, 4) commanded tool poses.
        joints: (D, B, n) their IK solutions from the current joints.
        blocked: (D, B) the body at those joints collides or leaves the workspace.
        position_error, angle_error: (D, B) how far the IK solutions miss the poses (m, rad).
        steps: (D, B, 6) each step in action units of the current phase.
    """

    poses: torch.Tensor
    joints: torch.Tensor
    blocked: torch.Tensor
    position_error: torch.Tensor
    angle_error: torch.Tensor
    steps: torch.Tensor


class PoseProbes:
    """IK and feasibility of D probe poses per env, for B envs, in one batch of D·B.

    Attributes:
        count: D, probes per env (element d·B + b of the batch is env b, probe d).
        ik: incremental IK over the D·B probe batch.
        collision: the matching heterogeneous feasibility check.
        clearance_scale_m: clearances are reported as tanh(clearance / clearance_scale_m).
        last: what the latest call tried and found (`ProbeResult`), kept for the safety filter.
    """

    def __init__(self, kinematics: MultiRobotKinematics, collision: MultiRobotCollision,
                 ik_config: IncrementalIKConfig, count: int, clearance_scale_m: float = 0.05):
        index = kinematics.robot_index.repeat(count)
        self.count = count
        self.ik = IncrementalIK(MultiRobotKinematics(kinematics.kinematics, index), ik_config)
        self.collision = MultiRobotCollision(collision.models, index)
        self.clearance_scale_m = clearance_scale_m
        self.last: ProbeResult | None = None

    def probe(self, q: torch.Tensor, poses: torch.Tensor, obstacles: Obstacles,
              dt: float | None = None) -> torch.Tensor:
        """Features (B, 2·D): per probe 1.0 if its body is blocked (a collision, workspace or floor
        violation) else 0.0, then per probe tanh(smallest obstacle, tool or self clearance / scale).

        Args:
            q: (B, n) current padded joints. poses: (D·B, 4, 4) probe tool poses, probe-major.
            obstacles: (B, K) obstacles.
        """
        D, B = self.count, q.shape[0]
        result = self.ik.solve(q.repeat(D, 1), poses, dt=dt)
        link_poses = self.ik.kin.link_poses(result.joints)
        report = self.collision.check(link_poses, None, obstacles.repeat(D))
        blocked = report.collision | report.workspace_violation | report.floor_violation
        self.last = ProbeResult(poses=poses.reshape(D, B, 4, 4), joints=result.joints.reshape(D, B, -1),
                                blocked=blocked.reshape(D, B), position_error=result.position_error.reshape(D, B),
                                angle_error=result.angle_error.reshape(D, B), steps=torch.zeros(D, B, 6))
        clearance = torch.stack([report.min_obstacle_distance, report.min_tool_distance,
                                 report.min_self_distance]).amin(dim=0).nan_to_num(posinf=1e3)
        return torch.cat([blocked.float().reshape(D, B).T,
                          torch.tanh(clearance / self.clearance_scale_m).reshape(D, B).T], dim=1)


class DirectionProbes(PoseProbes):
    """Tool steps along ±x, ±y, ±z (see the module docstring)."""

    def __init__(self, kinematics: MultiRobotKinematics, collision: MultiRobotCollision,
                 ik_config: IncrementalIKConfig, clearance_scale_m: float = 0.05):
        super().__init__(kinematics, collision, ik_config, len(DIRECTIONS), clearance_scale_m)

    def __call__(self, q: torch.Tensor, tool: torch.Tensor, obstacles: Obstacles, step: torch.Tensor,
                 dt: float | None = None) -> torch.Tensor:
        """Direction probe features (B, 12): blocked flags of +x, −x, +y, −y, +z, −z, then their clearances.

        Args:
            q: (B, n) current padded joints. tool: (B, 4, 4) current tool poses.
            obstacles: (B, K) obstacles. step: (B,) probe length (m).
        """
        D = len(DIRECTIONS)
        B = q.shape[0]
        poses = tool.repeat(D, 1, 1)
        poses[:, :3, 3] += (DIRECTIONS[:, None, :] * step[None, :, None]).reshape(D * B, 3)
        features = self.probe(q, poses, obstacles, dt)
        self.last.steps[:, :, :3] = DIRECTIONS[:, None, :]  # a full step of the phase along the axis
        return features


class ActionProbes(PoseProbes):
    """The last step repeated and the step straight at the target (see the module docstring)."""

    def __init__(self, kinematics: MultiRobotKinematics, collision: MultiRobotCollision,
                 ik_config: IncrementalIKConfig, clearance_scale_m: float = 0.05):
        super().__init__(kinematics, collision, ik_config, 2, clearance_scale_m)

    def __call__(self, q: torch.Tensor, tool: torch.Tensor, target: torch.Tensor, last_step: torch.Tensor,
                 obstacles: Obstacles, max_translation: torch.Tensor, max_rotation: float,
                 dt: float | None = None) -> torch.Tensor:
        """Action probe features (B, 4): blocked flags of (last step, straight at the target), then
        their clearances in the same order.

        Args:
            q: (B, n) joints. tool, target: (B, 4, 4). last_step: (B, 6) the last executed step in
            action units. max_translation: (B,) m; max_rotation: rad (the phase's scale).
        """
        e, _, _ = pose_error(tool, target)
        toward = error_in_action_units(e, max_translation, max_rotation)
        poses = torch.cat([commanded_pose(tool, last_step, max_translation, max_rotation),
                           commanded_pose(tool, toward, max_translation, max_rotation)])
        features = self.probe(q, poses, obstacles, dt)
        self.last.steps = torch.stack([last_step, toward])
        return features
