"""Cover a mesh with convex pieces: the convex hulls of slabs cut along one axis.

A concave part (a UR upper arm: a thin tube between two joint housings) is badly described by
its convex hull, which fills the space between the housings. Cutting the mesh by parallel planes
and taking the hull of each slab follows it much more closely. For any polyhedron S and slab
a <= n.x <= b, the vertices of S ∩ slab are vertices of S inside the slab and points where edges
of S cross the two planes, so the hull of those points contains S ∩ slab: the union of the
pieces contains S (and every face of S, closed or not). The cuts are parallel, so no vertex of a
cut face is ever missed.

Cut positions are chosen greedily: along each principal axis of the vertices the slab whose best
cut (at 1/8 ... 7/8 of its extent) saves the most hull volume is cut, while its two pieces have
under `gain` times its hull volume and there are fewer than `max_pieces`; the axis with the
smallest total hull volume wins.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

CUTS = tuple(k / 8 for k in range(1, 8))
"""Where (share of a slab's extent) a cut is tried."""
DEFAULT_GAIN = 0.9
"""A slab is cut only when its pieces' hulls have under this share of its hull's volume."""


def hull_volume(points: np.ndarray) -> float:
    """Volume of the convex hull of (N, 3) points; 0 for flat, collinear or tiny sets."""
    if len(points) < 4:
        return 0.0
    try:
        return float(ConvexHull(points).volume)
    except QhullError:
        return 0.0


def hull_vertices(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of (N, 3) points (the unique points when the set is flat)."""
    pts = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(pts) < 5:
        return pts
    try:
        return pts[ConvexHull(pts).vertices]
    except QhullError:  # flat or collinear: every point is kept (their hull is still the piece)
        return pts


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (E, 2) of triangles (F, 3)."""
    faces = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


class _Axis:
    """Slab bookkeeping along one unit axis: positions t of the vertices and edge ends."""

    def __init__(self, points: np.ndarray, edges: np.ndarray, axis: np.ndarray):
        self.points, self.edges = points, edges
        self.t = points @ axis
        self.ta, self.tb = self.t[edges[:, 0]], self.t[edges[:, 1]]

    def slab(self, lo: float, hi: float) -> np.ndarray:
        """Points whose hull contains the mesh between the planes t = lo and t = hi."""
        parts = [self.points[(self.t >= lo) & (self.t <= hi)]]
        for c in (lo, hi):
            hit = (self.ta - c) * (self.tb - c) < 0.0
            if hit.any():
                a, b = self.points[self.edges[hit, 0]], self.points[self.edges[hit, 1]]
                w = ((c - self.ta[hit]) / (self.tb[hit] - self.ta[hit]))[:, None]
                parts.append(a + w * (b - a))
        return np.concatenate(parts)

    def best_cut(self, lo: float, hi: float) -> tuple[float, float, float] | None:
        """(position, lower volume, upper volume) of the cheapest cut of [lo, hi], or None."""
        best = None
        for share in CUTS:
            c = lo + share * (hi - lo)
            v0, v1 = hull_volume(self.slab(lo, c)), hull_volume(self.slab(c, hi))
            if best is None or v0 + v1 < best[1] + best[2]:
                best = (c, v0, v1)
        return best


def slab_pieces(vertices: np.ndarray, faces: np.ndarray | None, max_pieces: int = 8,
                gain: float = DEFAULT_GAIN) -> list[np.ndarray]:
    """Convex pieces whose union contains the mesh: hull vertices (n_i, 3) of each slab.

    Args:
        vertices, faces: the mesh, (V, 3) float and (F, 3) int; without faces (or with
            max_pieces < 2) the single piece is the hull of the vertices.
        max_pieces: most slabs.
        gain: a slab is cut only when its pieces' hull volume is below gain times its own.
    """
    pts = np.asarray(vertices, dtype=np.float64)
    if faces is None or len(faces) == 0 or max_pieces < 2 or len(pts) < 5:
        return [hull_vertices(pts)]
    edges = mesh_edges(faces)
    centred = pts - pts.mean(axis=0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    best: tuple[float, list[np.ndarray]] | None = None
    for i in (2, 1, 0):
        ax = _Axis(pts, edges, vecs[:, i])
        lo, hi = float(ax.t.min()), float(ax.t.max())
        if hi - lo < 1e-9:
            continue
        slabs = [(lo, hi, hull_volume(pts))]
        cuts: dict[tuple[float, float], tuple[float, float, float] | None] = {}
        while len(slabs) < max_pieces:
            choice = None
            for k, (a, b, v) in enumerate(slabs):
                if (a, b) not in cuts:
                    cuts[(a, b)] = ax.best_cut(a, b)
                cut = cuts[(a, b)]
                if cut is None or cut[1] + cut[2] >= gain * v:
                    continue
                if choice is None or v - cut[1] - cut[2] > choice[0]:
                    choice = (v - cut[1] - cut[2], k, cut)
            if choice is None:
                break
            _, k, (c, v0, v1) = choice
            a, b, _ = slabs[k]
            slabs[k : k + 1] = [(a, c, v0), (c, b, v1)]
        total = sum(v for _, _, v in slabs)
        if best is None or total < best[0]:
            pieces = [hull_vertices(ax.slab(a, b)) for a, b, _ in slabs]
            best = (total, [p for p in pieces if len(p)])
    return best[1] if best is not None else [hull_vertices(pts)]
