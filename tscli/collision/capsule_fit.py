"""Fit capsules that enclose a collision mesh (never smaller than it).

`fit_capsule(vertices)` returns one capsule that contains every vertex, hence (a capsule being
convex) every face and the whole volume of the mesh. `fit_capsules(vertices, faces)` may cut the
mesh into slabs along its long axis and fit one capsule per slab when that is much tighter; the
points where mesh edges cross a cut are added to both neighbouring slabs, so every clipped
triangle is still a convex combination of points its capsule contains.

Method (one capsule): for a few candidate axes (the principal axes of the vertices and the
coordinate axes) the line through the axis is placed at the centre of the smallest circle that
encloses the vertices projected on the plane normal to the axis, of radius R; the segment ends
are t0 = min_i(t_i + sqrt(R^2 - r_i^2)) and t1 = max_i(t_i - sqrt(R^2 - r_i^2)) (t_i: position
of vertex i along the axis, r_i: its distance from the line), the shortest segment whose
R-capsule still holds every vertex (if t0 > t1 it degenerates to a sphere). The radius is then
inflated to R + margin, so every vertex is at least `margin` inside. The candidate with the
smallest volume wins.
"""

from __future__ import annotations

import math

import numpy as np

from tscli.errors import TaskspaceError
from tscli.robots.pack import Capsule

DEFAULT_MARGIN = 1e-4
"""Safety margin added to every fitted radius (m): covers float32 rounding downstream."""


class CapsuleFitError(TaskspaceError):
    """The vertices given to a capsule fit are unusable (empty, not finite, wrong shape)."""


def fit_capsule(vertices: np.ndarray, margin: float = DEFAULT_MARGIN) -> Capsule:
    """One capsule that encloses all `vertices` (V, 3), with `margin` (m) added to the radius.

    Raises CapsuleFitError for an empty, non-finite or wrongly shaped array.
    """
    pts = _check_vertices(vertices)
    best: tuple[float, Capsule] | None = None
    for axis in _candidate_axes(pts):
        cap = _fit_along(pts, axis, margin)
        vol = capsule_volume(cap)
        if best is None or vol < best[0]:
            best = (vol, cap)
    assert best is not None
    return best[1]


def fit_capsules(
    vertices: np.ndarray,
    faces: np.ndarray | None = None,
    max_capsules: int = 3,
    gain: float = 0.75,
    margin: float = DEFAULT_MARGIN,
) -> tuple[Capsule, ...]:
    """A few capsules whose union encloses the mesh (vertices (V, 3), faces (F, 3) int).

    The mesh is cut into k = 2..max_capsules equal slabs along the long axis of the single
    capsule; a split is used only when its total volume is below `gain` times the single
    capsule's volume (the tightest such k wins). Without faces only the single capsule is
    returned (a split needs the edges to stay enclosing).
    """
    pts = _check_vertices(vertices)
    single = fit_capsule(pts, margin)
    if faces is None or max_capsules < 2:
        return (single,)
    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min(initial=0) < 0 or faces.max(initial=0) >= len(pts):
        raise CapsuleFitError(f"faces must be (F, 3) indices into {len(pts)} vertices, got shape {faces.shape}")
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0)
    p0, p1 = np.asarray(single.p0), np.asarray(single.p1)
    axis = p1 - p0
    if np.linalg.norm(axis) < 1e-9:
        return (single,)
    axis = axis / np.linalg.norm(axis)
    t = pts @ axis
    lo, hi = float(t.min()), float(t.max())
    best_vol, best = capsule_volume(single) * gain, (single,)
    for k in range(2, max_capsules + 1):
        cuts = np.linspace(lo, hi, k + 1)[1:-1]
        caps = tuple(fit_capsule(piece, margin) for piece in _slab_points(pts, edges, t, axis, cuts))
        vol = sum(capsule_volume(c) for c in caps)
        if vol < best_vol:
            best_vol, best = vol, caps
    return best


def capsule_volume(cap: Capsule) -> float:
    """Volume of a capsule (m^3)."""
    length = float(np.linalg.norm(np.subtract(cap.p1, cap.p0)))
    return math.pi * cap.radius**2 * length + 4.0 / 3.0 * math.pi * cap.radius**3


def point_capsule_distance(points: np.ndarray, cap: Capsule) -> np.ndarray:
    """Signed distance (N,) of points (N, 3) to a capsule surface (negative inside)."""
    a, b = np.asarray(cap.p0, dtype=float), np.asarray(cap.p1, dtype=float)
    ab = b - a
    denom = float(ab @ ab)
    s = np.zeros(len(points)) if denom == 0.0 else np.clip((points - a) @ ab / denom, 0.0, 1.0)
    closest = a + s[:, None] * ab
    return np.linalg.norm(points - closest, axis=1) - cap.radius


