"""Fused batched forward kinematics and geometric Jacobian of a serial chain.

Maths. Every movable joint frame is re-expressed so that its axis is +z: with P_k a rotation
taking +z onto the URDF axis a_k, Rot(a_k, q) = P_k · Rz(q) · P_kᵀ. The constant factors
(fixed joints, origins, P_k, P_{k-1}ᵀ) are multiplied together once, in float64, into one
transform A_k = [R_A | p_A] per movable joint. With F_k = [R_k | p_k] the z-aligned frame of
joint k after its motion (F_0 = identity = base frame):

    R_{k+1} = cos q · (R_k a0, R_k a1, 0) + sin q · (R_k a1, −R_k a0, 0) + (0, 0, R_k a2)
    p_{k+1} = p_k + R_k p_A            (+ q · R_k a2 for a prismatic joint)

where a0, a1, a2 are the columns of R_A. The right-hand sides are all columns of one product
R_k · M_k with the constant (3, 10) matrix M_k = [a0 a1 0 | a1 −a0 0 | 0 0 a2 | p_A], so each joint
costs one small matmul and a few element-wise ops. A link fixed after joint frame k has pose
F_k · C_link with a constant C_link. The Jacobian of the tool origin p uses z_k (third column
of R_{k+1}) and o_k = p_{k+1}: revolute [z_k × (p − o_k); z_k], prismatic [z_k; 0]; rows
[linear; angular] in the base frame.

Layout. The kernels work *batch-last*: rotations (…, 3, 3, B), vectors (…, 3, B), joints
(n, B). Long contiguous inner dimensions make the element-wise ops vectorise on CPU (3-4x faster
than (B, 3, 3) here). The constant tensors are either shared by the batch (`M`: (n, 10, 3),
stored transposed for the matmul) or given per batch element (`M`: (n, 3, 10, B), for
heterogeneous batches, see `MultiRobotKinematics`). `to_pose` converts to (B, 4, 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from tscli.kinematics.urdf_chain import ChainSpec


def axis_to_z_frame(axis: np.ndarray) -> np.ndarray:
    """(3, 3) rotation P with P · e_z = axis (a unit vector), float64."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def joint_matrix(A: np.ndarray) -> np.ndarray:
    """(4, 4) constant joint transform A_k → (3, 10) M_k of the module docstring."""
    a0, a1, a2, p = A[:3, 0], A[:3, 1], A[:3, 2], A[:3, 3]
    zero = np.zeros(3)
    return np.stack([a0, a1, zero, a1, -a0, zero, zero, zero, a2, p], axis=1)


@dataclass
class FusedChain:
    """Precomputed tensors of one serial chain (see the module docstring for the maths).

    Attributes:
        joint_tf: (n, 4, 4) A_k, the constant transform before movable joint k (float64 source).
        M_t: (n, 10, 3) M_kᵀ, the matmul form of A_k.
        revolute: (n,) bool, True for revolute/continuous joints, False for prismatic.
        link_anchor: (L,) long, index into F_0..F_n of the joint frame each link hangs from.
        link_offset: (L, 4, 4) C_link, the constant transform from that joint frame.
        link_M_t: (L, 4, 3) [R_C | p_C]ᵀ, the matmul form of C_link.
        tip_index: index into the L links of the tip (tool) frame.
        has_prismatic: whether any joint is prismatic.
    """

    joint_tf: torch.Tensor
    M_t: torch.Tensor
    revolute: torch.Tensor
    link_anchor: torch.Tensor
    link_offset: torch.Tensor
    link_M_t: torch.Tensor
    tip_index: int
    has_prismatic: bool

    @property
    def dof(self) -> int:
        return int(self.joint_tf.shape[0])

    @staticmethod
    def from_spec(spec: ChainSpec, dtype: torch.dtype = torch.float32) -> "FusedChain":
        """Fold the constant transforms of a float64 `ChainSpec` into the fused tensors."""
        pending = np.eye(4)
        joint_tfs, revolute = [], []
        anchor_of = {spec.base_link: (0, np.eye(4))}
        for joint in spec.joints:
            if joint.movable:
                P = np.eye(4)
                P[:3, :3] = axis_to_z_frame(joint.axis)
                joint_tfs.append(pending @ joint.origin @ P)
                revolute.append(joint.type != "prismatic")
                pending = np.eye(4)
                pending[:3, :3] = P[:3, :3].T
            else:
                pending = pending @ joint.origin
            anchor_of[joint.child] = (len(joint_tfs), pending.copy())
        anchors, offsets = [], []
        for parent, offset in zip(spec.link_parent, spec.link_offset):
            k, base_offset = anchor_of[parent]
            anchors.append(k)
            offsets.append(base_offset @ offset)
        tf = np.stack(joint_tfs) if joint_tfs else np.zeros((0, 4, 4))
        M = np.stack([joint_matrix(A) for A in tf]) if joint_tfs else np.zeros((0, 3, 10))
        C = np.stack(offsets)
        return FusedChain(
            joint_tf=torch.tensor(tf, dtype=dtype),
            M_t=torch.tensor(M.transpose(0, 2, 1).copy(), dtype=dtype),
            revolute=torch.tensor(revolute, dtype=torch.bool),
            link_anchor=torch.tensor(anchors, dtype=torch.long),
            link_offset=torch.tensor(C, dtype=dtype),
            link_M_t=torch.tensor(C[:, :3, :].transpose(0, 2, 1).copy(), dtype=dtype),
            tip_index=spec.link_names.index(spec.tip_link),
            has_prismatic=not all(revolute),
        )


