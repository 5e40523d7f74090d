"""The batched feasibility check: one call per batch of configurations, no loop over it.

Pipeline for B configurations with link poses (B, L, 4, 4) (tensors coordinates-first, see
`geometry`):
1. capsule segments to the base frame, (3, B, C) per end;
2. self pairs and tool-vs-link pairs: closed-form segment–segment distance minus radii;
3. capsules vs obstacles (B, C, K): a cheap lower bound for every pair (obstacle centre to
   segment, minus the radii); pairs below `distance_cutoff` are refined (spheres: closed form;
   boxes and cylinders: golden-section lower bound, see `geometry.segment_sdf_lower_bound`);
4. floor (lowest capsule point), workspace box (tool link origin), joint limits, IK residuals.
No distance is ever above the true capsule distance, so a collision of the capsule models,
which enclose the meshes, is never missed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from tscli.collision.config import FeasibilityConfig
from tscli.collision.geometry import (
    cylinder_core,
    dot,
    point_segment_distance,
    segment_sdf_lower_bound,
    segment_segment_distance,
)
from tscli.collision.errors import CollisionModelError
from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Obstacles
from tscli.collision.report import FeasibilityReport

if TYPE_CHECKING:
    from tscli.collision.model import CollisionModel

INF = float("inf")
assert (BOX, SPHERE, CYLINDER) == (0, 1, 2), "obstacle_distances derives 0/1 flags from these codes"
BIG = 1e9
"""Distance added to unused obstacle slots; row minima above BIG / 2 are reported as +inf."""
ROUNDING = 1e-4
"""Allowance (m) for float32 rounding in the expanded centre–segment bound."""


def check_feasibility(
    model: CollisionModel,
    link_poses: torch.Tensor,
    q: torch.Tensor | None = None,
    obstacles: Obstacles | None = None,
    position_error: torch.Tensor | None = None,
    angle_error: torch.Tensor | None = None,
) -> FeasibilityReport:
    """Flags and minimum distances for B configurations.

    Args:
        model: the robot's collision model.
        link_poses: frames of `model.link_names` in the base frame (B, L, 4, 4).
        q: joints (B, dof) for the joint-limit check; None → no violation reported.
        obstacles: per-env obstacles (B or 1, K); None → none.
        position_error, angle_error: IK residuals (B,) in m and rad; None → no IK failure.
    """
    cfg = model.config
    if link_poses.dim() != 4 or link_poses.shape[1:] != (len(model.link_names), 4, 4):
        raise CollisionModelError(
            f"link_poses must be (B, {len(model.link_names)}, 4, 4) over model.link_names, got {tuple(link_poses.shape)}"
        )
    link_poses = link_poses.to(model.dtype)
    batch = link_poses.shape[0]
    dev, dt = link_poses.device, link_poses.dtype

    a, b = capsule_segments(model, link_poses)  # (3, B, C) each
    radius = model.capsule_radius
    nr = model.num_robot_capsules

    # Self and tool-vs-link pairs in one call (fewer, larger ops), split afterwards.
    n_self = model.self_pairs.shape[0]
    pair_d = pair_distances(a, b, radius, model.all_pairs)
    self_d, tool_self_d = pair_d[:, :n_self], pair_d[:, n_self:]

    if obstacles is not None and obstacles.count > 0:
        obs_d = obstacle_distances(a, b, radius, obstacles.expand(batch).to(dev, dt), cfg)
        robot_obs = obs_d[:, :nr].flatten(1)
        tool_obs = obs_d[:, nr:].flatten(1)
        per_obstacle = obs_d.amin(dim=1)
        per_obstacle = per_obstacle.masked_fill(per_obstacle > 0.5 * BIG, INF)
    else:
        robot_obs = link_poses.new_zeros(batch, 0)
        tool_obs = link_poses.new_zeros(batch, 0)
        per_obstacle = link_poses.new_zeros(batch, 0)

    min_self = _row_min(self_d)
    min_obstacle = _row_min(robot_obs)
    min_tool = torch.minimum(_row_min(tool_obs), _row_min(tool_self_d))

    if cfg.floor_z is not None and model.floor_capsules.numel():
        idx = model.floor_capsules
        lowest = torch.minimum(a[2][:, idx], b[2][:, idx]) - radius[idx]
        min_floor = lowest.amin(dim=1) - cfg.floor_z
    else:
        min_floor = link_poses.new_full((batch,), INF)

    if cfg.workspace_lo is not None and cfg.workspace_hi is not None:
        tool_pos = link_poses[:, model.tool_link_index, :3, 3]
        lo = torch.tensor(cfg.workspace_lo, dtype=dt, device=dev)
        hi = torch.tensor(cfg.workspace_hi, dtype=dt, device=dev)
        workspace = ((tool_pos < lo) | (tool_pos > hi)).any(dim=1)
    else:
        workspace = torch.zeros(batch, dtype=torch.bool, device=dev)

    if q is not None and q.shape != (batch, model.lower.numel()):
        raise CollisionModelError(f"q must be (B, {model.lower.numel()}) = ({batch}, ...), got {tuple(q.shape)}")
    limits = joint_limit_flags(q, model.lower, model.upper, cfg, batch, dev)
    ik = ik_failure_flags(position_error, angle_error, cfg, batch, dev)
    return assemble_report(cfg, min_self, min_obstacle, min_tool, min_floor, workspace, limits, ik, per_obstacle)


def joint_limit_flags(q: torch.Tensor | None, lower: torch.Tensor, upper: torch.Tensor, cfg: FeasibilityConfig,
                      batch: int, device) -> torch.Tensor:
    """(B,) bool: a joint of q (B, n) beyond [lower, upper] (n,) or (B, n) by more than the
    tolerance; all False when q is None."""
    if q is None:
        return torch.zeros(batch, dtype=torch.bool, device=device)
    q = q.to(device, lower.dtype)
    tol = cfg.joint_limit_tol
    return ((q < lower - tol) | (q > upper + tol)).any(dim=1)


def ik_failure_flags(position_error: torch.Tensor | None, angle_error: torch.Tensor | None, cfg: FeasibilityConfig,
                     batch: int, device) -> torch.Tensor:
    """(B,) bool: an IK residual (B,) above its tolerance (no residual given: False)."""
    ik = torch.zeros(batch, dtype=torch.bool, device=device)
    if position_error is not None:
        ik = ik | (position_error.to(device).reshape(batch) > cfg.ik_position_tol)
    if angle_error is not None:
        ik = ik | (angle_error.to(device).reshape(batch) > cfg.ik_angle_tol)
    return ik


def assemble_report(cfg: FeasibilityConfig, min_self, min_obstacle, min_tool, min_floor, workspace, limits, ik,
                    per_obstacle, body_point=None) -> FeasibilityReport:
    """The report of minimum distances (B,) and flags: a distance below `cfg.margin` is a collision."""
    margin = cfg.margin
    return FeasibilityReport(
        self_collision=min_self < margin,
        obstacle_collision=min_obstacle < margin,
        tool_collision=min_tool < margin,
        workspace_violation=workspace,
        floor_violation=min_floor < margin,
        joint_limit_violation=limits,
        ik_failure=ik,
        min_self_distance=min_self,
        min_obstacle_distance=min_obstacle,
        min_tool_distance=min_tool,
        min_floor_distance=min_floor,
        obstacle_clearance=per_obstacle,
        obstacle_body_point=body_point,
    )


def capsule_segments(model: CollisionModel, link_poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Capsule segment ends in the base frame, each (3, B, C), from link poses (B, L, 4, 4)."""
    frames = link_poses[:, model.capsule_link, :3]  # (B, C, 3, 4)
    ends = torch.stack((model.capsule_p0, model.capsule_p1), dim=1)  # (C, 2, 3)
    world = torch.einsum("bcij,ckj->kibc", frames[..., :3], ends) + frames[..., 3].permute(2, 0, 1)
    return world[0], world[1]


