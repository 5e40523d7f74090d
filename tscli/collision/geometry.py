"""Batched distance primitives in torch: segments, points, boxes and cylinders.

Layout: coordinates first. A point or vector tensor is (3, ...), so x, y and z are three
contiguous rows; every function works on any trailing batch shape `(...)` (broadcasting) and
never loops over it. On the 2-core CPU this layout made the small batched ops several times
faster than (..., 3) tensors, whose 3-wide reductions and masked selects are slow; for the
same reason the code uses arithmetic (clamps, sign, blends with 0/1 floats) instead of
`torch.where` and boolean masks in the hot loops.

Capsule distances are segment distances minus radii: the functions here work on the segment
(the capsule's core) and the caller subtracts the radius.

Boxes and cylinders use the signed distance function (SDF) of the convex shape in its own
frame. The SDF of a convex set is convex and 1-Lipschitz, so along a segment
p(t) = a + t (b - a), t in [0, 1], it is a convex function of t with Lipschitz constant
|b - a|. A golden-section search keeps a bracket of width w that contains a minimiser; the best
value found, minus |b - a| * w, is therefore a guaranteed lower bound of the true minimum
(`segment_sdf_lower_bound`). That subtraction is what makes the obstacle check conservative.
"""

from __future__ import annotations

import math

import torch

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
"""Golden ratio conjugate (0.618...): the bracket shrinks by this factor per iteration."""

NO_AXIS = 1e6
"""Stand-in half-extent for the unused second axis of a cylinder (makes that term vanish)."""

_EPS = 1e-12


def dot(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Dot product of (3, ...) tensors → (...)."""
    return (u * v).sum(0)


def norm(u: torch.Tensor) -> torch.Tensor:
    """Euclidean norm of a (3, ...) tensor → (...)."""
    return (u * u).sum(0).sqrt()


def segment_segment_distance(
    p0: torch.Tensor, p1: torch.Tensor, q0: torch.Tensor, q1: torch.Tensor
) -> torch.Tensor:
    """Distance between segments p0–p1 and q0–q1, each (3, ...) → (...).

    Branch-free form of the clamped closed form (Ericson, Real-Time Collision Detection 5.1.9):
    s from the unconstrained optimum, clamped; t = projection of p(s) on the second segment,
    clamped; s = projection of q(t) on the first, clamped. This equals Ericson's case analysis
    (the last step re-derives his clamped branches and cannot increase the distance of an
    optimal pair), and zero-length and parallel segments fall out of the clamps. The value is
    the distance between two actual points of the segments.
    """
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = dot(d1, d1)
    e = dot(d2, d2)
    f = dot(d2, r)
    c = dot(d1, r)
    b = dot(d1, d2)
    denom = (a * e - b * b).clamp_min_(1e-30)
    s = ((b * f - c * e) / denom).clamp_(0.0, 1.0)
    t = ((b * s + f) / e.clamp_min(_EPS)).clamp_(0.0, 1.0)
    s = ((b * t - c) / a.clamp_min(_EPS)).clamp_(0.0, 1.0)
    return norm(r + s * d1 - t * d2)


def point_segment_distance(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Distance from points p (3, ...) to segments a–b (3, ...) → (...) (broadcasting)."""
    ab = b - a
    ap = p - a
    s = (dot(ap, ab) / dot(ab, ab).clamp_min(_EPS)).clamp_(0.0, 1.0)
    return norm(ap - s * ab)


def cylinder_core(radius: torch.Tensor, half_length: torch.Tensor) -> torch.Tensor:
    """The `core` (3, ...) of a cylinder for `convex_sdf` from radius and half-length (...)."""
    return torch.stack((radius, torch.full_like(radius, NO_AXIS), half_length))


def convex_sdf(p: torch.Tensor, core: torch.Tensor, cylinder: torch.Tensor) -> torch.Tensor:
    """Signed distance of local points p (3, ...) to a box or a cylinder (negative inside).

    Args:
        p: points in the shape's own frame (3, ...).
        core: box half-extents (hx, hy, hz), or `cylinder_core` (radius, NO_AXIS, half_length)
            for a cylinder along local z (3, ...).
        cylinder: 1.0 for cylinders, 0.0 for boxes (...).
    """
    return _sdf(p, core, cylinder, _keep(cylinder))


def _keep(cylinder: torch.Tensor) -> torch.Tensor:
    box = 1.0 - cylinder
    return torch.stack((box, box, torch.ones_like(box)))


def _sdf(p: torch.Tensor, core: torch.Tensor, cylinder: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    # Box: q = |p| - h. Cylinder: q = (hypot(x, y) - r, -NO_AXIS, |z| - half_length). Then the
    # usual |max(q, 0)| + min(max_i q_i, 0).
    q = p.abs().mul_(keep)
    q[0].addcmul_(cylinder, torch.hypot(p[0], p[1]))
    q.sub_(core)
    return q.clamp_min(0.0).square_().sum(0).sqrt_() + q.amax(0).clamp_max_(0.0)


def segment_sdf_lower_bound(
    a: torch.Tensor, b: torch.Tensor, core: torch.Tensor, cylinder: torch.Tensor, iterations: int
) -> torch.Tensor:
    """A guaranteed lower bound of min over the segment a–b of `convex_sdf` → (N,).

    a, b: segment ends in the shape frame (3, N); core (3, N) and cylinder (N,) as in
    `convex_sdf`. Golden-section search over t in [0, 1] with `iterations` new evaluations
    after the first two; the result is the best value found minus |b - a| times the final
    bracket width, so it is never above the true minimum (and within that bound of it). The
    bracket width is the same for every element, so only its left end and the two interior
    values are tracked.
    """
    d = b - a
    length = norm(d)
    keep = _keep(cylinder)

    def f(t: torch.Tensor) -> torch.Tensor:
        return _sdf(torch.addcmul(a, d, t), core, cylinder, keep)

    inner = 1.0 - GOLDEN  # interior points sit at lo + inner * w and lo + GOLDEN * w
    lo = torch.zeros_like(length)
    fc = f(lo + inner)
    fx = f(lo + GOLDEN)
    width = 1.0
    for _ in range(iterations):
        # right = 1 where fc > fx: a minimiser lies in [lo + inner * w, lo + w]; move lo up.
        right = (fc - fx).sign_().clamp_min_(0.0)
        lo.add_(right, alpha=inner * width)
        width *= GOLDEN
        # New point: the upper interior point if the bracket moved right, else the lower one.
        fnew = f(torch.add(lo, right, alpha=(GOLDEN - inner) * width).add_(inner * width))
        fc, fx = torch.addcmul(fnew, right, fx - fnew), torch.addcmul(fc, right, fnew - fc)
    return torch.minimum(fc, fx) - length * width
