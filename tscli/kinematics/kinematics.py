"""`Kinematics`: batched FK, link poses, Jacobian and joint limits of one robot.

Build it from a robot pack (`Kinematics.from_pack(pack)`, chain base_link → tool_link, limits
and velocities from robot.toml) or from any URDF (`Kinematics.from_urdf(path, base, tip)`,
limits from the URDF). The maths is the fused kernel of `tscli.kinematics.fused`, built from the
URDF in float64 and cast to the requested dtype (float32 for speed, float64 for checks).
`pk_chain()` gives the equivalent pytorch-kinematics chain, used as reference and baseline.

Shapes: q (B, n); poses (B, 4, 4) homogeneous transforms in the base frame; Jacobian (B, 6, n)
with rows [linear; angular] in the base frame, for the tool frame origin. `link_poses(q)` gives
(B, L, 4, 4) over `link_names` (every frame the chain determines: path links plus links fixed to
them, e.g. `flange`, `tool0`, `base`); `link_index(names)` maps pack link names to L indices.

The `*_t` methods are the batch-last forms the IK solvers use (q_t (n, B), column-major
rotations (3, 3, B), see `tscli.kinematics.fused`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Sequence

import torch

from tscli.kinematics.fused import FusedChain, attach, joint_frames, joint_operands, point_jacobian, to_pose
from tscli.kinematics.urdf_chain import ChainSpec, KinematicsError, joint_limits, pk_urdf_text, read_chain

if TYPE_CHECKING:
    from tscli.robots.pack import RobotPack


class Kinematics:
    """Kinematics of the serial chain base_link → tip_link of one robot.

    Attributes:
        name: robot id (pack id, or the URDF file stem).
        urdf: URDF path.
        base_link, tip_link: chain ends; poses are tip_link in base_link.
        dof: number of movable joints n.
        joint_names: movable joints, chain (URDF) order.
        lower, upper: (n,) position limits (rad, m); never wrapped.
        velocity: (n,) velocity limits (rad/s, m/s).
        revolute: (n,) bool, False for prismatic joints.
        link_names: every link frame the chain determines (path links and links fixed to them).
        dtype: float dtype of all tensors.
        fused: the precomputed `FusedChain`.
        spec: the float64 `ChainSpec` read from the URDF.
    """

    def __init__(
        self,
        spec: ChainSpec,
        urdf: Path,
        lower: Sequence[float],
        upper: Sequence[float],
        velocity: Sequence[float],
        dtype: torch.dtype = torch.float32,
        name: str = "",
    ):
        self.spec = spec
        self.urdf = Path(urdf)
        self.name = name or self.urdf.stem
        self.base_link = spec.base_link
        self.tip_link = spec.tip_link
        self.dtype = dtype
        self.fused = FusedChain.from_spec(spec, dtype=dtype)
        self.joint_names = tuple(j.name for j in spec.movable_joints)
        self.dof = len(self.joint_names)
        self.lower = torch.tensor(list(lower), dtype=dtype)
        self.upper = torch.tensor(list(upper), dtype=dtype)
        self.velocity = torch.tensor(list(velocity), dtype=dtype)
        self.revolute = self.fused.revolute.clone()
        self.link_names = spec.link_names
        self._revolute_arg = self.fused.revolute if self.fused.has_prismatic else None
        self._ops = joint_operands(self.fused.M_t)
        self._pk_chain = None
        for t, what in ((self.lower, "lower"), (self.upper, "upper"), (self.velocity, "velocity")):
            if t.shape != (self.dof,):
                raise KinematicsError(f"{self.urdf}: {what} limits have {t.numel()} entries, the chain has {self.dof} joints")

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_urdf(cls, urdf: str | Path, base_link: str, tip_link: str, dtype: torch.dtype = torch.float32) -> "Kinematics":
        """Chain base_link → tip_link of a URDF, with the URDF's limits."""
        spec = read_chain(urdf, base_link, tip_link)
        limits = [joint_limits(j) for j in spec.movable_joints]
        return cls(spec, Path(urdf), [lim[0] for lim in limits], [lim[1] for lim in limits],
                   [lim[2] for lim in limits], dtype=dtype)

    @classmethod
    def from_pack(cls, pack: "RobotPack", tool_link: str | None = None, dtype: torch.dtype = torch.float32) -> "Kinematics":
        """Chain pack.base_link → tool_link (default pack.tool_link), limits from robot.toml.

        tool_link may be any link of the URDF below base_link; a link above the last joint gives
        a shorter chain whose joints are the first joints of the pack.
        """
        tip = tool_link or pack.tool_link
        spec = read_chain(pack.urdf, pack.base_link, tip)
        index = {name: i for i, name in enumerate(pack.joint_names)}
        lower, upper, velocity = [], [], []
        for joint in spec.movable_joints:
            if joint.name not in index:
                raise KinematicsError(
                    f"{pack.root / 'robot.toml'}: joint {joint.name!r} on the chain {pack.base_link} → {tip} "
                    f"is not in joints.names; add it or pick another link"
                )
            i = index[joint.name]
            lower.append(pack.lower[i])
            upper.append(pack.upper[i])
            velocity.append(pack.velocity[i])
        return cls(spec, pack.urdf, lower, upper, velocity, dtype=dtype, name=pack.id)

    def to(self, dtype: torch.dtype) -> "Kinematics":
        """The same chain with tensors in another dtype (rebuilt from float64)."""
        return Kinematics(self.spec, self.urdf, self.lower.double().tolist(), self.upper.double().tolist(),
                          self.velocity.double().tolist(), dtype=dtype, name=self.name)

    # ---------------------------------------------------------------- kinematics
    def _q(self, q: torch.Tensor) -> torch.Tensor:
        if q.dim() != 2 or q.shape[1] != self.dof:
            raise ValueError(f"{self.name}: expected joints of shape (B, {self.dof}), got {tuple(q.shape)}")
        return q.to(self.dtype)

    def frames_t(self, q_t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Batch-last joint frames: (n, B) → R (n + 1, 3, 3, B), p (n + 1, 3, B) (see `fused`)."""
        return joint_frames(q_t, self._ops, self._revolute_arg)

    def tip_t(self, R: torch.Tensor, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Batch-last tool pose from the joint frames: (3, 3, B), (3, B)."""
        k = self.fused.tip_index
        Rt, pt = attach(R, p, self.fused.link_anchor[k : k + 1], self.fused.link_M_t[k : k + 1])
        return Rt[0], pt[0]

    def fk_jacobian_t(
        self, q_t: torch.Tensor, index: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Batch-last tool pose and Jacobian: (n, B) → R (3, 3, B), p (3, B), J (n, 6, B).

        index: ignored (all elements share the chain); the signature matches
        `MultiRobotKinematics.fk_jacobian_t`, whose solvers pass the batch elements of q_t.
        """
        R, p = self.frames_t(q_t)
        Rt, pt = self.tip_t(R, p)
        return Rt, pt, point_jacobian(R, p, pt, self._revolute_arg)

    def fk(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) joints → (B, 4, 4) tool (tip_link) pose in the base frame."""
        R, p = self.frames_t(self._q(q).T)
        return to_pose(*self.tip_t(R, p))

    def link_poses(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) joints → (B, L, 4, 4) poses of every frame in `link_names`."""
        R, p = self.frames_t(self._q(q).T)
        return to_pose(*attach(R, p, self.fused.link_anchor, self.fused.link_M_t))

    def fk_and_jacobian(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, n) joints → tool pose (B, 4, 4) and its geometric Jacobian (B, 6, n)."""
        Rt, pt, J = self.fk_jacobian_t(self._q(q).T)
        return to_pose(Rt, pt), J.permute(2, 1, 0)

    def jacobian(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) joints → (B, 6, n) geometric Jacobian of the tool frame, rows [linear; angular]."""
        return self.fk_and_jacobian(q)[1]

    # ---------------------------------------------------------------- limits and names
    def link_index(self, names: Iterable[str]) -> list[int]:
        """Indices into `link_names` (and the L axis of `link_poses`) of the given links."""
        out = []
        for name in names:
            if name not in self.link_names:
                raise KinematicsError(
                    f"{self.urdf}: link {name!r} is not on the chain {self.base_link} → {self.tip_link}; "
                    f"links: {', '.join(self.link_names)}"
                )
            out.append(self.link_names.index(name))
        return out

    def within_limits(self, q: torch.Tensor, tol: float = 0.0) -> torch.Tensor:
        """(B, n) → (B,) bool, every joint inside [lower − tol, upper + tol]."""
        return ((q >= self.lower - tol) & (q <= self.upper + tol)).all(dim=-1)

    def clamp(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) joints clamped into the position limits."""
        return torch.maximum(torch.minimum(q, self.upper), self.lower)

    def sampling_bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Finite (n,) bounds for random sampling: the limits, with ±π for unlimited revolute joints."""
        lo = torch.where(torch.isfinite(self.lower), self.lower, torch.full_like(self.lower, -math.pi))
        hi = torch.where(torch.isfinite(self.upper), self.upper, torch.full_like(self.upper, math.pi))
        return lo, hi

    def random_q(self, batch: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(batch, n) joints uniform inside the (sampling) limits."""
        lo, hi = self.sampling_bounds()
        u = torch.rand(batch, self.dof, generator=generator, dtype=self.dtype)
        return lo + u * (hi - lo)

    def pk_chain(self):
        """The same chain as a pytorch-kinematics `SerialChain` (same dtype), for reference and baselines."""
        if self._pk_chain is None:
            import pytorch_kinematics as pk

            text = pk_urdf_text(self.urdf)
            chain = pk.build_serial_chain_from_urdf(text.encode(), self.tip_link, self.base_link)
            self._pk_chain = chain.to(dtype=self.dtype)
        return self._pk_chain

    def __repr__(self) -> str:
        return f"Kinematics({self.name!r}, {self.base_link} → {self.tip_link}, dof={self.dof}, dtype={self.dtype})"
