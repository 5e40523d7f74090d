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

from tscli.collision.geometry import point_segment_distance, segment_sdf_lower_bound, segment_segment_distance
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

    self_d = pair_distances(a, b, radius, model.self_pairs)
    tool_self_d = pair_distances(a, b, radius, model.tool_pairs)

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
    frames = link_poses[:, model.capsule_link]  # (B, C, 4, 4)
    rot, trans = frames[..., :3, :3], frames[..., :3, 3]
    a = torch.einsum("bcij,cj->bci", rot, model.capsule_p0) + trans
    b = torch.einsum("bcij,cj->bci", rot, model.capsule_p1) + trans
    return a, b


def pair_distances(a: torch.Tensor, b: torch.Tensor, radius: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """Capsule–capsule distances (B, P) for index pairs (P, 2) of segments a, b (B, C, 3)."""
    if pairs.numel() == 0:
        return a.new_zeros(a.shape[0], 0)
    i, j = pairs[:, 0], pairs[:, 1]
    return segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j]) - radius[i] - radius[j]


def obstacle_distances(
    a: torch.Tensor, b: torch.Tensor, radius: torch.Tensor, obstacles: Obstacles, cfg
) -> torch.Tensor:
    """Capsule–obstacle distances (B, C, K); +inf for unused slots.

    Exact (up to the golden-section slack, always from below) where the bounding-sphere lower
    bound is under max(distance_cutoff, margin); that lower bound elsewhere.
    """
    batch, ncap = a.shape[:2]
    k = obstacles.count
    kind, size, valid = obstacles.kind, obstacles.size, obstacles.valid
    o_rot, o_pos = obstacles.pose[..., :3, :3], obstacles.pose[..., :3, 3]
    is_sphere = kind == SPHERE
    is_cyl = kind == CYLINDER
    zero = torch.zeros_like(size[..., 0])
    # Convex core (box half-extents / cylinder radius, -, half-length) and rounding radius.
    core = torch.where(
        is_cyl.unsqueeze(-1),
        torch.stack((size[..., 0], zero, size[..., 1]), dim=-1),
        torch.where(is_sphere.unsqueeze(-1), torch.zeros_like(size), size),
    )
    rounding = torch.where(is_sphere, size[..., 0], zero)
    bound = torch.linalg.vector_norm(core, dim=-1) + rounding  # (B, K) bounding-sphere radius

    mid = 0.5 * (a + b)
    half = 0.5 * torch.linalg.vector_norm(b - a, dim=-1)
    centre_gap = torch.linalg.vector_norm(mid.unsqueeze(2) - o_pos.unsqueeze(1), dim=-1)  # (B, C, K)
    dist = centre_gap - (half + radius).unsqueeze(-1) - bound.unsqueeze(1)
    dist = torch.where(valid.unsqueeze(1), dist, INF)

    near = dist < max(cfg.distance_cutoff, cfg.margin)
    # Spheres: closed form.
    sel = (near & is_sphere.unsqueeze(1)).flatten().nonzero().squeeze(1)
    if sel.numel():
        bi, ci, ki = sel // (ncap * k), (sel // k) % ncap, sel % k
        d = point_segment_distance(o_pos[bi, ki], a[bi, ci], b[bi, ci]) - radius[ci] - rounding[bi, ki]
        dist.view(-1)[sel] = d
    # Boxes and cylinders: golden-section lower bound in the obstacle frame.
    sel = (near & ~is_sphere.unsqueeze(1)).flatten().nonzero().squeeze(1)
    if sel.numel():
        bi, ci, ki = sel // (ncap * k), (sel // k) % ncap, sel % k
        rot, pos = o_rot[bi, ki], o_pos[bi, ki]
        la = torch.einsum("ni,nij->nj", a[bi, ci] - pos, rot)
        lb = torch.einsum("ni,nij->nj", b[bi, ci] - pos, rot)
        d = segment_sdf_lower_bound(la, lb, core[bi, ki], is_cyl[bi, ki].to(a.dtype), cfg.golden_iterations)
        dist.view(-1)[sel] = d - radius[ci]
    return dist


def _row_min(d: torch.Tensor) -> torch.Tensor:
    """Min over dim 1 of (B, N), +inf where N = 0."""
    if d.shape[1] == 0:
        return d.new_full((d.shape[0],), INF)
    return d.amin(dim=1)
