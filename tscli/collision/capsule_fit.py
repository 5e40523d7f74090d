"""Fit capsules that enclose a collision mesh (never smaller than it).

`fit_capsule(vertices)` returns one capsule that contains every vertex, hence (a capsule being
convex) every face and the whole volume of the mesh. `fit_capsules(vertices, faces)` covers the
mesh with up to a few capsules when one is much larger than the mesh: it cuts the mesh's convex
pieces by planes and groups them (see its docstring); every capsule encloses the exact convex
hull of its share, so the union encloses the mesh's volume.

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
from scipy.spatial import ConvexHull, QhullError

from tscli.collision.slabs import hull_vertices, slab_pieces
from tscli.errors import TaskspaceError
from tscli.robots.pack import Capsule

DEFAULT_MARGIN = 1e-4
"""Safety margin added to every fitted radius (m): covers float32 rounding downstream."""
DEFAULT_MAX_CAPSULES = 6
"""Most capsules `fit_capsules` gives one link."""
DEFAULT_GAIN = 0.85
"""`fit_capsules` splits a capsule only when its two parts have under this share of its volume."""
CUT_FRACTIONS = (1 / 8, 2 / 8, 3 / 8, 4 / 8, 5 / 8, 6 / 8, 7 / 8)
"""Where (share of the extent along the normal) the plane cuts of the capsule search are tried."""
MAX_PIECES = 8
"""Most convex pieces (`slabs.slab_pieces`) a mesh is cut into before the capsules are grouped."""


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
    max_capsules: int = DEFAULT_MAX_CAPSULES,
    gain: float = DEFAULT_GAIN,
    margin: float = DEFAULT_MARGIN,
) -> tuple[Capsule, ...]:
    """Up to `max_capsules` capsules whose union encloses the mesh (vertices (V, 3), faces (F, 3) int).

    The mesh is first cut into convex pieces (`slabs.slab_pieces`, at most MAX_PIECES), whose
    union contains it. Greedy splitting: every group of pieces (at first one group holding all
    of them) has a best split, either a plane cut through all its pieces into two groups
    (normal along one of the group's principal axes or its capsule axis, at CUT_FRACTIONS of
    its extent) or its pieces in two or three runs along a principal axis; the split that saves
    the most capsule volume is applied while the new capsules' volume is below `gain` times the
    volume of the one they replace. A plane cut of a convex piece keeps its vertices on each
    side plus the points where its edges cross the plane: the convex hull of those is the exact
    half-piece, so the capsules enclose the volume, not only the surface. The search sizes
    capsules with a fast enclosing fit (`_quick_capsule`); each final group gets the exact
    `fit_capsule`. Without faces only the single capsule is returned (a cut needs the edges).
    """
    pts = _check_vertices(vertices)
    single = fit_capsule(pts, margin)
    if faces is None or max_capsules < 2:
        return (single,)
    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min(initial=0) < 0 or faces.max(initial=0) >= len(pts):
        raise CapsuleFitError(f"faces must be (F, 3) indices into {len(pts)} vertices, got shape {faces.shape}")
    groups = [_Group(slab_pieces(pts, faces, max_pieces=MAX_PIECES))]
    while True:
        best = None
        for k, group in enumerate(groups):
            split = group.best_split()
            if split is None or len(groups) - 1 + len(split) > max_capsules:
                continue
            total = sum(g.volume for g in split)
            if total < gain * group.volume and (best is None or group.volume - total > best[0]):
                best = (group.volume - total, k, split)
        if best is None:
            break
        _, k, split = best
        groups[k : k + 1] = list(split)
    if len(groups) == 1:
        return (single,)
    caps = tuple(fit_capsule(g.points, margin) for g in groups)
    return caps if sum(map(capsule_volume, caps)) < capsule_volume(single) else (single,)


class _Group:
    """Convex pieces covered by one capsule while fitting (see fit_capsules)."""

    def __init__(self, pieces: list[np.ndarray]):
        self.pieces = pieces
        self.points = np.concatenate(pieces)
        p0, p1, r = _quick_capsule(self.points)
        self.volume = math.pi * r**2 * float(np.linalg.norm(p1 - p0)) + 4.0 / 3.0 * math.pi * r**3
        axis = p1 - p0
        self.axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-12 else np.array([0.0, 0.0, 1.0])
        self._split: tuple[_Group, ...] | None | bool = False

    def best_split(self) -> tuple[_Group, ...] | None:
        """The split of this group with the smallest total capsule volume (cached), or None when
        it cannot be split: a plane cut into two groups, or its pieces in two or three runs."""
        if self._split is False:
            self._split = self._search()
        return self._split  # type: ignore[return-value]

    def _search(self) -> tuple[_Group, ...] | None:
        centred = self.points - self.points.mean(axis=0)
        _, vecs = np.linalg.eigh(centred.T @ centred)
        normals = [vecs[:, i] for i in (2, 1, 0)]
        if min(abs(float(self.axis @ n)) for n in normals) < 0.99:
            normals.append(self.axis)
        best: tuple[float, tuple[_Group, ...]] | None = None

        def consider(parts: list[list[np.ndarray]]) -> None:
            nonlocal best
            if any(not part for part in parts):
                return
            groups = tuple(_Group(part) for part in parts)
            total = sum(g.volume for g in groups)
            if best is None or total < best[0]:
                best = (total, groups)

        for normal in normals:
            t = self.points @ normal
            lo, hi = float(t.min()), float(t.max())
            if hi - lo < 1e-9:
                continue
            for fraction in CUT_FRACTIONS:
                cut = [_cut(piece, normal, lo + fraction * (hi - lo)) for piece in self.pieces]
                consider([[a for a, _ in cut if a is not None], [b for _, b in cut if b is not None]])
        n = len(self.pieces)
        if n > 1:  # runs of pieces in their order along a principal axis: two or three groups
            for normal in normals[:3]:
                order = np.argsort([float(p.mean(axis=0) @ normal) for p in self.pieces])
                ordered = [self.pieces[i] for i in order]
                for i in range(1, n):
                    consider([ordered[:i], ordered[i:]])
                    for j in range(i + 1, n):
                        consider([ordered[:i], ordered[i:j], ordered[j:]])
        return None if best is None else best[1]


def _edges(piece: np.ndarray) -> np.ndarray:
    """Index pairs (E, 2) that include every edge of the convex hull of `piece` (N, 3)."""
    n = len(piece)
    if n >= 5:
        try:
            simplices = ConvexHull(piece).simplices
            e = np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [2, 0]]])
            return np.unique(np.sort(e, axis=1), axis=0)
        except QhullError:
            pass
    i, j = np.triu_indices(n, 1)  # flat or tiny piece: every pair (crossings stay inside the hull)
    return np.stack([i, j], axis=1)


def _cut(piece: np.ndarray, normal: np.ndarray, offset: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The two halves of a convex piece (N, 3) cut by the plane normal . x = offset.

    Each half is its vertices on that side plus the edge crossings (None when empty).
    """
    s = piece @ normal - offset
    below, above = s <= 0.0, s >= 0.0
    if above.all():
        return None, piece
    if below.all():
        return piece, None
    e = _edges(piece)
    sa, sb = s[e[:, 0]], s[e[:, 1]]
    cross = (sa < 0.0) & (sb > 0.0) | (sa > 0.0) & (sb < 0.0)
    w = (sa[cross] / (sa[cross] - sb[cross]))[:, None]
    points = piece[e[cross, 0]] + w * (piece[e[cross, 1]] - piece[e[cross, 0]])
    return (hull_vertices(np.concatenate([piece[below], points])),
            hull_vertices(np.concatenate([piece[above], points])))


