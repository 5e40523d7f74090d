"""Obstacles per environment: boxes, spheres and cylinders padded to a fixed count K.

Different envs may hold different numbers of obstacles: every env has K slots and `valid`
says which are in use. Shapes are given in the robot base frame.

Size convention (`size[..., :]`, metres):
    box       (hx, hy, hz)        half-extents along the obstacle frame's axes
    sphere    (radius, 0, 0)      the pose's rotation is ignored
    cylinder  (radius, half_length, 0)   axis = obstacle frame z, centred at the origin
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Union

import torch

from tscli.kinematics import rotations
from tscli.errors import TaskspaceError

BOX, SPHERE, CYLINDER = 0, 1, 2
KIND_NAMES = {BOX: "box", SPHERE: "sphere", CYLINDER: "cylinder"}


class ObstacleError(TaskspaceError):
    """Obstacle tensors or specs are malformed (shape, kind, non-positive size)."""


@dataclass(frozen=True)
class Box:
    """A box: centre (m), half-extents (m), orientation as a unit quaternion (x, y, z, w)."""

    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Sphere:
    """A sphere: centre and radius (m)."""

    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Cylinder:
    """A cylinder along its local z: centre, radius, half-length (m), orientation (x, y, z, w)."""

    center: tuple[float, float, float]
    radius: float
    half_length: float
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


ObstacleSpec = Union[Box, Sphere, Cylinder]


@dataclass
class Obstacles:
    """A batch of obstacle sets, K slots per env.

    Attributes:
        kind: BOX, SPHERE or CYLINDER per slot (B, K) int64.
        pose: obstacle frame in the base frame (B, K, 4, 4).
        size: shape parameters, see the module docstring (B, K, 3).
        valid: slot in use (B, K) bool; unused slots are ignored everywhere.
    """

    kind: torch.Tensor
    pose: torch.Tensor
    size: torch.Tensor
    valid: torch.Tensor

    @property
    def batch(self) -> int:
        return self.kind.shape[0]

    @property
    def count(self) -> int:
        """K, the number of slots per env."""
        return self.kind.shape[1]

    @staticmethod
    def empty(batch: int, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32) -> "Obstacles":
        """No obstacles (K = 0) for `batch` envs."""
        return Obstacles(
            kind=torch.zeros(batch, 0, dtype=torch.int64, device=device),
            pose=torch.zeros(batch, 0, 4, 4, dtype=dtype, device=device),
            size=torch.zeros(batch, 0, 3, dtype=dtype, device=device),
            valid=torch.zeros(batch, 0, dtype=torch.bool, device=device),
        )

    @staticmethod
    def from_specs(
        scenes: Sequence[Sequence[ObstacleSpec]],
        count: int | None = None,
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
    ) -> "Obstacles":
        """Pack one list of specs per env into tensors with K = count (default: the longest list).

        This is a set-up helper (a Python loop over specs), not for the per-step hot path.
        """
        k = max((len(s) for s in scenes), default=0) if count is None else count
        batch = len(scenes)
        kind = torch.zeros(batch, k, dtype=torch.int64)
        pose = torch.eye(4, dtype=torch.float64).repeat(batch, k, 1, 1)
        size = torch.zeros(batch, k, 3, dtype=torch.float64)
        valid = torch.zeros(batch, k, dtype=torch.bool)
        for b, scene in enumerate(scenes):
            if len(scene) > k:
                raise ObstacleError(f"env {b} has {len(scene)} obstacles but count={k}; raise count")
            for i, spec in enumerate(scene):
                kind[b, i], pose[b, i], size[b, i] = _encode(spec, f"env {b} obstacle {i}")
                valid[b, i] = True
        return Obstacles(kind.to(device), pose.to(device, dtype), size.to(device, dtype), valid.to(device))

    @staticmethod
    def cat(parts: Sequence["Obstacles"], count: int | None = None) -> "Obstacles":
        """The batches of `parts` one after another, each padded with unused slots to K = count
        (default: the largest K of the parts)."""
        k = max(p.count for p in parts) if count is None else count

        def pad(p: "Obstacles") -> "Obstacles":
            extra = k - p.count
            if extra == 0:
                return p
            fill = Obstacles.empty(p.batch, p.kind.device, p.pose.dtype)
            eye = torch.eye(4, dtype=p.pose.dtype, device=p.pose.device).expand(p.batch, extra, 4, 4)
            return Obstacles(torch.cat([p.kind, fill.kind.new_zeros(p.batch, extra)], 1),
                             torch.cat([p.pose, eye], 1), torch.cat([p.size, p.size.new_zeros(p.batch, extra, 3)], 1),
                             torch.cat([p.valid, p.valid.new_zeros(p.batch, extra)], 1))

        padded = [pad(p) for p in parts]
        return Obstacles(*(torch.cat([getattr(p, name) for p in padded]) for name in ("kind", "pose", "size", "valid")))

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> "Obstacles":
        """A copy on another device / float dtype."""
        return Obstacles(
            self.kind.to(device),
            self.pose.to(device, dtype),
            self.size.to(device, dtype),
            self.valid.to(device),
        )

    def select(self, index: torch.Tensor) -> "Obstacles":
        """The obstacles of the envs `index` (E,) (a copy, batch E)."""
        return Obstacles(self.kind[index], self.pose[index], self.size[index], self.valid[index])

    def repeat(self, times: int, interleave: bool = False) -> "Obstacles":
        """The batch repeated `times` times (B → times·B): tiled (element t·B + b is env b), or
        with `interleave` each env `times` times in a row (element b·times + t is env b)."""
        rep = (lambda t: t.repeat_interleave(times, 0)) if interleave else (
            lambda t: t.repeat(times, *([1] * (t.dim() - 1))))
        return Obstacles(rep(self.kind), rep(self.pose), rep(self.size), rep(self.valid))

    def expand(self, batch: int) -> "Obstacles":
        """Broadcast a single obstacle set (B = 1) to `batch` envs (views, no copy)."""
        if self.batch == batch:
            return self
        if self.batch != 1:
            raise ObstacleError(f"obstacles have batch {self.batch}, expected 1 or {batch}")
        k = self.count
        return Obstacles(
            self.kind.expand(batch, k),
            self.pose.expand(batch, k, 4, 4),
            self.size.expand(batch, k, 3),
            self.valid.expand(batch, k),
        )

    def validate(self) -> None:
        """Raise ObstacleError when shapes, kinds or sizes are inconsistent."""
        b, k = self.kind.shape if self.kind.dim() == 2 else (None, None)
        if b is None:
            raise ObstacleError(f"kind must be (B, K), got {tuple(self.kind.shape)}")
        for name, t, shape in (("pose", self.pose, (b, k, 4, 4)), ("size", self.size, (b, k, 3)), ("valid", self.valid, (b, k))):
            if tuple(t.shape) != shape:
                raise ObstacleError(f"obstacles.{name} must be {shape}, got {tuple(t.shape)}")
        used = self.valid
        if ((self.kind < BOX) | (self.kind > CYLINDER))[used].any():
            raise ObstacleError("obstacles.kind must be 0 (box), 1 (sphere) or 2 (cylinder)")
        if not torch.isfinite(self.pose[used]).all() or not torch.isfinite(self.size[used]).all():
            raise ObstacleError("obstacles.pose / size contain NaN or infinite values")
        needed = torch.stack(
            (torch.ones_like(self.kind, dtype=torch.bool), self.kind != SPHERE, self.kind == BOX), dim=-1
        )
        if ((self.size <= 0) & needed & used.unsqueeze(-1)).any():
            raise ObstacleError("obstacle sizes must be > 0 (box half-extents, sphere radius, cylinder radius and half-length)")


def _encode(spec: ObstacleSpec, where: str) -> tuple[int, torch.Tensor, torch.Tensor]:
    pose = torch.eye(4, dtype=torch.float64)
    pose[:3, 3] = torch.tensor(spec.center, dtype=torch.float64)
    if isinstance(spec, Box):
        pose[:3, :3] = quat_to_matrix(spec.quat_xyzw, where)
        size = torch.tensor(spec.half_extents, dtype=torch.float64)
        kind = BOX
    elif isinstance(spec, Sphere):
        size = torch.tensor([spec.radius, 0.0, 0.0], dtype=torch.float64)
        kind = SPHERE
    elif isinstance(spec, Cylinder):
        pose[:3, :3] = quat_to_matrix(spec.quat_xyzw, where)
        size = torch.tensor([spec.radius, spec.half_length, 0.0], dtype=torch.float64)
        kind = CYLINDER
    else:
        raise ObstacleError(f"{where}: unknown obstacle type {type(spec).__name__}")
    needed = {BOX: 3, SPHERE: 1, CYLINDER: 2}[kind]
    if not (size[:needed] > 0).all():
        raise ObstacleError(f"{where}: {KIND_NAMES[kind]} sizes must be > 0, got {size[:needed].tolist()}")
    return kind, pose, size


def quat_to_matrix(quat_xyzw: Sequence[float], where: str = "quaternion") -> torch.Tensor:
    """Rotation matrix (3, 3) float64 of a quaternion (x, y, z, w); it is normalised first."""
    q = torch.tensor(quat_xyzw, dtype=torch.float64)
    n = torch.linalg.vector_norm(q)
    if q.shape != (4,) or not n > 1e-9:
        raise ObstacleError(f"{where}: quaternion must be 4 numbers (x, y, z, w) with non-zero norm")
    return rotations.quat_to_matrix(q)
