"""A few oriented boxes whose union encloses a mesh (its surface and, when closed, its volume).

`enclosing_boxes(vertices, faces, max_boxes)` tries two frames, the mesh's own and the frame of
its minimum-volume oriented bounding box (trimesh), and keeps the one whose boxes have the
smaller total volume. In a frame F:

1. Grid. A rectilinear grid: planes every h (the longest extent / `RESOLUTION`) plus, when there
   are few of them (≤ `MAX_VERTEX_PLANES` per axis, as for CAD parts), the planes through the
   vertices' coordinates, so that cuts can fall exactly on a part's faces.
2. Voxels. Triangles not lying in an axis plane are subdivided until no edge is longer than h,
   and every cell that a triangle's bounding box overlaps is marked: a superset of the cells the
   surface touches. Cavities of the marked set are filled (scipy's `binary_fill_holes`): for a
   closed surface that is its inside, as no path of unmarked cells can cross the surface.
3. Leaves. The grid is cut top-down (kd-tree): the region with the most empty volume in its
   occupied bounding box is split where its two parts' occupied boxes are smallest. When no cut
   saves anything (a table: its top hides the legs' gaps from every single cut), the cut through
   a vertex plane or a side's middle after which the parts' best cuts save the most is taken
   (in regions of at least `LOOKAHEAD_SHARE` of the volume; elsewhere, or if none saves, the
   middle of the longest side). Cutting stops when every region's box is full or there are
   `MAX_LEAVES` regions.
4. Merging. The occupied boxes of the leaves are merged pairwise (bottom-up), the pair whose
   merged box adds the least volume first, until at most `max_boxes` remain, then while a merge
   adds under `CHEAP_MERGE` of the total volume. Top-down cuts alone miss structures such as a
   shelf, whose side walls hide every single cut's saving; merging finds them.
5. Tightening. Each box R is shrunk to the bounding box of what of the mesh lies in R: the
   (subdivided) triangles' bounding boxes clipped to R, plus the corners of R inside the mesh
   (ray parity, `inside`), which bound the solid's part in R. `margin` is added on every side.

Every point of the surface lies in a marked cell, every marked cell in a leaf's box and every
leaf's box in a merged box R, whose tightened box holds the mesh's part in R (for the solid: the
extremes of its part in R are surface points or corners of R): the union encloses the mesh by
construction (tested against FCL). The single box of the whole mesh is returned instead when it
is smaller.
"""

from __future__ import annotations

import heapq
import itertools

import numpy as np
from scipy import ndimage

RESOLUTION = 32
"""Uniform grid planes along the mesh's longest extent."""
MAX_VERTEX_PLANES = 64
"""Planes through vertex coordinates are added on an axis only when there are at most this many."""
MAX_LEAVES = 256
"""Most regions of the top-down cut."""
LOOKAHEAD_SHARE = 0.05
"""The look-ahead cut is searched only in regions of at least this share of the mesh's box volume."""
LOOKAHEAD_PLANES = 16
"""Most vertex planes per axis the look-ahead cut tries."""
CHEAP_MERGE = 0.02
"""Below `max_boxes`, boxes are still merged while a merge adds under this share of the total volume."""
OBB_POINTS = 1000
"""The oriented-box frame is searched on at most this many of the convex hull's vertices."""

Box = tuple[np.ndarray, np.ndarray]
"""(lo (3,), hi (3,)): an axis-aligned box, in grid indices [lo, hi) or in metres [lo, hi]."""


