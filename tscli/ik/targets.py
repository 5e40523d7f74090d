"""Turning user-facing targets into batch-last tensors, and sampling reachable targets.

`target_t(target=(B, 4, 4))` or `target_t(position=(B, 3), quat_xyzw=(B, 4))` gives the
(3, 3, B) rotation and (3, B) position the solvers use. `reachable_steps` samples the benchmark's
incremental problems: q inside the limits, q + dq inside the limits, FK(q + dq) within a position
and angle step of FK(q).
"""

from __future__ import annotations

import torch

from tscli.kinematics.rotations import quat_to_matrix


def target_t(
    target: torch.Tensor | None = None,
    position: torch.Tensor | None = None,
    quat_xyzw: torch.Tensor | None = None,
    dtype: torch.dtype = torch.float32,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, 4, 4) poses, or (B, 3) positions + (B, 4) quaternions → C (3, 3, B), p (3, B).

    C is column-major batch-last (C[j, i, b] = R_b[i, j]), the layout of `tscli.kinematics.fused`.
    """
    if target is not None:
        if target.dim() != 3 or target.shape[1:] != (4, 4):
            raise ValueError(f"target poses must be (B, 4, 4), got {tuple(target.shape)}")
        T = target.to(dtype)
        return T[:, :3, :3].permute(2, 1, 0).contiguous(), T[:, :3, 3].T.contiguous()
    if position is None or quat_xyzw is None:
        raise ValueError("give either target (B, 4, 4) or position (B, 3) and quat_xyzw (B, 4)")
    R = quat_to_matrix(quat_xyzw.to(dtype))
    return R.permute(2, 1, 0).contiguous(), position.to(dtype).T.contiguous()


def reachable_steps(
    kin,
    batch: int,
    max_position_step: float = 0.03,
    max_angle_step: float = 0.0872664626,  # 5°
    joint_step: float = 0.1,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Incremental-IK problems whose targets are reachable by construction.

    q is uniform inside the limits; dq is a random direction of at most `joint_step` rad per
    joint, shrunk (halved, up to 20 times) until q + dq is inside the limits and the tool moves at
    most `max_position_step` and turns at most `max_angle_step`.

    Args:
        kin: a `Kinematics`.

    Returns:
        q (B, n), q_goal (B, n) = q + dq, target (B, 4, 4) = FK(q_goal).
    """
    q = kin.random_q(batch, generator)
    dq = (2 * torch.rand(batch, kin.dof, generator=generator, dtype=kin.dtype) - 1) * joint_step
    T0 = kin.fk(q)
    for _ in range(20):
        q1 = q + dq
        T1 = kin.fk(q1)
        dpos = (T1[:, :3, 3] - T0[:, :3, 3]).norm(dim=-1)
        cos = ((T1[:, :3, :3] * T0[:, :3, :3]).sum((-1, -2)) - 1) / 2
        ang = torch.arccos(cos.clamp(-1, 1))
        bad = (dpos > max_position_step) | (ang > max_angle_step) | ~kin.within_limits(q1)
        if not bool(bad.any()):
            break
        dq = torch.where(bad[:, None], dq * 0.5, dq)
    else:
        dq = torch.where(bad[:, None], torch.zeros_like(dq), dq)
    q1 = q + dq
    return q, q1, kin.fk(q1)
