"""Random configurations and random obstacle scenes, for validation and benchmarks."""

from __future__ import annotations

import torch

from tscli.kinematics import rotations
from tscli.collision.obstacles import CYLINDER, SPHERE, Obstacles
from tscli.robots.pack import RobotPack


def random_configurations(pack: RobotPack, batch: int, generator: torch.Generator, dtype=torch.float64) -> torch.Tensor:
    """Joints drawn uniformly inside the limits (B, dof)."""
    lo = torch.tensor(pack.lower, dtype=dtype)
    hi = torch.tensor(pack.upper, dtype=dtype)
    return lo + (hi - lo) * torch.rand(batch, pack.dof, generator=generator, dtype=dtype)


def random_obstacles(
    batch: int,
    count: int,
    generator: torch.Generator,
    reach: float,
    centre_z: float,
    min_count: int | None = None,
    size_range: tuple[float, float] = (0.02, 0.12),
    dtype: torch.dtype = torch.float32,
) -> Obstacles:
    """Mixed boxes, spheres and cylinders placed within `reach` of (0, 0, centre_z).

    Each env gets between `min_count` (default: count) and `count` valid obstacles, each of a
    random kind, size in `size_range` (half-extents, radii, half-lengths; m), position
    uniform in the ball of radius `reach` around the shoulder (kept above z = 0) and random
    orientation. Returns Obstacles with K = count.
    """
    g = generator
    f64 = torch.float64
    kind = torch.randint(0, 3, (batch, count), generator=g)
    lo, hi = size_range
    size = lo + (hi - lo) * torch.rand(batch, count, 3, generator=g, dtype=f64)
    size[..., 2] = torch.where(kind == CYLINDER, 0.0, size[..., 2])
    size[..., 1:] = torch.where((kind == SPHERE).unsqueeze(-1), 0.0, size[..., 1:])
    direction = torch.randn(batch, count, 3, generator=g, dtype=f64)
    direction = direction / torch.linalg.vector_norm(direction, dim=-1, keepdim=True)
    radius = reach * torch.rand(batch, count, generator=g, dtype=f64) ** (1.0 / 3.0)
    centre = direction * radius.unsqueeze(-1)
    centre[..., 2] = (centre[..., 2] + centre_z).clamp_min(0.0)
    quat = torch.randn(batch, count, 4, generator=g, dtype=f64)
    pose = torch.eye(4, dtype=f64).repeat(batch, count, 1, 1)
    pose[..., :3, :3] = rotations.quat_to_matrix(quat)
    pose[..., :3, 3] = centre
    first = count if min_count is None else min_count
    n_valid = torch.randint(first, count + 1, (batch, 1), generator=g)
    valid = torch.arange(count).unsqueeze(0) < n_valid
    return Obstacles(kind=kind, pose=pose.to(dtype), size=size.to(dtype), valid=valid)
