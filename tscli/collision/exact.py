"""The two-level collision verdict: the fast capsule check, then FCL on the meshes where it reports contact.

Level 1 is `check_feasibility` on capsules that enclose each link's mesh (`capsule_fit`): a
capsule distance is never above the distance of the meshes it holds, so a configuration the
capsules call free is free on the meshes (no miss, by construction; `enclosure_gap` measures
it), except for the pack's `exact_pairs`, which level 1 skips. Level 2 (`refine`) takes the
configurations where level 1 flags a self, obstacle, tool or floor contact, or where the
capsules of an exact pair touch, and decides each pair whose capsule distance is below
`config.margin` on the exact geometry, batched over those configurations only:
- link vs link, link vs obstacle, tool vs link and tool vs obstacle: python-fcl
  (`fcl_reference.touches`: BVH of the link mesh, obstacle primitives, the tool's capsules,
  plus the containment test); with `config.margin > 0`, FCL's distance below the margin;
- link vs floor: the lowest vertex of the mesh's convex hull (exact for a half-space); tool vs
  floor: the tool capsule's lowest point (float64).
The verdict of a category is then: some flagged pair touches (or is nearer than the margin) on
the exact geometry. The tool's capsules are its exact geometry here, as in `FclReference`.

The report's distances stay level 1's: lower bounds of the mesh distances; a pair's mesh
distance is at most its capsule distance plus the bloat of its two links (`link_bloat`).

Geometry is loaded once per mesh file and per tool (module caches), so every model of a
robot shares its FCL objects; bodies are posed right before each test (single-threaded use).
"""

from __future__ import annotations

import functools
import math
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING

import fcl
import numpy as np
import torch
from scipy.spatial import ConvexHull, QhullError

from tscli.collision.fcl_reference import Body, mesh_body, primitive_body, tool_bodies, touches
from tscli.collision.feasibility import capsule_segments, obstacle_distances, pair_distances
from tscli.collision.obstacles import Obstacles
from tscli.collision.report import FeasibilityReport

if TYPE_CHECKING:
    from tscli.collision.model import CollisionModel
    from tscli.robots.pack import Capsule, RobotPack

CONTACT_CATEGORIES = ("self_collision", "obstacle_collision", "tool_collision", "floor_violation")
"""The report flags level 2 decides (the others are exact at level 1)."""
BLOAT_SPACING = 0.01
"""Spacing (m) of the capsule-surface samples `link_bloat` starts from."""
BLOAT_REFINE = 16
"""`link_bloat` resamples densely around this many of the farthest samples per capsule."""
BLOAT_SURFACE_SAMPLES = 200_000
"""Most mesh-surface samples `link_bloat` screens distances with."""


@functools.lru_cache(maxsize=512)
def link_solid(mesh: Path) -> tuple[Body, np.ndarray]:
    """The FCL body of a link mesh (link frame) and the vertices (V, 3) of its convex hull."""
    body = mesh_body(mesh)
    vertices = np.unique(body.params.reshape(-1, 3), axis=0)
    try:
        hull = vertices[ConvexHull(vertices).vertices]
    except (QhullError, ValueError):  # flat or tiny mesh: every vertex
        hull = vertices
    return body, hull


@functools.lru_cache(maxsize=64)
def _tool_bodies(capsules: tuple["Capsule", ...]) -> list[tuple[Body, np.ndarray]]:
    return tool_bodies(capsules)


class _Pairs:
    """Per configuration, the candidate pairs of each category (sets of hashable keys)."""

    def __init__(self) -> None:
        self.self: dict[int, set] = defaultdict(set)
        self.obstacle: dict[int, set] = defaultdict(set)
        self.tool: dict[int, set] = defaultdict(set)
        self.floor: dict[int, set] = defaultdict(set)


