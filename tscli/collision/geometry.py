"""Batched distance primitives in torch: segments, points, boxes and cylinders.

Every function works on tensors with any leading batch shape `(...)` and never loops over
the batch. Capsule distances are segment distances minus radii, so the functions here work
on the segment (the capsule's core) and the caller subtracts the radius.

Box and cylinder distances use the signed distance function (SDF) of the convex shape in its
own frame. The SDF of a convex set is convex and 1-Lipschitz, so along a segment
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

_EPS = 1e-12
_PARALLEL = 1e-6
_NO_AXIS = 1e6
"""Stand-in half-extent for the unused second axis of a cylinder (makes that term vanish)."""


def _dot(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    return (x * y).sum(-1)


def segment_segment_distance(
    p0: torch.Tensor, p1: torch.Tensor, q0: torch.Tensor, q1: torch.Tensor
) -> torch.Tensor:
    """Distance between segments p0–p1 and q0–q1, each (..., 3) → (...,).

    Closed form (Ericson, Real-Time Collision Detection 5.1.9), with zero-length and parallel
    segments handled. The returned value is the distance between two actual points of the
    segments, so rounding can only move it up by a second-order amount near a minimum.
    """
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    a_safe = a.clamp_min(_EPS)
    e_safe = e.clamp_min(_EPS)
    denom = a * e - b * b
    general = denom > _PARALLEL * a * e
    s = torch.where(general, ((b * f - c * e) / torch.where(general, denom, 1.0)).clamp(0.0, 1.0), 0.0)
    t = (b * s + f) / e_safe
    s = torch.where(t < 0.0, (-c / a_safe).clamp(0.0, 1.0), torch.where(t > 1.0, ((b - c) / a_safe).clamp(0.0, 1.0), s))
    t = t.clamp(0.0, 1.0)
    p_degen = a <= _EPS
    q_degen = e <= _EPS
    s = torch.where(p_degen, 0.0, torch.where(q_degen, (-c / a_safe).clamp(0.0, 1.0), s))
    t = torch.where(q_degen, 0.0, torch.where(p_degen, (f / e_safe).clamp(0.0, 1.0), t))
    gap = (p0 + s.unsqueeze(-1) * d1) - (q0 + t.unsqueeze(-1) * d2)
    return torch.linalg.vector_norm(gap, dim=-1)


def point_segment_distance(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Distance from points p (..., 3) to segments a–b (..., 3) → (...,)."""
    ab = b - a
    s = (_dot(p - a, ab) / _dot(ab, ab).clamp_min(_EPS)).clamp(0.0, 1.0)
    return torch.linalg.vector_norm(p - (a + s.unsqueeze(-1) * ab), dim=-1)


def convex_sdf(p: torch.Tensor, core: torch.Tensor, is_cylinder: torch.Tensor) -> torch.Tensor:
    """Signed distance of local points p (..., 3) to a box or a cylinder (negative inside).

    Args:
        p: points in the shape's own frame (..., 3).
        core: box half-extents (hx, hy, hz), or for a cylinder (radius, unused, half_length)
            along local z (..., 3).
        is_cylinder: float 1.0 for cylinders, 0.0 for boxes (...,).
    """
    ap = p.abs()
    radial = torch.linalg.vector_norm(p[..., :2], dim=-1)
    q0 = ap[..., 0] + is_cylinder * (radial - ap[..., 0]) - core[..., 0]
    q1 = ap[..., 1] - core[..., 1] - is_cylinder * _NO_AXIS
    q2 = ap[..., 2] - core[..., 2]
    q = torch.stack((q0, q1, q2), dim=-1)
    outside = torch.linalg.vector_norm(q.clamp_min(0.0), dim=-1)
    inside = q.amax(dim=-1).clamp_max(0.0)
    return outside + inside


def segment_sdf_lower_bound(
    a: torch.Tensor, b: torch.Tensor, core: torch.Tensor, is_cylinder: torch.Tensor, iterations: int
) -> torch.Tensor:
    """A guaranteed lower bound of min over the segment a–b of `convex_sdf` → (...,).

    a, b: segment ends in the shape frame (..., 3); core, is_cylinder as in `convex_sdf`.
    Golden-section search over t in [0, 1] with `iterations` new evaluations after the first
    two; the result is the best value found minus |b - a| times the final bracket width, so it
    is never above the true minimum (and within that bound of it).
    """
    d = b - a
    length = torch.linalg.vector_norm(d, dim=-1)

    def f(t: torch.Tensor) -> torch.Tensor:
        return convex_sdf(a + t.unsqueeze(-1) * d, core, is_cylinder)

    lo = torch.zeros_like(length)
    hi = torch.ones_like(length)
    c = hi - GOLDEN
    x = lo + GOLDEN
    fc, fx = f(c), f(x)
    width = 1.0
    for _ in range(iterations):
        left = fc < fx  # a minimiser lies in [lo, x]
        lo = torch.where(left, lo, c)
        hi = torch.where(left, x, hi)
        width *= GOLDEN
        keep = torch.where(left, c, x)
        fkeep = torch.where(left, fc, fx)
        new = torch.where(left, hi - GOLDEN * width, lo + GOLDEN * width)
        fnew = f(new)
        c = torch.where(left, new, keep)
        fc = torch.where(left, fnew, fkeep)
        x = torch.where(left, keep, new)
        fx = torch.where(left, fkeep, fnew)
    best = torch.minimum(fc, fx)
    return best - length * width
