"""The batched feasibility check: one call per batch of configurations, no loop over it.

Pipeline for B configurations with link poses (B, L, 4, 4):
1. capsule segments to the base frame (B, C, 3) x 2;
2. self pairs and tool-vs-link pairs: closed-form segment–segment distance minus radii;
3. capsules vs obstacles (B, C, K): a bounding-sphere lower bound for every pair; pairs below
   `distance_cutoff` are refined exactly (spheres: point–segment closed form; boxes and
   cylinders: golden-section lower bound, see `geometry.segment_sdf_lower_bound`);
4. floor (lowest capsule point), workspace box (tool link origin), joint limits, IK residuals.
All distances are never above the true capsule distances, so a collision of the capsule
models, which enclose the meshes, is never missed.
"""

from __future__ import annotations

import torch

from tscli.collision.config import FeasibilityConfig
from tscli.collision.geometry import (
    cylinder_core,
    point_segment_distance,
    segment_sdf_lower_bound,
    segment_segment_distance,
)
from tscli.collision.model import CollisionModel, CollisionModelError
from tscli.collision.obstacles import CYLINDER, SPHERE, Obstacles
from tscli.collision.report import FeasibilityReport

INF = float("inf")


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
    margin = cfg.margin

    a, b = capsule_segments(model, link_poses)
    radius = model.capsule_radius
    nr = model.num_robot_capsules

    # Self and tool-vs-link pairs in one call (fewer, larger ops), split afterwards.
    pair_d = pair_distances(a, b, radius, torch.cat((model.self_pairs, model.tool_pairs)))
    self_d, tool_self_d = pair_d[:, : model.self_pairs.shape[0]], pair_d[:, model.self_pairs.shape[0] :]

    if obstacles is not None and obstacles.count > 0:
        obs_d = obstacle_distances(a, b, radius, obstacles.expand(batch).to(dev, dt), cfg)
        robot_obs = obs_d[:, :nr].flatten(1)
        tool_obs = obs_d[:, nr:].flatten(1)
    else:
        robot_obs = link_poses.new_zeros(batch, 0)
        tool_obs = link_poses.new_zeros(batch, 0)

    min_self = _row_min(self_d)
    min_obstacle = _row_min(robot_obs)
    min_tool = torch.minimum(_row_min(tool_obs), _row_min(tool_self_d))

    if cfg.floor_z is not None and model.floor_capsules.numel():
        fa, fb = a[:, model.floor_capsules, 2], b[:, model.floor_capsules, 2]
        lowest = torch.minimum(fa, fb) - radius[model.floor_capsules]
        min_floor = lowest.amin(dim=1) - cfg.floor_z
    else:
        min_floor = link_poses.new_full((batch,), INF)

    no = torch.zeros(batch, dtype=torch.bool, device=dev)
    if cfg.workspace_lo is not None and cfg.workspace_hi is not None:
        tool_pos = link_poses[:, model.tool_link_index, :3, 3]
        lo = torch.tensor(cfg.workspace_lo, dtype=dt, device=dev)
        hi = torch.tensor(cfg.workspace_hi, dtype=dt, device=dev)
        workspace = ((tool_pos < lo) | (tool_pos > hi)).any(dim=1)
    else:
        workspace = no

    if q is not None:
        if q.shape != (batch, model.lower.numel()):
            raise CollisionModelError(f"q must be (B, {model.lower.numel()}) = ({batch}, ...), got {tuple(q.shape)}")
        q = q.to(dev, dt)
        tol = cfg.joint_limit_tol
        limits = ((q < model.lower - tol) | (q > model.upper + tol)).any(dim=1)
    else:
        limits = no

    ik = no
    if position_error is not None:
        ik = ik | (position_error.to(dev).reshape(batch) > cfg.ik_position_tol)
    if angle_error is not None:
        ik = ik | (angle_error.to(dev).reshape(batch) > cfg.ik_angle_tol)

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
    )