def joint_frames(
    q_t: torch.Tensor, M: torch.Tensor, revolute: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames F_0..F_n after the motion, batch-last.

    Args:
        q_t: (n, B) joint positions (transposed).
        M: (n, 10, 3) shared M_kᵀ, or (n, 3, 10, B) per element M_k.
        revolute: None if every joint is revolute, else (n,) or (n, B) bool.

    Returns:
        R: (n + 1, 3, 3, B) rotations and p: (n + 1, 3, B) origins; index 0 is the base frame.
    """
    n, B = q_t.shape
    shared = M.dim() == 3
    if revolute is None:
        c, s, d = torch.cos(q_t), torch.sin(q_t), None
    else:
        rev = revolute if revolute.dim() == 2 else revolute[:, None].expand(n, B)
        zero = torch.zeros_like(q_t)
        qr = torch.where(rev, q_t, zero)
        c, s, d = torch.cos(qr), torch.sin(qr), torch.where(rev, zero, q_t)
    Rs = q_t.new_empty(n + 1, 3, 3, B)
    ps = q_t.new_empty(n + 1, 3, B)
    Rs[0] = torch.eye(3, dtype=q_t.dtype, device=q_t.device)[:, :, None]
    ps[0] = 0
    for k in range(n):
        R = Rs[k]
        if shared:
            X = torch.matmul(M[k], R)  # (3, 10, B): X[r, j] = Σ_i R[r, i] M[i, j]
        else:
            W = M[k]  # (3, 10, B)
            X = W[0] * R[:, 0:1]
            X.addcmul_(W[1], R[:, 1:2])
            X.addcmul_(W[2], R[:, 2:3])
        out = Rs[k + 1]
        torch.mul(X[:, 0:3], c[k], out=out)
        out.addcmul_(X[:, 3:6], s[k])
        out.add_(X[:, 6:9])
        torch.add(ps[k], X[:, 9], out=ps[k + 1])
        if d is not None:
            ps[k + 1].addcmul_(X[:, 8], d[k])
    return Rs, ps


def attach(
    R: torch.Tensor, p: torch.Tensor, anchor: torch.Tensor, offset_M: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Poses of links fixed to joint frames, batch-last.

    Args:
        R, p: (n + 1, 3, 3, B), (n + 1, 3, B) from `joint_frames`.
        anchor: (L,) shared or (L, B) per element, indices into the n + 1 frames.
        offset_M: (L, 4, 3) shared [R_C | p_C]ᵀ, or (L, 3, 4, B) per element [R_C | p_C].

    Returns:
        (L, 3, 3, B) rotations and (L, 3, B) origins.
    """
    if anchor.dim() == 1:
        Ra, pa = R[anchor], p[anchor]
    else:
        L, B = anchor.shape
        Ra = torch.gather(R, 0, anchor[:, None, None, :].expand(L, 3, 3, B))
        pa = torch.gather(p, 0, anchor[:, None, :].expand(L, 3, B))
    if offset_M.dim() == 3:
        X = torch.matmul(offset_M[:, None], Ra)  # (L, 3, 4, B)
    else:
        X = (offset_M[:, None, 0] * Ra[:, :, 0:1] + offset_M[:, None, 1] * Ra[:, :, 1:2]
             + offset_M[:, None, 2] * Ra[:, :, 2:3])
    return X[:, :, 0:3], pa + X[:, :, 3]


def point_jacobian(
    R: torch.Tensor, p: torch.Tensor, point: torch.Tensor, revolute: torch.Tensor | None = None
) -> torch.Tensor:
    """Geometric Jacobian of a point moving with the last joint frame, batch-last.

    Args:
        R, p: (n + 1, 3, 3, B), (n + 1, 3, B) joint frames.
        point: (3, B) point in the base frame (the tool origin).
        revolute: None if every joint is revolute, else (n,) or (n, B) bool.

    Returns:
        (n, 6, B): per joint, [linear; angular] velocity per unit joint velocity.
    """
    z = R[1:, :, 2]  # (n, 3, B)
    d = point[None] - p[1:]
    lin = torch.stack(
        [z[:, 1] * d[:, 2] - z[:, 2] * d[:, 1], z[:, 2] * d[:, 0] - z[:, 0] * d[:, 2], z[:, 0] * d[:, 1] - z[:, 1] * d[:, 0]],
        dim=1,
    )
    ang = z
    if revolute is not None:
        rev = (revolute if revolute.dim() == 2 else revolute[:, None])[:, None, :]
        lin = torch.where(rev, lin, z)
        ang = torch.where(rev, z, torch.zeros_like(z))
    return torch.cat([lin, ang], dim=1)


def to_pose(R: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Batch-last (..., 3, 3, B) rotations and (..., 3, B) origins → (B, ..., 4, 4) poses."""
    lead = R.shape[:-3]
    B = R.shape[-1]
    T = R.new_zeros((B,) + lead + (4, 4))
    T[..., :3, :3] = R.movedim(-1, 0)
    T[..., :3, 3] = p.movedim(-1, 0)
    T[..., 3, 3] = 1
    return T