def _candidates(model: "CollisionModel", link_poses: torch.Tensor, obstacles: Obstacles | None) -> _Pairs:
    """The capsule pairs below the margin in configurations (N, L, 4, 4), by link and tool capsule."""
    cfg = model.config
    margin = cfg.margin
    owner = model.capsule_owner
    nr = model.num_robot_capsules
    out = _Pairs()
    poses = link_poses.to(model.dtype)
    a, b = capsule_segments(model, poses)  # (3, N, C)
    radius = model.capsule_radius
    n_self = model.self_pairs.shape[0]
    pairs = model.all_pairs.tolist()
    if pairs:
        near = (pair_distances(a, b, radius, model.all_pairs) < margin).nonzero().tolist()
        for n, p in near:
            i, j = pairs[p]
            if p < n_self:
                out.self[n].add((owner[i], owner[j]))
            else:  # (tool capsule, robot capsule)
                out.tool[n].add(("link", i - nr, owner[j]))
    if model.exact_pairs.numel():
        exact = model.exact_pairs.tolist()
        for n, p in (pair_distances(a, b, radius, model.exact_pairs) < margin).nonzero().tolist():
            i, j = exact[p]
            out.self[n].add((owner[i], owner[j]))
    if obstacles is not None and obstacles.count > 0:
        obs = obstacles.to(a.device, a.dtype)
        near = (obstacle_distances(a, b, radius, obs, cfg) < margin).nonzero().tolist()
        for n, c, k in near:
            if c < nr:
                out.obstacle[n].add((owner[c], k))
            else:
                out.tool[n].add(("obstacle", c - nr, k))
    if cfg.floor_z is not None and model.floor_capsules.numel():
        idx = model.floor_capsules
        lowest = torch.minimum(a[2][:, idx], b[2][:, idx]) - radius[idx] - cfg.floor_z
        caps = idx.tolist()
        for n, f in (lowest < margin).nonzero().tolist():
            c = caps[f]
            out.floor[n].add(("link", owner[c]) if c < nr else ("tool", c - nr))
    return out


def refine(model: "CollisionModel", link_poses: torch.Tensor, obstacles: Obstacles | None = None
           ) -> dict[str, np.ndarray]:
    """Exact contact flags of N configurations, deciding only the pairs the capsules flag.

    Args:
        model: the robot's collision model (its pack's meshes, tool capsules, pair lists, config).
        link_poses: (N, L, 4, 4) frames of `model.link_names` (any float dtype; FCL gets float64).
        obstacles: (N, K) obstacles of these configurations (batch N, or 1), or None.

    Returns {category: (N,) bool} for the `CONTACT_CATEGORIES`: True where a pair the capsules
    flag (an exact pair included) touches on the meshes (nearer than `config.margin` when it is
    positive). A category with no flagged pair in a configuration is False there (the capsules
    enclose the meshes).
    """
    cfg = model.config
    n_cfg = link_poses.shape[0]
    out = {name: np.zeros(n_cfg, dtype=bool) for name in CONTACT_CATEGORIES}
    if n_cfg == 0:
        return out
    if obstacles is not None:
        obstacles = obstacles.expand(n_cfg)
    cand = _candidates(model, link_poses, obstacles)
    poses = link_poses.detach().to("cpu", torch.float64).numpy()
    index = {name: i for i, name in enumerate(model.link_names)}
    solids = {name: link_solid(Path(path)) for name, path in model.link_meshes}
    tools = _tool_bodies(tuple(model.tool.capsules))
    tool_ends = [(np.asarray(c.p0, dtype=float), np.asarray(c.p1, dtype=float), float(c.radius))
                 for c in model.tool.capsules]
    margin = cfg.margin
    request = fcl.CollisionRequest(num_max_contacts=1)
    if obstacles is not None and obstacles.count > 0:
        kind = obstacles.kind.cpu().numpy()
        opose = obstacles.pose.detach().cpu().double().numpy()
        osize = obstacles.size.detach().cpu().double().numpy()

    def near(x: Body, y: Body) -> bool:
        if touches(x, y, request):
            return True
        if margin <= 0.0:
            return False
        result = fcl.DistanceResult()
        return fcl.distance(x.obj, y.obj, fcl.DistanceRequest(), result) < margin

    for n in sorted(set(cand.self) | set(cand.obstacle) | set(cand.tool) | set(cand.floor)):
        posed: set[str] = set()

        def link(name: str) -> Body:
            body = solids[name][0]
            if name not in posed:
                body.set_pose(poses[n, index[name]])
                posed.add(name)
            return body

        tool_pose = poses[n, model.tool_link_index]

        def tool(t: int) -> Body:
            body, offset = tools[t]
            body.set_pose(tool_pose @ offset)
            return body

        def obstacle(k: int) -> Body:
            body = primitive_body(int(kind[n, k]), osize[n, k])
            body.set_pose(opose[n, k])
            return body

        out["self_collision"][n] = any(near(link(x), link(y)) for x, y in cand.self.get(n, ()))
        out["obstacle_collision"][n] = any(near(link(x), obstacle(k)) for x, k in cand.obstacle.get(n, ()))
        out["tool_collision"][n] = any(
            near(tool(t), link(other) if what == "link" else obstacle(other)) for what, t, other in cand.tool.get(n, ()))
        lowest = math.inf
        for what, key in cand.floor.get(n, ()):
            if what == "link":
                pose = poses[n, index[key]]
                z = float((solids[key][1] @ pose[2, :3]).min() + pose[2, 3])
            else:
                p0, p1, r = tool_ends[key]
                z = min(float(tool_pose[2, :3] @ p0), float(tool_pose[2, :3] @ p1)) + float(tool_pose[2, 3]) - r
            lowest = min(lowest, z)
        out["floor_violation"][n] = lowest - cfg.floor_z < margin if cand.floor.get(n) else False
    return out