def capsule_segments(model: CollisionModel, link_poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Capsule segment ends in the base frame, each (B, C, 3), from link poses (B, L, 4, 4)."""
    frames = link_poses[:, model.capsule_link, :3]  # (B, C, 3, 4)
    ends = torch.stack((model.capsule_p0, model.capsule_p1), dim=1)  # (C, 2, 3)
    world = torch.einsum("bcij,ckj->bcki", frames[..., :3], ends) + frames[..., 3].unsqueeze(2)
    return world[:, :, 0], world[:, :, 1]


def pair_distances(a: torch.Tensor, b: torch.Tensor, radius: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """Capsule–capsule distances (B, P) for index pairs (P, 2) of segments a, b (B, C, 3)."""
    if pairs.numel() == 0:
        return a.new_zeros(a.shape[0], 0)
    i, j = pairs[:, 0], pairs[:, 1]
    return segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j]) - radius[i] - radius[j]


def obstacle_distances(
    a: torch.Tensor, b: torch.Tensor, radius: torch.Tensor, obstacles: Obstacles, cfg: FeasibilityConfig
) -> torch.Tensor:
    """Capsule–obstacle distances (B, C, K) for segments a, b (B, C, 3); +inf for unused slots.

    Every pair first gets the distance from the obstacle centre to the capsule segment, minus
    the capsule radius and the obstacle's bounding radius: exact for spheres, a lower bound for
    boxes and cylinders. Boxes and cylinders whose bound is under max(distance_cutoff, margin)
    are refined by the golden-section lower bound (exact up to its slack, always from below).
    """
    batch, ncap = a.shape[:2]
    k = obstacles.count
    kind, size, valid, pose = obstacles.kind, obstacles.size, obstacles.valid, obstacles.pose
    o_pos = pose[..., :3, 3]
    is_sphere = kind == SPHERE
    # Bounding radius (B, K): the radius for spheres, |half-extents| for boxes and
    # sqrt(r^2 + half_length^2) for cylinders (their third size entry is 0 by convention; a
    # non-zero one only makes the bound larger).
    bound = torch.where(is_sphere, size[..., 0], torch.linalg.vector_norm(size, dim=-1))
    dist = centre_segment_distance(o_pos, a, b) - radius.unsqueeze(-1) - bound.unsqueeze(1)  # (B, C, K)
    dist = dist.masked_fill(~valid.unsqueeze(1), INF)

    refine = (dist < max(cfg.distance_cutoff, cfg.margin)) & ~is_sphere.unsqueeze(1)
    sel = refine.flatten().nonzero().squeeze(1)
    if sel.numel() == 0:
        return dist
    cap = sel // k  # flat (b, c) index
    obs = sel - cap * k + (cap // ncap) * k  # flat (b, k) index
    pos = o_pos.reshape(-1, 3).index_select(0, obs)
    rot = pose[..., :3, :3].reshape(-1, 3, 3).index_select(0, obs)
    ends = torch.stack((a.reshape(-1, 3).index_select(0, cap), b.reshape(-1, 3).index_select(0, cap)), dim=1)
    local = torch.bmm(ends - pos.unsqueeze(1), rot)  # R^T (x - t), (N, 2, 3)
    sz = size.reshape(-1, 3).index_select(0, obs)
    is_cyl = (kind == CYLINDER).reshape(-1, 1).index_select(0, obs)
    core = torch.where(is_cyl, cylinder_core(sz[:, 0], sz[:, 1]), sz)
    d = segment_sdf_lower_bound(local[:, 0], local[:, 1], core, is_cyl, cfg.golden_iterations)
    dist.view(-1)[sel] = d - radius.repeat(batch).index_select(0, cap)
    return dist


def centre_segment_distance(centres: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Distances (B, C, K) from points (B, K, 3) to every segment a–b (B, C, 3).

    Expanded in dot products, summed per coordinate on (B, C, K) tensors, so that no
    (B, C, K, 3) tensor and no batch of tiny matmuls is built; float32 rounding is about
    1e-7 m^2 on the squared distance, far inside the capsule margin.
    """
    d = b - a
    dd = (d * d).sum(-1).clamp_min(1e-12).unsqueeze(-1)  # (B, C, 1)
    p = centres.unsqueeze(1)  # (B, 1, K, 3)

    def dot(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        return u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1] + u[..., 2] * v[..., 2]

    ad = dot(a, d).unsqueeze(-1)
    aa = dot(a, a).unsqueeze(-1)
    pp = dot(centres, centres).unsqueeze(1)
    du, au = d.unsqueeze(2), a.unsqueeze(2)
    rel_d = dot(du, p) - ad  # (p - a).d  (B, C, K)
    s = (rel_d / dd).clamp_(0.0, 1.0)
    sq = aa + pp - 2.0 * dot(au, p) - s * (2.0 * rel_d - s * dd)  # |p - a - s d|^2
    return sq.clamp_min_(0.0).sqrt_()


def _row_min(d: torch.Tensor) -> torch.Tensor:
    """Min over dim 1 of (B, N), +inf where N = 0."""
    if d.shape[1] == 0:
        return d.new_full((d.shape[0],), INF)
    return d.amin(dim=1)
