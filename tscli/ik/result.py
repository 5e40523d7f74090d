"""`IKResult`: what every IK solver returns (batch-first tensors)."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class IKResult:
    """Solutions and diagnostics of a batch of IK problems.

    Attributes:
        joints: (B, n) joint positions (rad, m), always inside the joint limits (and, for
            incremental IK, inside the per-step velocity box).
        pose: (B, 4, 4) tool pose reached with `joints`.
        position_error: (B,) metres between reached and target tool position.
        angle_error: (B,) radians between reached and target tool orientation.
        converged: (B,) both errors within the tolerances.
        limited_by_joint_limit: (B,) not converged and at least one joint held on a position limit.
        limited_by_velocity: (B,) not converged and at least one joint held on its per-step
            velocity bound (incremental IK; always False for global IK).
        singular: (B,) manipulability sqrt(det(JᵀJ)) of the reached pose below the threshold.
        iterations: LM iterations run (the largest over the batch).
    """

    joints: torch.Tensor
    pose: torch.Tensor
    position_error: torch.Tensor
    angle_error: torch.Tensor
    converged: torch.Tensor
    limited_by_joint_limit: torch.Tensor
    limited_by_velocity: torch.Tensor
    singular: torch.Tensor
    iterations: int

    def __len__(self) -> int:
        return int(self.joints.shape[0])