def exact_pairs_near(model: "CollisionModel", link_poses: torch.Tensor) -> torch.Tensor:
    """(B,) bool: the capsules of one of the model's exact pairs are nearer than the margin in
    `link_poses` (B, L, 4, 4), so the pair must be decided on the meshes."""
    if not model.exact_pairs.numel():
        return torch.zeros(link_poses.shape[0], dtype=torch.bool, device=link_poses.device)
    a, b = capsule_segments(model, link_poses.to(model.dtype))
    d = pair_distances(a, b, model.capsule_radius, model.exact_pairs)
    return (d < model.config.margin).any(dim=1)


def needs_refine(model: "CollisionModel", report: FeasibilityReport, link_poses: torch.Tensor) -> torch.Tensor:
    """(B,) bool: the configurations level 2 must decide: a contact flag of the capsules' `report`,
    or an exact pair whose capsules touch (`exact_pairs_near`)."""
    flagged = report.self_collision | report.obstacle_collision | report.tool_collision | report.floor_violation
    return flagged | exact_pairs_near(model, link_poses).to(flagged.device)


def refine_report(model: "CollisionModel", report: FeasibilityReport, link_poses: torch.Tensor,
                  obstacles: Obstacles | None = None) -> FeasibilityReport:
    """`report` (of `link_poses` (B, L, 4, 4), `obstacles` (B or 1, K)) with its contact flags
    decided on the meshes where the capsules raised one or touch for an exact pair (`refine`);
    changed in place, returned."""
    rows = needs_refine(model, report, link_poses).nonzero().squeeze(1)
    if rows.numel() == 0:
        return report
    obs = None
    if obstacles is not None and obstacles.count > 0:
        obs = obstacles.expand(link_poses.shape[0]).select(rows.to(obstacles.kind.device))
    exact = refine(model, link_poses[rows], obs)
    for name in CONTACT_CATEGORIES:
        flags = getattr(report, name)
        flags[rows] = torch.from_numpy(exact[name]).to(flags.device)
    return report


def two_level_check(model: "CollisionModel", link_poses: torch.Tensor, q: torch.Tensor | None = None,
                    obstacles: Obstacles | None = None, position_error: torch.Tensor | None = None,
                    angle_error: torch.Tensor | None = None) -> FeasibilityReport:
    """`check_feasibility` (same arguments and shapes: link_poses (B, L, 4, 4), q (B, dof),
    obstacles (B or 1, K), residuals (B,)) with its contact flags decided on the meshes."""
    from tscli.collision.feasibility import check_feasibility

    report = check_feasibility(model, link_poses, q, obstacles, position_error, angle_error)
    return refine_report(model, report, link_poses, obstacles)


# ---------------------------------------------------------------- how tight the capsules are


def enclosure_gap(pack: "RobotPack") -> dict[str, float]:
    """Per link, the largest signed distance (m) of a mesh vertex to the union of its capsules:
    negative means every vertex (hence, capsules being convex, the mesh's convex pieces) lies
    inside by at least that much."""
    from tscli.collision.capsule_fit import point_capsule_distance

    out = {}
    for link in pack.links:
        vertices = link_solid(Path(link.mesh))[1]
        out[link.link] = float(np.min([point_capsule_distance(vertices, c) for c in link.capsules], axis=0).max())
    return out


