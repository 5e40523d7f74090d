"""Simplify a link's collision geometry into one small mesh that still encloses it.

Each collision part (one `<collision>` element, or a part baked in from a link fixed below) is
replaced by convex pieces: the convex hulls of slabs cut along one axis
(`tscli.collision.slabs`), one piece for a convex part, several for a concave one (a thin tube
between two joint housings), so the result follows the part instead of filling its concavities.
When a piece's hull has more faces than its share of the link's budget, it
is replaced by a coarser convex polytope that still encloses it: the hull of a farthest-point
subset of the hull's vertices gives the face directions, and each face plane is pushed out to
the support plane of the original hull in that direction (the intersection of those half-spaces
contains every original vertex). The pieces are concatenated into one mesh per link.

trimesh's quadric decimation needs the extra package `fast_simplification`; the hulls need
only scipy (qhull), which trimesh already uses.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import HalfspaceIntersection, QhullError

from tscli.collision.slabs import slab_pieces

DEFAULT_MAX_FACES = 2000
"""Face budget per link mesh (FCL mesh checks stay in the tens of microseconds)."""
MIN_PART_FACES = 64
"""No part's budget is cut below this; a link with many parts is hulled as a whole instead."""
MAX_SLABS = 8
"""Most convex pieces one collision part is cut into."""
FLAT_THICKNESS = 1e-3
"""Thickness (m) given to flat or degenerate geometry so it has a volume."""


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of (N, 3) points; flat or degenerate sets become a thin oriented box."""
    with np.errstate(invalid="ignore", divide="ignore"):
        try:
            hull = trimesh.convex.convex_hull(points)
            if hull.volume > 1e-12 and len(hull.faces) >= 4:
                return hull
        except QhullError:
            pass
        return _box(points)


def _box(points: np.ndarray) -> trimesh.Trimesh:
    """An oriented (else axis-aligned) box around the points, at least FLAT_THICKNESS thick."""
    with np.errstate(invalid="ignore", divide="ignore"):
        try:
            transform, extents = trimesh.bounds.oriented_bounds(points)
        except Exception:  # qhull inside oriented_bounds fails on collinear points
            lo, hi = points.min(axis=0), points.max(axis=0)
            transform, extents = trimesh.transformations.translation_matrix(-(lo + hi) / 2), hi - lo
    box = trimesh.creation.box(extents=np.maximum(extents, FLAT_THICKNESS))
    box.apply_transform(np.linalg.inv(transform))
    return box


def _farthest_points(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of k points of (N, 3) chosen by farthest-point sampling (deterministic)."""
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(min(k, len(points)) - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return np.array(chosen)


def _pushed_out(hull: trimesh.Trimesh, k: int) -> trimesh.Trimesh | None:
    """A convex polytope enclosing `hull` whose face directions come from k of its vertices."""
    coarse = _hull(hull.vertices[_farthest_points(hull.vertices, k)])
    normals = np.unique(np.round(coarse.face_normals, 9), axis=0)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    support = (hull.vertices @ normals.T).max(axis=0)
    interior = hull.vertices.mean(axis=0)
    try:
        corners = HalfspaceIntersection(np.hstack([normals, -support[:, None]]), interior).intersections
    except QhullError:
        return None
    if not np.isfinite(corners).all():
        return None
    return _hull(corners)


def enclosing_convex(points: np.ndarray, max_faces: int) -> trimesh.Trimesh:
    """A convex mesh with at most `max_faces` faces that contains every point of (N, 3)."""
    hull = _hull(np.asarray(points, dtype=float))
    if len(hull.faces) <= max_faces:
        return hull
    # Faces grow about linearly with k (2k for elongated shapes, 8k for round ones): start at the
    # round case, then scale k up towards the budget while the result still fits.
    best, k = None, max(8, max_faces // 8)
    for _ in range(6):
        polytope = _pushed_out(hull, k)
        if polytope is not None and len(polytope.faces) <= max_faces:
            best = polytope
            grown = int(k * 0.95 * max_faces / len(polytope.faces))
            if grown <= k * 1.1 or grown >= len(hull.vertices):
                break
            k = grown
        elif best is not None or k <= 8:
            break
        else:
            k = max(8, int(k * 0.7))
    return best if best is not None else _box(hull.vertices)


def simplify_parts(parts: list[trimesh.Trimesh], max_faces: int = DEFAULT_MAX_FACES) -> trimesh.Trimesh:
    """One mesh (at most `max_faces` faces) that encloses every part: convex pieces per part.

    Each part is cut into slabs whose hulls follow it (`tscli.collision.slabs.slab_pieces`, at
    most MAX_SLABS and `max_faces / MIN_PART_FACES` pieces in all); a convex part stays one
    piece. With more parts than `max_faces / MIN_PART_FACES`, the link becomes one convex piece.
    """
    if not parts:
        raise ValueError("simplify_parts needs at least one part")
    budget = max_faces // MIN_PART_FACES
    if len(parts) > budget:
        return enclosing_convex(np.vstack([p.vertices for p in parts]), max_faces)
    per_part = max(1, min(MAX_SLABS, budget // len(parts)))
    convex = [slab_pieces(part.vertices, part.faces, max_pieces=per_part) for part in parts]
    share = max_faces // sum(len(c) for c in convex)
    pieces = [enclosing_convex(points, share) for c in convex for points in c]
    mesh = trimesh.util.concatenate(pieces)
    if len(mesh.faces) > max_faces:  # cannot happen with per-part budgets; kept as a guard
        return enclosing_convex(mesh.vertices, max_faces)
    return mesh