def pair_distances(a: torch.Tensor, b: torch.Tensor, radius: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """Capsule–capsule distances (B, P) for index pairs (P, 2) of segments a, b (3, B, C)."""
    if pairs.numel() == 0:
        return a.new_zeros(a.shape[1], 0)
    i, j = pairs[:, 0], pairs[:, 1]
    return segment_segment_distance(a[:, :, i], b[:, :, i], a[:, :, j], b[:, :, j]) - (radius[i] + radius[j])


def obstacle_distances(
    a: torch.Tensor, b: torch.Tensor, radius: torch.Tensor, obstacles: Obstacles, cfg: FeasibilityConfig
) -> torch.Tensor:
    """Capsule–obstacle distances (B, C, K) for segments a, b (3, B, C); +inf for unused slots.

    radius: capsule radii (C,), or (B, C) per element (a `MultiRobotCollision` batch).

    Every pair first gets a cheap lower bound: distance from the obstacle centre to the capsule
    segment (`centre_segment_distance`) minus the capsule radius and the obstacle's bounding
    radius. Pairs whose bound is under max(distance_cutoff, margin) are refined: spheres by
    the closed-form point–segment distance, boxes and cylinders by the golden-section lower
    bound (exact up to its slack, always from below). The others keep their lower bound.
    """
    batch, ncap = a.shape[1:]
    k = obstacles.count
    size, pose = obstacles.size, obstacles.pose
    kf = obstacles.kind.to(a.dtype)
    sphere = kf * (2.0 - kf)  # 1 for SPHERE (1), 0 for BOX (0) and CYLINDER (2)
    cylinder = kf * (kf - 1.0) * 0.5  # 1 for CYLINDER only
    centre = pose[..., :3, 3].permute(2, 0, 1)  # (3, B, K)
    # Bounding radius (B, K): the radius for spheres, |half-extents| for boxes and
    # sqrt(r^2 + half_length^2) for cylinders (their third size entry is 0 by convention; a
    # non-zero one only makes the bound larger).
    full = torch.linalg.vector_norm(size, dim=-1)
    bound = torch.addcmul(full, sphere, size[..., 0] - full)
    unused = (~obstacles.valid).to(a.dtype) * BIG
    dist = centre_segment_distance(centre, a, b) - radius.unsqueeze(-1) + (unused - bound).unsqueeze(1)

    threshold = max(cfg.distance_cutoff, cfg.margin)
    sel = (dist < threshold).flatten().nonzero().squeeze(1)
    if sel.numel() == 0:
        return dist
    cap = sel // k  # flat (b, c) index
    obs = sel - cap * k + (cap // ncap) * k  # flat (b, k) index
    # One gather per side: segment ends (3, 2, N) and obstacle rows (17, N) =
    # rotation (9, row-major), centre (3), size (3), sphere, cylinder.
    ends = torch.stack((a, b), dim=1).reshape(3, 2, -1).index_select(2, cap)
    table = torch.cat(
        (pose[..., :3, :3].reshape(batch, k, 9), pose[..., :3, 3], size, sphere.unsqueeze(-1), cylinder.unsqueeze(-1)),
        dim=-1,
    )
    rows = table.reshape(batch * k, 17).index_select(0, obs).T
    rot, pos, sz, is_sphere, is_cyl = rows[:9].reshape(3, 3, -1), rows[9:12], rows[12:15], rows[15], rows[16]
    rel = ends - pos.unsqueeze(1)  # (3, 2, N)
    local = (rot.unsqueeze(2) * rel.unsqueeze(1)).sum(0)  # R^T (x - t): (3, 2, N)
    # Spheres: zero core, rounded by their radius. Boxes: half-extents. Cylinders: their core.
    core = torch.lerp(sz, cylinder_core(sz[0], sz[1]), is_cyl) * (1.0 - is_sphere)
    convex = segment_sdf_lower_bound(local[:, 0], local[:, 1], core, is_cyl, cfg.golden_iterations)
    exact_sphere = point_segment_distance(torch.zeros_like(pos), local[:, 0], local[:, 1]) - sz[0]
    d = torch.lerp(convex, exact_sphere, is_sphere)
    flat_radius = radius.repeat(batch) if radius.dim() == 1 else radius.reshape(-1)
    dist.view(-1)[sel] = d - flat_radius.index_select(0, cap)
    return dist


def centre_segment_distance(centre: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """A lower bound (B, C, K) of the distance from points centre (3, B, K) to segments a–b (3, B, C).

    Expanded in dot products on (B, C, K) rows, which avoids building (3, B, C, K) tensors;
    the float rounding of the expansion (about 1e-7 m^2 on squared distances of ~1 m scenes) is
    covered by subtracting ROUNDING, so the value stays a lower bound.
    """
    d = b - a
    dd = dot(d, d).clamp_min(1e-12).unsqueeze(-1)  # (B, C, 1)
    pd = sum(d[i].unsqueeze(-1) * centre[i].unsqueeze(1) for i in range(3))  # p.d  (B, C, K)
    pa = sum(a[i].unsqueeze(-1) * centre[i].unsqueeze(1) for i in range(3))  # p.a
    ad = dot(a, d).unsqueeze(-1)
    aa = dot(a, a).unsqueeze(-1)
    pp = dot(centre, centre).unsqueeze(1)
    apd = pd - ad  # (p - a).d
    s = (apd / dd).clamp_(0.0, 1.0)
    sq = (pp + aa - 2.0 * pa) - s * (2.0 * apd - s * dd)  # |p - a - s d|^2
    return sq.clamp_min_(0.0).sqrt_() - ROUNDING


def _row_min(d: torch.Tensor) -> torch.Tensor:
    """Min over dim 1 of (B, N); +inf where N = 0 or only unused obstacle slots remain."""
    if d.shape[1] == 0:
        return d.new_full((d.shape[0],), INF)
    m = d.amin(dim=1)
    return m.masked_fill(m > 0.5 * BIG, INF)
