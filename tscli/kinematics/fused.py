"""Fused batched forward kinematics and geometric Jacobian of a serial chain.

Maths. Every movable joint frame is re-expressed so that its axis is +z: with P_k a rotation
taking +z onto the URDF axis a_k, Rot(a_k, q) = P_k · Rz(q) · P_kᵀ. The constant factors
(fixed joints, origins, P_k, P_{k-1}ᵀ) are multiplied together once, in float64, into one
transform A_k = [a0 a1 a2 | p_A] per movable joint. With F_k = [R_k | p_k] the z-aligned frame
of joint k after its motion (F_0 = identity = base frame) and Y = R_k · [a0 a1 a2 p_A]:

    R_{k+1} = [cos q · Y0 + sin q · Y1,  cos q · Y1 − sin q · Y0,  Y2]
    p_{k+1} = p_k + Y3                  (+ q · Y2 for a prismatic joint, with cos q = 1, sin q = 0)

so each joint costs one small matrix product and a few element-wise ops. A link fixed after
joint frame k has pose F_k · C_link with a constant C_link. The Jacobian of the tool origin p
uses z_k (third column of R_{k+1}) and o_k = p_{k+1}: revolute [z_k × (p − o_k); z_k],
prismatic [z_k; 0]; rows [linear; angular] in the base frame.

Layout. The kernels work *batch-last* and store rotations *column-major*: `C[j, i, b]` is
R_b[i, j], so `C[j]` (3, B) is the j-th axis of the frame, and a product R · A with a constant A
is one plain matrix product Aᵀ (4, 3) @ C.view(3, 3·B). Long contiguous inner dimensions make the
element-wise ops vectorise on CPU (3-4x faster than (B, 3, 3) here). The constant tensors are
either shared by the batch (`M`: (n, 4, 3), the Aᵀ) or given per batch element (`M`:
(n, 3, 4, B), for heterogeneous batches, see `MultiRobotKinematics`). `to_pose` converts to
(B, 4, 4).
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
    """(4, 4) constant transform → (3, 4) [a0 a1 a2 | p_A], the matmul form used by the kernels."""
    return A[:3, :].copy()


@dataclass
class FusedChain:
    """Precomputed tensors of one serial chain (see the module docstring for the maths).

    Attributes:
        joint_tf: (n, 4, 4) A_k, the constant transform before movable joint k (float64 source).
        M_t: (n, 4, 3) [a0 a1 a2 p_A]ᵀ of every A_k (shared-form `M` of the kernels).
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
        M = np.stack([joint_matrix(A) for A in tf]) if joint_tfs else np.zeros((0, 3, 4))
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
    """Frames F_0..F_n after the motion, batch-last, rotations column-major.

    Args:
        q_t: (n, B) joint positions (transposed).
        M: (n, 4, 3) shared [a0 a1 a2 p_A]ᵀ, or (n, 3, 4, B) per element [a0 a1 a2 p_A].
        revolute: None if every joint is revolute, else (n,) or (n, B) bool.

    Returns:
        C: (n + 1, 3, 3, B) rotations (C[k, j] = axis j of frame k) and p: (n + 1, 3, B)
        origins; index 0 is the base frame.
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
    Cs = q_t.new_empty(n + 1, 3, 3, B)
    ps = q_t.new_empty(n + 1, 3, B)
    Cs[0] = torch.eye(3, dtype=q_t.dtype, device=q_t.device)[:, :, None]
    ps[0] = 0
    for k in range(n):
        C = Cs[k]
        if shared:
            Y = torch.mm(M[k], C.view(3, 3 * B)).view(4, 3, B)  # Y[j] = R a_j
        else:
            W = M[k]  # (3, 4, B)
            Y = W[0, :, None] * C[0]
            Y.addcmul_(W[1, :, None], C[1])
            Y.addcmul_(W[2, :, None], C[2])
        out = Cs[k + 1]
        ck, sk = c[k], s[k]
        torch.mul(Y[0], ck, out=out[0])
        out[0].addcmul_(Y[1], sk)
        torch.mul(Y[1], ck, out=out[1])
        out[1].addcmul_(Y[0], sk, value=-1.0)
        out[2] = Y[2]
        torch.add(ps[k], Y[3], out=ps[k + 1])
        if d is not None:
            ps[k + 1].addcmul_(Y[2], d[k])
    return Cs, ps


def attach(
    C: torch.Tensor, p: torch.Tensor, anchor: torch.Tensor, offset_M: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Poses of links fixed to joint frames, batch-last, rotations column-major.

    Args:
        C, p: (n + 1, 3, 3, B), (n + 1, 3, B) from `joint_frames`.
        anchor: (L,) shared or (L, B) per element, indices into the n + 1 frames.
        offset_M: (L, 4, 3) shared [R_C | p_C]ᵀ, or (L, 3, 4, B) per element [R_C | p_C].

    Returns:
        (L, 3, 3, B) rotations and (L, 3, B) origins.
    """
    B = C.shape[-1]
    if anchor.dim() == 1:
        Ca, pa = C[anchor], p[anchor]
    else:
        L = anchor.shape[0]
        Ca = torch.gather(C, 0, anchor[:, None, None, :].expand(L, 3, 3, B))
        pa = torch.gather(p, 0, anchor[:, None, :].expand(L, 3, B))
    L = Ca.shape[0]
    if offset_M.dim() == 3:
        Y = torch.bmm(offset_M, Ca.reshape(L, 3, 3 * B)).view(L, 4, 3, B)
    else:
        Y = offset_M[:, 0, :, None] * Ca[:, 0:1]
        Y.addcmul_(offset_M[:, 1, :, None], Ca[:, 1:2])
        Y.addcmul_(offset_M[:, 2, :, None], Ca[:, 2:3])
    return Y[:, 0:3], pa + Y[:, 3]


def point_jacobian(
    C: torch.Tensor, p: torch.Tensor, point: torch.Tensor, revolute: torch.Tensor | None = None
) -> torch.Tensor:
    """Geometric Jacobian of a point moving with the last joint frame, batch-last.

    Args:
        C, p: (n + 1, 3, 3, B), (n + 1, 3, B) joint frames (column-major rotations).
        point: (3, B) point in the base frame (the tool origin).
        revolute: None if every joint is revolute, else (n,) or (n, B) bool.

    Returns:
        (n, 6, B): per joint, [linear; angular] velocity per unit joint velocity.
    """
    z = C[1:, 2]  # (n, 3, B)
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


def to_pose(C: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Batch-last column-major (..., 3, 3, B) rotations and (..., 3, B) origins → (B, ..., 4, 4)."""
    lead = C.shape[:-3]
    B = C.shape[-1]
    T = C.new_zeros((B,) + lead + (4, 4))
    T[..., :3, :3] = C.movedim(-1, 0).transpose(-1, -2)
    T[..., :3, 3] = p.movedim(-1, 0)
    T[..., 3, 3] = 1
    return T
