"""Joint-limit margins in task space: how far the tool can move along each axis before a joint stops it.

Most time-outs of the probe policy (eval traces of `docs/results/best`, 500 episodes per robot)
ended with the arm parked against a joint limit (base or wrist roll of the CRX and GoFa, wrist
bend of the LR Mate) while the policy kept commanding the same blocked step: without joint
angles it cannot tell a base wound to +180° from one at −180°. This feature answers, in task
space, "which directions of tool motion will a joint limit soon stop?".

For each of the 12 signed tool twists (±x, ±y, ±z translation, ±x, ±y, ±z rotation, base frame),
the joint velocity that produces it is the damped least-squares solution
dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e_k; following it, joint j reaches its limit after
(upper_j − q_j) / dq_j (dq_j > 0) or (q_j − lower_j) / −dq_j (dq_j < 0) units of motion, and the
margin is the smallest such value over the real joints. Near a singularity dq grows and the
margin shrinks, which is also what the policy should know. One Jacobian and one batched 6×6
solve per step: about a tenth of an IK solve.
"""

from __future__ import annotations

import math

import torch

LIMIT_MARGIN_FEATURES = 12
"""Observation width: +x, −x, +y, −y, +z, −z translation, then the same rotations."""

SCALE_M = 0.1
SCALE_RAD = math.radians(20.0)
"""Margins are observed as tanh(margin / scale): about three fine-phase steps (0.03 m, 6°) give 0.76."""


def joint_limit_margins(J: torch.Tensor, q: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor,
                        joint_mask: torch.Tensor, damping: float = 0.01) -> torch.Tensor:
    """Linearised motion to the first joint limit along each signed tool twist (B, 12).

    Args:
        J: (B, 6, n) tool Jacobians (rows: linear x, y, z, angular x, y, z; base frame).
        q, lower, upper: (B, n) joints and limits. joint_mask: (B, n) True for real joints.
        damping: λ of the damped least-squares inverse.

    Returns:
        (B, 12) margins, metres for the 6 translations, radians for the 6 rotations, in the
        order +x, −x, +y, −y, +z, −z, +rx, −rx, +ry, −ry, +rz, −rz; inf where no joint moves.
    """
    B = J.shape[0]
    eye = torch.eye(6, dtype=J.dtype).expand(B, 6, 6)
    rates = J.transpose(1, 2) @ torch.linalg.solve(J @ J.transpose(1, 2) + damping ** 2 * eye, eye)  # (B, n, 6)
    rates = torch.cat([rates[..., None], -rates[..., None]], dim=-1).reshape(B, rates.shape[1], 12)  # ±e_k
    room_up = (upper - q).clamp_min(0.0)[..., None]
    room_down = (q - lower).clamp_min(0.0)[..., None]
    tiny = 1e-9
    to_limit = torch.where(rates > tiny, room_up / rates.clamp_min(tiny),
                           torch.where(rates < -tiny, room_down / (-rates).clamp_min(tiny),
                                       torch.full_like(rates, math.inf)))
    to_limit = torch.where(joint_mask[..., None], to_limit, torch.full_like(to_limit, math.inf))
    return to_limit.amin(dim=1)


def limit_margin_features(margins: torch.Tensor, scale_m: float = SCALE_M, scale_rad: float = SCALE_RAD) -> torch.Tensor:
    """(B, 12) margins → tanh(margin / scale) in [0, 1]: 0 against a limit, 1 far from all."""
    scale = margins.new_tensor([scale_m] * 6 + [scale_rad] * 6)
    return torch.tanh(margins / scale)


def observed_limit_margins(kinematics, q: torch.Tensor) -> torch.Tensor:
    """The observation features (B, 12) at joints q (B, n) of a `MultiRobotKinematics` batch."""
    _, J = kinematics.fk_and_jacobian(q)
    return limit_margin_features(joint_limit_margins(J, q, kinematics.lower, kinematics.upper, kinematics.joint_mask))
