"""`MultiRobotKinematics`: one batch whose elements are different robots.

Each batch element b runs robot `robot_index[b]`. Joint vectors are padded to the largest dof
`n = max(dof_r)`: element b uses joints `[:dofs[b]]` and `joint_mask[b]` is False for the
padding. Padded joints are identity joints with limits [0, 0]; their Jacobian columns are zero,
so IK never moves them. Link poses are padded the same way to the largest link count L, with
`link_mask` (B, L) marking real links; robot r's link names are `kinematics[r].link_names`.

Instead of a Python loop over robots, the constant chain tensors of every robot are gathered
once per element (`set_robot_index`), and one fused pass (`tscli.kinematics.fused`, per-element
form) serves the whole batch: no loop over envs, no loop over robots.

The solvers use the batch-last methods (`fk_jacobian_t(q_t, index)`, `*_t` attributes);
`fk`, `fk_and_jacobian`, `jacobian`, `link_poses` are the batch-first API.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from tscli.kinematics.fused import attach, joint_frames, joint_matrix, joint_operands, point_jacobian, to_pose
from tscli.kinematics.kinematics import Kinematics
from tscli.kinematics.urdf_chain import KinematicsError


class MultiRobotKinematics:
    """Kinematics of a heterogeneous batch (see the module docstring).

    Attributes:
        kinematics: the robots, indexed by robot id number r.
        names: robot names, same order.
        dof: padded joint count n = max over robots.
        dtype: float dtype (all robots share it).
        robot_index: (B,) long, robot of each batch element.
        dofs: (B,) long, real joint count of each element.
        joint_mask: (B, n) bool, True for real joints.
        lower, upper, velocity: (B, n) limits per element (padding: 0, 0, 1).
        lower_t, upper_t, velocity_t, joint_mask_t: the same, transposed (n, B), for the solvers.
        link_mask: (B, L) bool, True for real links.
    """

    def __init__(self, kinematics: Sequence[Kinematics], robot_index: torch.Tensor | Sequence[int] | None = None):
        if not kinematics:
            raise KinematicsError("MultiRobotKinematics needs at least one robot")
        dtypes = {k.dtype for k in kinematics}
        if len(dtypes) != 1:
            raise KinematicsError(f"all robots must share one dtype, got {sorted(map(str, dtypes))}")
        self.kinematics = list(kinematics)
        self.names = [k.name for k in kinematics]
        self.dtype = kinematics[0].dtype
        self.dof = max(k.dof for k in kinematics)
        self.n_links = max(len(k.link_names) for k in kinematics)
        n, L, dt = self.dof, self.n_links, self.dtype
        identity_M = torch.tensor(joint_matrix(np.eye(4)), dtype=dt)  # (3, 6)
        M, rev, mask, lo, hi, vel = [], [], [], [], [], []
        anchors, offsets, lmask, tip_anchor, tip_offset = [], [], [], [], []
        for k in kinematics:
            pad = n - k.dof
            M.append(torch.cat([k.fused.M_t.transpose(1, 2), identity_M.expand(pad, 3, 6)]))
            rev.append(torch.cat([k.fused.revolute, torch.ones(pad, dtype=torch.bool)]))
            mask.append(torch.cat([torch.ones(k.dof, dtype=torch.bool), torch.zeros(pad, dtype=torch.bool)]))
            lo.append(torch.cat([k.lower, torch.zeros(pad, dtype=dt)]))
            hi.append(torch.cat([k.upper, torch.zeros(pad, dtype=dt)]))
            vel.append(torch.cat([k.velocity, torch.ones(pad, dtype=dt)]))
            nl = len(k.link_names)
            off = k.fused.link_offset[:, :3, :]  # (nl, 3, 4)
            anchors.append(torch.cat([k.fused.link_anchor, torch.zeros(L - nl, dtype=torch.long)]))
            offsets.append(torch.cat([off, torch.eye(4, dtype=dt)[:3].expand(L - nl, 3, 4)]))
            lmask.append(torch.arange(L) < nl)
            tip_anchor.append(int(k.fused.link_anchor[k.fused.tip_index]))
            tip_offset.append(off[k.fused.tip_index])
        self._M = torch.stack(M)  # (R, n, 3, 6)
        self._revolute = torch.stack(rev)  # (R, n)
        self._has_prismatic = any(k.fused.has_prismatic for k in kinematics)
        self._mask = torch.stack(mask)
        self._lower, self._upper, self._velocity = torch.stack(lo), torch.stack(hi), torch.stack(vel)
        self._dofs = torch.tensor([k.dof for k in kinematics])
        self._padded = any(k.dof < self.dof for k in kinematics)
        self._link_anchor = torch.stack(anchors)  # (R, L)
        self._link_offset = torch.stack(offsets)  # (R, L, 3, 4)
        self._link_mask = torch.stack(lmask)
        self._tip_anchor = torch.tensor(tip_anchor)
        self._tip_offset = torch.stack(tip_offset)  # (R, 3, 4)
        self.set_robot_index(torch.zeros(1, dtype=torch.long) if robot_index is None else robot_index)

    def set_robot_index(self, robot_index: torch.Tensor | Sequence[int]) -> None:
        """Choose the robot of every batch element: (B,) long in [0, len(kinematics))."""
        idx = torch.as_tensor(robot_index, dtype=torch.long)
        if idx.dim() != 1 or (idx.numel() and (idx.min() < 0 or idx.max() >= len(self.kinematics))):
            raise KinematicsError(f"robot_index must be a (B,) tensor of ints in [0, {len(self.kinematics)})")
        self.robot_index = idx
        self.batch = idx.numel()
        self.M = self._M[idx].permute(1, 2, 3, 0).contiguous()  # (n, 3, 6, B)
        self.revolute_t = self._revolute[idx].T.contiguous() if self._has_prismatic else None  # (n, B)
        self.joint_mask = self._mask[idx]
        self._mask_t = self.joint_mask.T.to(self.dtype)[:, None, :]  # (n, 1, B)
        self.lower, self.upper, self.velocity = self._lower[idx], self._upper[idx], self._velocity[idx]
        self.dofs = self._dofs[idx]
        self.link_anchor_t = self._link_anchor[idx].T.contiguous()  # (L, B)
        self.link_offset_t = self._link_offset[idx].permute(1, 2, 3, 0).contiguous()  # (L, 3, 4, B)
        self.link_mask = self._link_mask[idx]
        self.tip_anchor_t = self._tip_anchor[idx][None]  # (1, B)
        self.tip_offset_t = self._tip_offset[idx].permute(1, 2, 0)[None].contiguous()  # (1, 3, 4, B)
        self.lower_t, self.upper_t = self.lower.T.contiguous(), self.upper.T.contiguous()  # (n, B)
        self.velocity_t, self.joint_mask_t = self.velocity.T.contiguous(), self.joint_mask.T.contiguous()
        self._ops = joint_operands(self.M)
        anchors = self.tip_anchor_t.unique()
        self._tip_common = int(anchors[0]) if anchors.numel() == 1 else None

    # ---------------------------------------------------------------- batch-last kernels
    def _check(self, q: torch.Tensor) -> torch.Tensor:
        if q.dim() != 2 or q.shape != (self.batch, self.dof):
            raise ValueError(f"expected joints of shape ({self.batch}, {self.dof}), got {tuple(q.shape)}")
        return q.to(self.dtype)

    def frames_t(self, q_t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(n, B) → R (n + 1, 3, 3, B), p (n + 1, 3, B) joint frames of every element."""
        return joint_frames(q_t, self.M, self.revolute_t)

    def tip_t(self, C: torch.Tensor, p: torch.Tensor, index: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Tool pose of every element (or of elements `index`), batch-last: (3, 3, B), (3, B)."""
        offset = self.tip_offset_t if index is None else self.tip_offset_t[..., index]
        if self._tip_common is not None:
            Ca, pa = C[self._tip_common], p[self._tip_common]
            o0, o1, o2 = (row[:, None, :] for row in offset[0].unbind(0))  # (4, 1, B) each
            Ca0, Ca1, Ca2 = Ca.unbind(0)
            Y = o0 * Ca0
            Y.addcmul_(o1, Ca1)
            Y.addcmul_(o2, Ca2)
            return Y[0:3], pa + Y[3]
        anchor = self.tip_anchor_t if index is None else self.tip_anchor_t[:, index]
        Rt, pt = attach(C, p, anchor, offset)
        return Rt[0], pt[0]

    def fk_jacobian_t(
        self, q_t: torch.Tensor, index: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(n, K) → tool rotation (3, 3, K), position (3, K) and Jacobian (n, 6, K), zero for padding.

        index: None (K = B, the whole batch) or (K,) long, the batch elements q_t belongs to.
        """
        ops, rev, mask = self._ops, self.revolute_t, self._mask_t
        if index is not None:
            ops, mask = joint_operands(self.M[..., index]), mask[..., index]
            rev = rev[:, index] if rev is not None else None
        C, p = joint_frames(q_t, ops, rev)
        Ct, pt = self.tip_t(C, p, index)
        J = point_jacobian(C, p, pt, rev)
        if self._padded:
            J = J * mask
        return Ct, pt, J

    # ---------------------------------------------------------------- batch-first API
    def fk(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) padded joints → (B, 4, 4) tool poses."""
        R, p = self.frames_t(self._check(q).T)
        return to_pose(*self.tip_t(R, p))

    def fk_and_jacobian(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, n) → tool poses (B, 4, 4) and Jacobians (B, 6, n) (zero columns for padding)."""
        Rt, pt, J = self.fk_jacobian_t(self._check(q).T)
        return to_pose(Rt, pt), J.permute(2, 1, 0)

    def jacobian(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) → (B, 6, n) tool Jacobians."""
        return self.fk_and_jacobian(q)[1]

    def link_poses(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) → (B, L, 4, 4) link poses; entry l of element b is link
        `kinematics[robot_index[b]].link_names[l]` where `link_mask[b, l]` (identity-offset padding else)."""
        R, p = self.frames_t(self._check(q).T)
        return to_pose(*attach(R, p, self.link_anchor_t, self.link_offset_t))


    def link_index(self, robot: int, names) -> list[int]:
        """Indices into the L axis of `link_poses` of robot `robot`'s links `names`."""
        return self.kinematics[robot].link_index(names)

    def pad_joints(self, q: torch.Tensor, robot: int) -> torch.Tensor:
        """(B, dof_r) joints of robot r → (B, n) padded with zeros."""
        out = q.new_zeros(q.shape[0], self.dof)
        out[:, : q.shape[1]] = q
        return out

    def within_limits(self, q: torch.Tensor, tol: float = 0.0) -> torch.Tensor:
        """(B, n) → (B,) bool, every real joint inside its limits (± tol)."""
        ok = (q >= self.lower - tol) & (q <= self.upper + tol)
        return (ok | ~self.joint_mask).all(dim=-1)