def obb_frame(points: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) whose columns are the axes of the points' minimum-volume oriented box (of a
    sample of `OBB_POINTS` hull vertices for large hulls; the principal axes if that fails)."""
    import trimesh

    from tscli.collision.slabs import hull_vertices

    rot = None
    if len(points) >= 4:
        try:
            hull = hull_vertices(points)
            if len(hull) > OBB_POINTS:  # the axes only: every box is measured on all points later
                hull = hull[np.random.default_rng(0).choice(len(hull), OBB_POINTS, replace=False)]
            to_origin, _ = trimesh.bounds.oriented_bounds(hull)
            rot = np.linalg.inv(to_origin)[:3, :3]
        except Exception:  # qhull on flat or degenerate point sets
            rot = None
    if rot is None or not np.isfinite(rot).all():
        centred = points - points.mean(axis=0)
        rot = np.linalg.eigh(centred.T @ centred)[1]
    if np.linalg.det(rot) < 0:
        rot = rot.copy()
        rot[:, 0] = -rot[:, 0]
    return rot


def inside(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(N,) bool: whether each point (N, 3) is inside the mesh of triangles (F, 3, 3).

    Rays from the point along +x, +y and +z are cast; a ray crossing the surface an odd number
    of times votes inside, and two votes of three decide (exact for a closed mesh away from
    edges and vertices; a majority guess for an open one).
    """
    lo, hi = triangles.min(axis=1), triangles.max(axis=1)
    votes = np.zeros(len(points), dtype=np.int64)
    for axis in range(3):
        u, v = [b for b in range(3) if b != axis]
        for i, p in enumerate(points):
            near = ((lo[:, u] <= p[u]) & (hi[:, u] >= p[u]) & (lo[:, v] <= p[v]) & (hi[:, v] >= p[v])
                    & (hi[:, axis] > p[axis]))
            t = triangles[near]
            a, b, c = t[:, 0], t[:, 1], t[:, 2]
            d = (b[:, u] - a[:, u]) * (c[:, v] - a[:, v]) - (c[:, u] - a[:, u]) * (b[:, v] - a[:, v])
            with np.errstate(divide="ignore", invalid="ignore"):
                wa = ((b[:, u] - p[u]) * (c[:, v] - p[v]) - (c[:, u] - p[u]) * (b[:, v] - p[v])) / d
                wb = ((c[:, u] - p[u]) * (a[:, v] - p[v]) - (a[:, u] - p[u]) * (c[:, v] - p[v])) / d
                wc = 1.0 - wa - wb
                hit = (d != 0) & (wa >= 0) & (wb >= 0) & (wc >= 0)
                crossing = wa * a[:, axis] + wb * b[:, axis] + wc * c[:, axis]
            votes[i] += int((hit & (crossing > p[axis])).sum()) % 2
    return votes >= 2


def _fine_triangles(triangles: np.ndarray, h: float) -> np.ndarray:
    """The same surface as triangles (F, 3, 3), those not in an axis plane subdivided to edges ≤ h.

    A triangle in a plane normal to an axis keeps its size: its bounding box is flat already.
    """
    import trimesh

    extent = triangles.max(axis=1) - triangles.min(axis=1)
    flat = (extent <= 1e-9 * h).any(axis=1)
    edges = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    slanted = ~flat & (edges > h)
    if not slanted.any():
        return triangles
    big = triangles[slanted].reshape(-1, 3)
    v, f = trimesh.remesh.subdivide_to_size(big, np.arange(len(big)).reshape(-1, 3), max_edge=h, max_iter=16)
    return np.concatenate([triangles[~slanted], v[f]])