def _quick_capsule(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Segment ends and radius of a capsule that encloses `pts` (N, 3), along the best (smallest
    volume) of the principal and the coordinate axes: a fast estimate for the search; the final
    capsules come from `fit_capsule`, which tries the same axes with the smallest circles.

    The circle centre is the bounding-box centre of the projected points refined by a few
    Badoiu-Clarkson steps; the radius is the exact farthest distance from it.
    """
    centred = pts - pts.mean(axis=0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    best = None
    for axis in (vecs[:, 2], vecs[:, 1], vecs[:, 0], *np.eye(3)):
        u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(axis, u)
        plane = np.stack([pts @ u, pts @ v], axis=1)
        centre = 0.5 * (plane.min(axis=0) + plane.max(axis=0))
        for k in range(1, 16):
            far = plane[np.argmax(((plane - centre) ** 2).sum(axis=1))]
            centre = centre + (far - centre) / (k + 1)
        radial = np.linalg.norm(plane - centre, axis=1)
        r = float(radial.max())
        half = np.sqrt(np.maximum(r**2 - radial**2, 0.0))
        t = pts @ axis
        t0, t1 = float((t + half).min()), float((t - half).max())
        if t0 > t1:
            t0 = t1 = 0.5 * (t0 + t1)
        volume = math.pi * r**2 * (t1 - t0) + 4.0 / 3.0 * math.pi * r**3
        if best is None or volume < best[0]:
            origin = centre[0] * u + centre[1] * v
            best = (volume, origin + t0 * axis, origin + t1 * axis, r)
    return best[1], best[2], best[3]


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


def _tup(x: np.ndarray) -> tuple[float, float, float]:
    return (float(x[0]), float(x[1]), float(x[2]))