def link_bloat(pack: "RobotPack", spacing: float = BLOAT_SPACING) -> dict[str, float]:
    """Per link, how far (m) its capsules reach beyond its mesh: the largest distance from a point
    of the capsules' union to the mesh (the Hausdorff distance of the union from the mesh).

    Sampled: points on each capsule's surface about `spacing` apart (those outside the link's
    other capsules, i.e. on the union's boundary, where the maximum lies), screened by their
    distance to points sampled on the mesh surface, a second pass `spacing / 8` apart around
    the farthest ones, and the exact point-to-mesh distance of the farthest of those. The value
    can fall short of the true maximum by about the final spacing (distance is 1-Lipschitz); a
    pair's mesh distance is at most its capsule distance plus the bloat of both links.
    """
    return {link.link: capsule_bloat(Path(link.mesh), tuple(link.capsules), spacing) for link in pack.links}


@functools.lru_cache(maxsize=256)
def capsule_bloat(mesh: Path, capsules: tuple["Capsule", ...], spacing: float = BLOAT_SPACING) -> float:
    """The bloat (m) of `capsules` over the mesh file `mesh` (same frame): see `link_bloat`."""
    import trimesh
    from scipy.spatial import cKDTree

    from tscli.collision.capsule_fit import point_capsule_distance

    tri = link_solid(mesh)[0].params
    solid = trimesh.Trimesh(tri.reshape(-1, 3), np.arange(len(tri) * 3).reshape(-1, 3), process=True)
    # screening: distances to surface samples (never below the exact ones); exact for the finalists
    count = int(min(BLOAT_SURFACE_SAMPLES, max(1000, solid.area / (spacing / 4) ** 2)))
    samples, _ = trimesh.sample.sample_surface(solid, count, seed=0)
    tree = cKDTree(np.concatenate([samples, solid.vertices]))

    def boundary(points: np.ndarray, own: int) -> np.ndarray:
        keep = np.ones(len(points), dtype=bool)
        for j, c in enumerate(capsules):
            if j != own:
                keep &= point_capsule_distance(points, c) > 0.0
        return points[keep]

    def farthest(points: np.ndarray) -> np.ndarray:
        return points[np.argsort(tree.query(points)[0])[-BLOAT_REFINE:]]

    finalists = []
    for i, cap in enumerate(capsules):
        points = boundary(capsule_surface(cap, spacing), i)
        if not len(points):
            continue
        fine = [capsule_surface(cap, spacing / 8, around=p, within=spacing) for p in farthest(points)]
        fine_points = boundary(np.concatenate(fine + [points]), i)
        finalists.append(farthest(fine_points))
    if not finalists:
        return 0.0
    _, d, _ = trimesh.proximity.closest_point_naive(solid, np.concatenate(finalists))
    return float(d.max())


def capsule_surface(cap: "Capsule", spacing: float, around: np.ndarray | None = None,
                    within: float | None = None) -> np.ndarray:
    """Points (M, 3) on a capsule's surface about `spacing` apart; with `around`, only those
    within `within` of that point."""
    a, b = np.asarray(cap.p0, dtype=float), np.asarray(cap.p1, dtype=float)
    r = float(cap.radius)
    axis = b - a
    length = float(np.linalg.norm(axis))
    w = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    u = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    ring = max(8, int(math.ceil(2 * math.pi * r / spacing)))
    theta = np.linspace(0.0, 2 * math.pi, ring, endpoint=False)
    rows = max(2, int(math.ceil(length / spacing)) + 1)
    t = np.linspace(0.0, length, rows)
    tt, th = np.meshgrid(t, theta, indexing="ij")
    side = (a + tt[..., None] * w + r * (np.cos(th)[..., None] * u + np.sin(th)[..., None] * v)).reshape(-1, 3)
    # hemispheres: Fibonacci points on the sphere, each half kept at its end
    count = max(16, int(math.ceil(4 * math.pi * r * r / spacing**2)))
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    dirs = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1) @ np.stack([u, v, w])
    along = dirs @ w
    caps = np.concatenate([b + r * dirs[along >= 0.0], a + r * dirs[along < 0.0]])
    points = np.concatenate([side, caps])
    if around is not None:
        points = points[np.linalg.norm(points - around, axis=1) <= within]
    return points