def _planes(values: np.ndarray, lo: float, hi: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Increasing grid planes from lo to hi along one axis (step 1 of the module docstring), and
    the indices of those through vertices (none when there are too many)."""
    count = max(1, int(np.ceil((hi - lo) / h - 1e-9)))
    uniform = np.linspace(lo, hi, count + 1)
    distinct = np.unique(np.round(values, 9))
    if len(distinct) > MAX_VERTEX_PLANES:
        return uniform, np.zeros(0, dtype=np.int64)
    inner = distinct[(distinct > lo) & (distinct < hi)]
    keep = uniform[[True] + [np.abs(inner - u).min(initial=np.inf) > h / 8 for u in uniform[1:-1]] + [True]]
    planes = np.unique(np.concatenate([keep, inner]))
    return planes, np.searchsorted(planes, inner)


class _Grid:
    """Marked cells of a rectilinear grid, with the cell sizes to measure volumes in m^3."""

    def __init__(self, planes: list[np.ndarray], vertex_planes: list[np.ndarray], triangles: np.ndarray) -> None:
        self.planes, self.vertex_planes = planes, vertex_planes
        self.widths = [np.diff(p) for p in planes]
        shape = tuple(len(w) for w in self.widths)
        n = np.array(shape)
        tri_lo, tri_hi = triangles.min(axis=1), triangles.max(axis=1)
        # a triangle's box [lo, hi] is covered by the closed cells i0 .. i1; one lying on a grid
        # plane takes the cell on its inner side (against its normal: the solid's side)
        i0 = np.stack([np.searchsorted(p, tri_lo[:, a], side="right") - 1 for a, p in enumerate(planes)], axis=1)
        i1 = np.stack([np.searchsorted(p, tri_hi[:, a], side="left") - 1 for a, p in enumerate(planes)], axis=1)
        normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        on_plane = i1 < i0
        i0 = np.where(on_plane & (normal >= 0), i1, i0)
        i1 = np.where(on_plane & (normal < 0), i0, i1)
        i0, i1 = np.clip(i0, 0, n - 1), np.clip(i1, 0, n - 1)
        marked = np.zeros(shape, dtype=bool)
        small = ((i1 - i0) <= 1).all(axis=1)
        for d in np.ndindex(2, 2, 2):
            ok = small & (i0 + d <= i1).all(axis=1)
            idx = i0[ok] + d
            marked[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        for a, b in zip(i0[~small], i1[~small] + 1):  # large faces in axis planes (not subdivided)
            marked[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = True
        self.marked = ndimage.binary_fill_holes(marked)
        self.cell_volume = self.widths[0][:, None, None] * self.widths[1][None, :, None] * self.widths[2][None, None, :]

    def volume(self, box: Box) -> float:
        lo, hi = box
        return float(np.prod([self.planes[a][hi[a]] - self.planes[a][lo[a]] for a in range(3)]))

    def metres(self, box: Box) -> Box:
        lo, hi = box
        return (np.array([self.planes[a][lo[a]] for a in range(3)]),
                np.array([self.planes[a][hi[a]] for a in range(3)]))

    def occupied(self, lo: np.ndarray, hi: np.ndarray) -> Box | None:
        """Index box of the marked cells in [lo, hi), or None if none are marked."""
        sub = self.marked[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
        if not sub.any():
            return None
        out_lo, out_hi = lo.copy(), lo.copy()
        for a in range(3):
            idx = np.flatnonzero(sub.any(axis=tuple(b for b in range(3) if b != a)))
            out_lo[a], out_hi[a] = lo[a] + idx[0], lo[a] + idx[-1] + 1
        return out_lo, out_hi

    def empty_volume(self, box: Box) -> float:
        lo, hi = box
        s = (slice(lo[0], hi[0]), slice(lo[1], hi[1]), slice(lo[2], hi[2]))
        return self.volume(box) - float(self.cell_volume[s][self.marked[s]].sum())

    def best_cut(self, box: Box) -> tuple[float, int, int] | None:
        """(saved volume, axis, plane index) of the cut whose two parts' occupied boxes are smallest."""
        lo, hi = box
        sub = self.marked[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
        volume = self.volume(box)
        best = None
        for a in range(3):
            m = sub.shape[a]
            if m < 2:
                continue
            others = [b for b in range(3) if b != a]
            s = np.moveaxis(sub, a, 0)  # (m, p, q), p and q along `others`
            rows, cols, slab = s.any(axis=2), s.any(axis=1), s.any(axis=(1, 2))
            pa = self.planes[a][lo[a]:hi[a] + 1]
            pp = self.planes[others[0]][lo[others[0]]:hi[others[0]] + 1]
            pq = self.planes[others[1]][lo[others[1]]:hi[others[1]] + 1]
            left = _part_volumes(rows, cols, slab, pa, pp, pq)
            right = _part_volumes(rows[::-1], cols[::-1], slab[::-1], pa[::-1], pp, pq)[::-1]
            saved = volume - left - right
            k = int(np.argmax(saved))
            if best is None or saved[k] > best[0]:
                best = (float(saved[k]), a, int(lo[a]) + k + 1)
        return best


    def parts(self, box: Box, axis: int, at: int) -> list[Box]:
        """The occupied boxes of the two sides of box cut at plane index `at` along `axis`."""
        lo, hi = box
        along = np.arange(3) == axis
        out = (self.occupied(lo, np.where(along, at, hi)), self.occupied(np.where(along, at, lo), hi))
        return [b for b in out if b is not None]

    def lookahead_cut(self, box: Box) -> tuple[float, int, int]:
        """For a box no single cut saves volume in: the cut (through a vertex plane, or the middle
        of a side) after which the parts' own best cuts save the most; the middle of the longest
        side when none saves anything."""
        lo, hi = box
        best = None
        for a in range(3):
            inner = [int(i) for i in self.vertex_planes[a] if lo[a] < i < hi[a]]
            if len(inner) > LOOKAHEAD_PLANES:
                inner = [inner[k] for k in np.linspace(0, len(inner) - 1, LOOKAHEAD_PLANES).round().astype(int)]
            if hi[a] - lo[a] >= 2:
                inner.append(int((lo[a] + hi[a]) // 2))
            for at in dict.fromkeys(inner):
                cuts = (self.best_cut(part) for part in self.parts(box, a, at))
                saved = sum(max(c[0], 0.0) for c in cuts if c is not None)
                if best is None or saved > best[0]:
                    best = (saved, a, at)
        return best if best is not None and best[0] > 0.0 else self.middle_cut(box)

    def middle_cut(self, box: Box) -> tuple[float, int, int]:
        """The cut through the middle of the box's longest side (that has two cells or more)."""
        lo, hi = box
        lo_m, hi_m = self.metres(box)
        axis = int(np.argmax(np.where(hi - lo >= 2, hi_m - lo_m, -1.0)))
        return 0.0, axis, int((lo[axis] + hi[axis]) // 2)


def _span(mask: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """(k,) length (m) from the first to the last occupied cell of each row of a (k, w) mask."""
    first = np.argmax(mask, axis=1)
    last = mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1)
    return np.where(mask.any(axis=1), planes[last + 1] - planes[first], 0.0)


def _part_volumes(rows: np.ndarray, cols: np.ndarray, slab: np.ndarray, pa: np.ndarray, pp: np.ndarray,
                  pq: np.ndarray) -> np.ndarray:
    """Occupied-box volumes (m^3) of the parts [0, k), k = 1 .. m-1, of a region seen as m slices.

    rows (m, p) / cols (m, q): the occupied rows / columns of each slice; slab (m,): the occupied
    slices; pa (m+1,), pp (p+1,), pq (q+1,): the planes along the three axes (pa may run
    backwards, for the parts [k, m)).
    """
    m = len(slab)
    last = np.maximum.accumulate(np.where(slab, np.arange(m), -1))[:-1]  # last occupied slice < k
    first = int(np.argmax(slab))
    along = np.where(last >= 0, np.abs(pa[np.maximum(last, 0) + 1] - pa[first]), 0.0)
    r = np.logical_or.accumulate(rows, axis=0)[:-1]
    c = np.logical_or.accumulate(cols, axis=0)[:-1]
    return along * _span(r, pp) * _span(c, pq)


def _leaves(grid: _Grid) -> list[Box]:
    """Occupied index boxes of the kd regions (module docstring, step 3)."""
    root = grid.occupied(np.zeros(3, dtype=np.int64), np.array(grid.marked.shape))
    if root is None:
        return []
    heap: list[tuple[float, int, np.ndarray, np.ndarray]] = []
    done: list[Box] = []
    order = itertools.count()

    def push(box: Box) -> None:
        empty = grid.empty_volume(box)
        if empty <= 1e-12 * grid.volume(box) or (box[1] - box[0] == 1).all():
            done.append(box)
        else:
            heapq.heappush(heap, (-empty, next(order), box[0], box[1]))

    root_volume = grid.volume(root)
    push(root)
    while heap and len(heap) + len(done) < MAX_LEAVES:
        _, _, lo, hi = heapq.heappop(heap)
        cut = grid.best_cut((lo, hi))
        if cut is None or cut[0] <= 1e-12 * grid.volume((lo, hi)):
            if grid.volume((lo, hi)) >= LOOKAHEAD_SHARE * root_volume:
                cut = grid.lookahead_cut((lo, hi))
            else:
                cut = grid.middle_cut((lo, hi))
        for part in grid.parts((lo, hi), cut[1], cut[2]):
            push(part)
    return done + [(lo, hi) for _, _, lo, hi in heap]


def _merge(boxes: list[Box], max_boxes: int) -> list[Box]:
    """Pairwise bottom-up merging of boxes in metres (module docstring, step 4)."""
    lo = np.array([b[0] for b in boxes], dtype=np.float64)
    hi = np.array([b[1] for b in boxes], dtype=np.float64)
    n = len(boxes)
    alive = np.ones(n, dtype=bool)
    vol = np.prod(hi - lo, axis=1)

    def costs(i: int) -> np.ndarray:
        c = np.prod(np.maximum(hi, hi[i]) - np.minimum(lo, lo[i]), axis=1) - vol - vol[i]
        c[~alive] = np.inf
        c[i] = np.inf
        return c

    cost = np.stack([costs(i) for i in range(n)]) if n else np.zeros((0, 0))
    while alive.sum() > 1:
        i, j = divmod(int(np.argmin(cost)), n)
        if alive.sum() <= max_boxes and cost[i, j] >= CHEAP_MERGE * vol[alive].sum():
            break
        lo[i], hi[i] = np.minimum(lo[i], lo[j]), np.maximum(hi[i], hi[j])
        vol[i] = np.prod(hi[i] - lo[i])
        alive[j] = False
        cost[j, :] = np.inf
        cost[:, j] = np.inf
        cost[i] = costs(i)
        cost[:, i] = cost[i]
    return [(lo[k], hi[k]) for k in np.flatnonzero(alive)]


def _tighten(box: Box, tri_lo: np.ndarray, tri_hi: np.ndarray, triangles: np.ndarray) -> Box | None:
    """Bounding box (metres, frame F) of the mesh's part in the closed box (module docstring, step 5)."""
    lo, hi = box
    touch = (tri_hi >= lo).all(axis=1) & (tri_lo <= hi).all(axis=1)
    corners = np.array([[(lo, hi)[(k >> a) & 1][a] for a in range(3)] for k in range(8)])
    # tested a hair inside the box, off the grid planes the mesh's faces may lie in; a corner
    # whose answer this changes has the surface within the margin, which covers it
    step = 1e-7 * max(float((hi - lo).max()), 1e-9) * np.array([1.0, 1.0137, 0.9871])
    probes = corners + np.where(corners == lo, 1.0, -1.0) * step
    inside_corners = corners[inside(probes, triangles)]
    all_lo = np.concatenate([np.maximum(tri_lo[touch], lo), inside_corners])
    all_hi = np.concatenate([np.minimum(tri_hi[touch], hi), inside_corners])
    if not len(all_lo):
        return None
    return all_lo.min(axis=0), all_hi.max(axis=0)


def _boxes_in_frame(local: np.ndarray, faces: np.ndarray, max_boxes: int) -> list[Box]:
    """Steps 1-5 for vertices already in the frame F: boxes [lo, hi] in metres, frame F."""
    triangles = local[faces]
    lo, hi = local.min(axis=0), local.max(axis=0)
    h = float((hi - lo).max()) / RESOLUTION
    single = [(lo, hi)]
    if not h > 0:
        return single
    fine = _fine_triangles(triangles, h)
    tri_lo, tri_hi = fine.min(axis=1), fine.max(axis=1)
    planes, vertex_planes = zip(*(_planes(local[:, a], lo[a], hi[a], h) for a in range(3)))
    grid = _Grid(list(planes), list(vertex_planes), fine)
    merged = _merge([grid.metres(b) for b in _leaves(grid)], max_boxes)
    pieces = [t for t in (_tighten(b, tri_lo, tri_hi, triangles) for b in merged) if t is not None]
    return pieces if pieces and _total(pieces) < _total(single) else single


def _total(boxes: list[Box]) -> float:
    return sum(float(np.prod(hi - lo)) for lo, hi in boxes)


def enclosing_boxes(vertices: np.ndarray, faces: np.ndarray | None, max_boxes: int = 8,
                    margin: float = 1e-4) -> list[tuple[np.ndarray, np.ndarray]]:
    """At most `max_boxes` oriented boxes whose union encloses a mesh (method: module docstring).

    Args:
        vertices: (V, 3) in the mesh frame; faces: (F, 3) int (None: the vertices' one box).
        max_boxes: most boxes returned (≥ 1).
        margin: added on every side of every box (m).

    Returns:
        (pose (4, 4) of the box centre in the mesh frame, full extents (3,)), float64, per box.
    """
    pts = np.asarray(vertices, dtype=np.float64)
    best: tuple[float, np.ndarray, list[Box]] | None = None
    for rot in (np.eye(3), obb_frame(pts)):
        local = pts @ rot
        if faces is None or len(faces) == 0 or max_boxes < 2:
            boxes = [(local.min(axis=0), local.max(axis=0))]
        else:
            boxes = _boxes_in_frame(local, np.asarray(faces, dtype=np.int64), max_boxes)
        total = sum(float(np.prod(hi - lo + 2 * margin)) for lo, hi in boxes)
        if best is None or total < best[0]:
            best = (total, rot, boxes)
    assert best is not None
    _, rot, boxes = best
    out = []
    for lo, hi in boxes:
        lo, hi = lo - margin, hi + margin
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = rot @ ((lo + hi) / 2)
        out.append((pose, hi - lo))
    return out
