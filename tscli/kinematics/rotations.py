"""Batched rotation maths in torch: quaternions (x, y, z, w) ↔ matrices, SO(3) exp and log, pose errors.

All functions work in float32 or float64 and keep the batch dimension first (the `*_t` forms:
batch last). The numpy counterpart (one rotation at a time: URDF rpy, axis-angle, quaternions) is
`tscli.kinematics.rotations_np`.
"""

from __future__ import annotations

import torch


def quat_to_matrix(quat_xyzw: torch.Tensor) -> torch.Tensor:
    """(B, 4) quaternions (x, y, z, w), normalised here, → (B, 3, 3) rotation matrices."""
    q = quat_xyzw / quat_xyzw.norm(dim=-1, keepdim=True)
    x, y, z, w = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(R: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) rotation matrices → (B, 4) unit quaternions (x, y, z, w) with w ≥ 0.

    Shepperd's method: the largest of the four candidate denominators is used per element.
    """
    m = R
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = torch.stack(
        [
            torch.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1], 1 + tr], -1),
            torch.stack([1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]], -1),
            torch.stack([m[..., 0, 1] + m[..., 1, 0], 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]], -1),
            torch.stack([m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2], m[..., 1, 0] - m[..., 0, 1]], -1),
        ],
        dim=-2,
    )  # (..., 4 candidates, 4 components xyzw)
    diag = torch.stack([1 + tr, 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
                        1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1)
    best = diag.argmax(-1)
    q = torch.gather(cand, -2, best[..., None, None].expand(best.shape + (1, 4))).squeeze(-2)
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[..., 3:4] < 0, -q, q)


def so3_exp(omega: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (B, 3, 3) of rotation vectors (B, 3) (Rodrigues, stable near zero)."""
    theta = torch.linalg.norm(omega, dim=-1, keepdim=True).clamp_min(1e-12)
    k = omega / theta
    K = torch.zeros(omega.shape[0], 3, 3, dtype=omega.dtype, device=omega.device)
    K[:, 0, 1], K[:, 0, 2] = -k[:, 2], k[:, 1]
    K[:, 1, 0], K[:, 1, 2] = k[:, 2], -k[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -k[:, 1], k[:, 0]
    s, c = torch.sin(theta)[..., None], torch.cos(theta)[..., None]
    eye = torch.eye(3, dtype=omega.dtype, device=omega.device).expand_as(K)
    return eye + s * K + (1 - c) * (K @ K)


def rotation_log(R: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) rotations → (B, 3) rotation vectors (axis · angle, angle in [0, π]).

    Uses the skew part where the angle is below 120° and the symmetric part (axis from the
    largest column of R + Rᵀ − 2 cos θ I) above, so it stays accurate up to π.
    """
    v = 0.5 * torch.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], dim=-1)
    cos = ((R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1) * 0.5).clamp(-1.0, 1.0)
    sin = v.norm(dim=-1)
    angle = torch.atan2(sin, cos)
    tiny = torch.finfo(R.dtype).tiny ** 0.5
    scale = torch.where(sin > tiny, angle / sin.clamp_min(tiny), torch.ones_like(sin))
    small_branch = v * scale[:, None]
    # symmetric branch: S = (R + Rᵀ)/2 − cos·I = (1 − cos) a aᵀ
    S = 0.5 * (R + R.transpose(1, 2)) - cos[:, None, None] * torch.eye(3, dtype=R.dtype, device=R.device)
    d = torch.diagonal(S, dim1=1, dim2=2)
    col = torch.gather(S, 2, d.argmax(-1)[:, None, None].expand(-1, 3, 1)).squeeze(-1)
    axis = col / col.norm(dim=-1, keepdim=True).clamp_min(tiny)
    sign = torch.where((axis * v).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(R.dtype)
    large_branch = axis * sign * angle[:, None]
    return torch.where((cos < -0.5)[:, None], large_branch, small_branch)


def pose_error(current: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Error that moves `current` onto `target`, in the base frame.

    Args:
        current, target: (B, 4, 4) poses.

    Returns:
        e: (B, 6) [target position − current position; log(R_target · R_currentᵀ)].
        position_error: (B,) metres.
        angle_error: (B,) radians.
    """
    dp = target[:, :3, 3] - current[:, :3, 3]
    Re = torch.matmul(target[:, :3, :3], current[:, :3, :3].transpose(1, 2))
    w = rotation_log(Re)
    return torch.cat([dp, w], dim=-1), dp.norm(dim=-1), w.norm(dim=-1)


def pose_matrix(position: torch.Tensor, quat_xyzw: torch.Tensor) -> torch.Tensor:
    """(B, 3) positions and (B, 4) quaternions (x, y, z, w) → (B, 4, 4) poses."""
    T = torch.zeros(position.shape[:-1] + (4, 4), dtype=position.dtype, device=position.device)
    T[..., :3, :3] = quat_to_matrix(quat_xyzw.to(position.dtype))
    T[..., :3, 3] = position
    T[..., 3, 3] = 1
    return T


# ------------------------------------------------------------------ batch-last forms (3, 3, B)
def rotation_log_t(R: torch.Tensor) -> torch.Tensor:
    """Batch-last `rotation_log`: (3, 3, B) row-major rotations R[i, j, b] → (3, B) rotation vectors."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R.reshape(9, -1).unbind(0)
    v = 0.5 * torch.stack([r21 - r12, r02 - r20, r10 - r01])
    cos = ((r00 + r11 + r22 - 1) * 0.5).clamp(-1.0, 1.0)
    sin = (v * v).sum(0).sqrt()
    angle = torch.atan2(sin, cos)
    tiny = torch.finfo(R.dtype).tiny ** 0.5
    scale = torch.where(sin > tiny, angle / sin.clamp_min(tiny), torch.ones_like(sin))
    small_branch = v * scale
    large = cos < -0.5
    if not bool(large.any()):
        return small_branch
    # symmetric part: S = (R + Rᵀ)/2 − cos·I = (1 − cos) a aᵀ; its largest-diagonal column ∝ a
    d0, d1, d2 = r00 - cos, r11 - cos, r22 - cos
    s01, s02, s12 = 0.5 * (r01 + r10), 0.5 * (r02 + r20), 0.5 * (r12 + r21)
    c0, c1, c2 = torch.stack([d0, s01, s02]), torch.stack([s01, d1, s12]), torch.stack([s02, s12, d2])
    col = torch.where((d0 >= d1) & (d0 >= d2), c0, torch.where(d1 >= d2, c1, c2))
    axis = col / (col * col).sum(0).sqrt().clamp_min(tiny)
    sign = torch.where((axis * v).sum(0) < 0, -1.0, 1.0).to(R.dtype)
    return torch.where(large, axis * (sign * angle), small_branch)


def pose_error_t(
    C: torch.Tensor, p: torch.Tensor, C_target: torch.Tensor, p_target: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Batch-last `pose_error`.

    Args:
        C, C_target: (3, 3, B) current and target rotations, column-major (C[j, i, b] = R_b[i, j]).
        p, p_target: (3, B) current and target positions.

    Returns:
        e (6, B), position error (B,), angle error (B,).
    """
    dp = p_target - p
    t0, t1, t2 = C_target.unbind(0)
    c0, c1, c2 = C.unbind(0)
    Re = t0[:, None] * c0[None]  # Re[i, j] = Σ_k R_t[i, k] R[j, k] = R_t Rᵀ
    Re.addcmul_(t1[:, None], c1[None])
    Re.addcmul_(t2[:, None], c2[None])
    w = rotation_log_t(Re)
    return torch.cat([dp, w]), (dp * dp).sum(0).sqrt(), (w * w).sum(0).sqrt()