def _check_vertices(vertices: np.ndarray) -> np.ndarray:
    pts = np.asarray(vertices, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise CapsuleFitError(f"vertices must be a non-empty (V, 3) array, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise CapsuleFitError("vertices contain NaN or infinite values; fix the mesh")
    return pts


def _candidate_axes(pts: np.ndarray) -> list[np.ndarray]:
    """Principal axes of the vertex cloud, then the coordinate axes (unit vectors)."""
    axes = []
    if len(pts) > 1:
        centred = pts - pts.mean(axis=0)
        _, vecs = np.linalg.eigh(centred.T @ centred)
        axes += [vecs[:, i] for i in (2, 1, 0)]
    axes += list(np.eye(3))
    return axes


def _fit_along(pts: np.ndarray, axis: np.ndarray, margin: float) -> Capsule:
    """The tightest enclosing capsule whose segment is parallel to `axis` (unit)."""
    axis = axis / np.linalg.norm(axis)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    t = pts @ axis
    plane = np.stack([pts @ u, pts @ v], axis=1)
    centre2, _ = min_enclosing_circle(plane)
    radial = np.linalg.norm(plane - centre2, axis=1)
    tight = float(radial.max())
    radius = tight + margin  # inflating the tight capsule keeps `margin` clearance everywhere
    half = np.sqrt(np.maximum(tight**2 - radial**2, 0.0))
    t0 = float((t + half).min())
    t1 = float((t - half).max())
    origin = centre2[0] * u + centre2[1] * v
    if t0 <= t1:
        return Capsule(p0=_tup(origin + t0 * axis), p1=_tup(origin + t1 * axis), radius=radius)
    centre = origin + 0.5 * (t0 + t1) * axis
    sphere_r = min(tight, float(np.linalg.norm(pts - centre, axis=1).max())) + margin
    return Capsule(p0=_tup(centre), p1=_tup(centre), radius=sphere_r)


def min_enclosing_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Smallest circle (centre (2,), radius) holding 2-D points (N, 2): Welzl's algorithm.

    Runs on the convex hull of the points (iterative move-to-front form, expected O(n)).
    """
    pts = _hull_2d(points)
    rng = np.random.default_rng(0)
    pts = pts[rng.permutation(len(pts))]
    centre, r2 = pts[0].copy(), 0.0
    eps = 1e-12
    for i in range(1, len(pts)):
        if _d2(pts[i], centre) <= r2 + eps:
            continue
        centre, r2 = pts[i].copy(), 0.0
        for j in range(i):
            if _d2(pts[j], centre) <= r2 + eps:
                continue
            centre = 0.5 * (pts[i] + pts[j])
            r2 = _d2(pts[i], centre)
            for k in range(j):
                if _d2(pts[k], centre) <= r2 + eps:
                    continue
                centre = _circumcentre(pts[i], pts[j], pts[k])
                r2 = _d2(pts[i], centre)
    # The tolerance above may leave a point a hair outside: make the radius exact.
    radius = float(np.sqrt(((points - centre) ** 2).sum(axis=1).max()))
    return centre, radius


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Vertices of the 2-D convex hull (Andrew's monotone chain); all points if fewer than 3."""
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) < 3:
        return pts
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    pts = pts[order]

    def half(seq):
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _d2(a: np.ndarray, b: np.ndarray) -> float:
    d = a - b
    return float(d @ d)


def _circumcentre(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Circumcentre of a triangle; for (near-)collinear points the centre of the farthest pair."""
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-18:
        pairs = [(a, b), (b, c), (a, c)]
        p, q = max(pairs, key=lambda pq: _d2(*pq))
        return 0.5 * (p + q)
    a2, b2, c2 = a @ a, b @ b, c @ c
    ux = (a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1])) / d
    uy = (a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])) / d
    return np.array([ux, uy])


def _slab_points(
    pts: np.ndarray, edges: np.ndarray, t: np.ndarray, axis: np.ndarray, cuts: np.ndarray
) -> list[np.ndarray]:
    """Point sets of the slabs between cuts: own vertices plus edge/cut-plane crossings."""
    crossings = []
    ta, tb = t[edges[:, 0]], t[edges[:, 1]]
    for s in cuts:
        hit = (ta - s) * (tb - s) < 0
        a, b = pts[edges[hit, 0]], pts[edges[hit, 1]]
        w = ((s - ta[hit]) / (tb[hit] - ta[hit]))[:, None]
        on_plane = pts[np.abs(t - s) < 1e-12]
        crossings.append(np.concatenate([a + w * (b - a), on_plane]))
    bounds = np.concatenate([[-np.inf], cuts, [np.inf]])
    pieces = []
    for k in range(len(bounds) - 1):
        own = pts[(t >= bounds[k]) & (t <= bounds[k + 1])]
        extra = [crossings[k - 1]] if k > 0 else []
        extra += [crossings[k]] if k < len(cuts) else []
        piece = np.concatenate([own] + extra)
        pieces.append(piece if len(piece) else pts)
    return pieces


def _tup(x: np.ndarray) -> tuple[float, float, float]:
    return (float(x[0]), float(x[1]), float(x[2]))
