"""Fused batched forward kinematics and geometric Jacobian of a serial chain.

Maths. Every movable joint frame is re-expressed so that its axis is +z: with P_k a rotation
taking +z onto the URDF axis a_k, Rot(a_k, q) = P_k · Rz(q) · P_kᵀ. The constant factors
(fixed joints, origins, P_k, P_{k-1}ᵀ) are multiplied together once, in float64, into one
transform A_k = [a0 a1 a2 | p_A] per movable joint. With F_k = [R_k | p_k] the z-aligned frame
of joint k after its motion (F_0 = identity = base frame) and Y = R_k · [a0 a1 a1 −a0 a2 p_A]:

    R_{k+1}[:, 0:2] = cos q · Y[0:2] + sin q · Y[2:4],   R_{k+1}[:, 2] = Y4
    p_{k+1} = p_k + Y5                  (+ q · Y4 for a prismatic joint, with cos q = 1, sin q = 0)

so each joint costs one small matrix product and a few element-wise ops. A link fixed after
joint frame k has pose F_k · C_link with a constant C_link. The Jacobian of the tool origin p
uses z_k (third column of R_{k+1}) and o_k = p_{k+1}: revolute [z_k × (p − o_k); z_k],
prismatic [z_k; 0]; rows [linear; angular] in the base frame.

Layout. The kernels work *batch-last* and store rotations *column-major*: `C[j, i, b]` is
R_b[i, j], so `C[j]` (3, B) is the j-th axis of the frame, and a product R · A with a constant A
is one plain matrix product Mᵀ (6, 3) @ C.view(3, 3·B). Long contiguous inner dimensions let the
element-wise ops vectorise on CPU. The constant tensors are
either shared by the batch (`M`: (n, 6, 3), the Mᵀ) or given per batch element (`M`:
(n, 3, 6, B), for heterogeneous batches, see `MultiRobotKinematics`). `to_pose` converts to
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
    """(4, 4) constant joint transform → (3, 6) [a0 a1 a1 −a0 a2 p_A], the kernels' matmul form."""
    a0, a1, a2, p = A[:3, 0], A[:3, 1], A[:3, 2], A[:3, 3]
    return np.stack([a0, a1, a1, -a0, a2, p], axis=1)


@dataclass
class FusedChain:
    """Precomputed tensors of one serial chain (see the module docstring for the maths).

    Attributes:
        joint_tf: (n, 4, 4) A_k, the constant transform before movable joint k (float64 source).
        M_t: (n, 6, 3) [a0 a1 a1 −a0 a2 p_A]ᵀ of every A_k (shared-form `M` of the kernels).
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
                revolute.append(joint.kind != "prismatic")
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
        M = np.stack([joint_matrix(A) for A in tf]) if joint_tfs else np.zeros((0, 3, 6))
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


def joint_operands(M: torch.Tensor) -> list:
    """Per-joint views of the constant tensors, taken once so the FK loop does no indexing.

    M: (n, 6, 3) shared, or (n, 3, 6, B) per element. Returns, per joint, the (6, 3) matrix
    (shared) or the three (6, 1, B) rows (per element).
    """
    if M.dim() == 3:
        return list(M.unbind(0))
    return [tuple(row[:, None, :] for row in Mk.unbind(0)) for Mk in M.unbind(0)]


def joint_frames(
    q_t: torch.Tensor, M: torch.Tensor | list, revolute: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames F_0..F_n after the motion, batch-last, rotations column-major.

    Args:
        q_t: (n, B) joint positions (transposed).
        M: (n, 6, 3) shared Mᵀ, or (n, 3, 6, B) per element M (module docstring), or
            `joint_operands(M)` of either (faster: no per-call indexing).
        revolute: None if every joint is revolute, else (n,) or (n, B) bool.

    Returns:
        C: (n + 1, 3, 3, B) rotations (C[k, j] = axis j of frame k) and p: (n + 1, 3, B)
        origins; index 0 is the base frame.
    """
    n, B = q_t.shape
    ops = joint_operands(M) if isinstance(M, torch.Tensor) else M
    if revolute is None:
        qr, d = q_t, None
    else:
        rev = revolute if revolute.dim() == 2 else revolute[:, None].expand(n, B)
        zero = torch.zeros_like(q_t)
        qr = torch.where(rev, q_t, zero)
        d = torch.where(rev, zero, q_t).unbind(0)
    c = torch.cos(qr)[:, None, None, :].unbind(0)  # (1, 1, B) each, broadcast over 2 columns x 3 rows
    s = torch.sin(qr)[:, None, None, :].unbind(0)
    Cs = q_t.new_empty(n + 1, 3, 3, B)
    ps = q_t.new_empty(n + 1, 3, B)
    Cv, pv = Cs.unbind(0), ps.unbind(0)
    Cv[0].zero_()
    Cv[0].view(9, B)[0::4] = 1  # identity
    pv[0].zero_()
    for k in range(n):
        C = Cv[k]
        op = ops[k]
        if isinstance(op, torch.Tensor):
            Y = torch.mm(op, C.view(3, 3 * B)).view(6, 3, B)  # Y[j] = R m_j
        else:
            C0, C1, C2 = C.unbind(0)
            Y = op[0] * C0
            Y.addcmul_(op[1], C1)
            Y.addcmul_(op[2], C2)
        out = Cv[k + 1]
        torch.mul(Y[0:2], c[k], out=out[0:2])
        out[0:2].addcmul_(Y[2:4], s[k])
        out[2].copy_(Y[4])
        torch.add(pv[k], Y[5], out=pv[k + 1])
        if d is not None:
            pv[k + 1].addcmul_(Y[4], d[k])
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
    n, _, B = z.shape
    J = z.new_empty(n, 6, B)
    z0, z1, z2 = z.unbind(1)
    d0, d1, d2 = d.unbind(1)
    j0, j1, j2 = J[:, 0], J[:, 1], J[:, 2]
    torch.mul(z1, d2, out=j0).addcmul_(z2, d1, value=-1.0)  # z × d
    torch.mul(z2, d0, out=j1).addcmul_(z0, d2, value=-1.0)
    torch.mul(z0, d1, out=j2).addcmul_(z1, d0, value=-1.0)
    J[:, 3:] = z
    if revolute is not None:
        rev = (revolute if revolute.dim() == 2 else revolute[:, None].expand(n, B))[:, None, :]
        J[:, :3] = torch.where(rev, J[:, :3], z)
        J[:, 3:] = torch.where(rev, z, torch.zeros_like(z))
    return J


def to_pose(C: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Batch-last column-major (..., 3, 3, B) rotations and (..., 3, B) origins → (B, ..., 4, 4).

    The matrix is assembled batch-last (cheap strided copies) and transposed to batch-first once.
    """
    lead = C.shape[:-3]
    T = C.new_zeros(lead + (4, 4, C.shape[-1]))
    T[..., :3, :3, :] = C.transpose(-3, -2)
    T[..., :3, 3, :] = p
    T[..., 3, 3, :] = 1
    return T.movedim(-1, 0).contiguous()
