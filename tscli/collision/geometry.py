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
        core: box half-extents (hx, hy, hz), or for a cylinder (radius, NO_AXIS, half_length)
            along local z (..., 3); see `cylinder_core`.
        is_cylinder: bool (..., 1): cylinder (True) or box (False).

    A cylinder point is first folded to (radial distance, 0, z), after which the box formula
    with the cylinder's core gives the cylinder's SDF (the huge second half-extent makes the
    y term vanish).
    """
    folded = torch.cat((torch.linalg.vector_norm(p[..., :2], dim=-1, keepdim=True), torch.zeros_like(p[..., :1]), p[..., 2:]), -1)
    q = torch.where(is_cylinder, folded, p).abs_().sub_(core)
    return torch.linalg.vector_norm(q.clamp_min(0.0), dim=-1) + q.amax(dim=-1).clamp_max_(0.0)


def cylinder_core(radius: torch.Tensor, half_length: torch.Tensor) -> torch.Tensor:
    """The `core` (..., 3) of a cylinder for `convex_sdf` from radius and half-length (...,)."""
    return torch.stack((radius, torch.full_like(radius, _NO_AXIS), half_length), dim=-1)


def segment_sdf_lower_bound(
    a: torch.Tensor, b: torch.Tensor, core: torch.Tensor, is_cylinder: torch.Tensor, iterations: int
) -> torch.Tensor:
    """A guaranteed lower bound of min over the segment a–b of `convex_sdf` → (...,).

    a, b: segment ends in the shape frame (..., 3); core, is_cylinder as in `convex_sdf`.
    Golden-section search over t in [0, 1] with `iterations` new evaluations after the first
    two; the result is the best value found minus |b - a| times the final bracket width, so it
    is never above the true minimum (and within that bound of it). The bracket width is the
    same for every element, so only its left end and the two interior values are tracked.
    """
    d = b - a
    length = torch.linalg.vector_norm(d, dim=-1)

    def f(t: torch.Tensor) -> torch.Tensor:
        return convex_sdf(torch.addcmul(a, t.unsqueeze(-1), d), core, is_cylinder)

    inner = 1.0 - GOLDEN  # interior points sit at lo + inner * w and lo + GOLDEN * w
    lo = torch.zeros_like(length)
    fc = f(lo + inner)
    fx = f(lo + GOLDEN)
    width = 1.0
    for _ in range(iterations):
        right = fc >= fx  # a minimiser lies in [lo + inner * w, lo + w]: move lo up
        lo = lo.add(right, alpha=inner * width)
        width *= GOLDEN
        # New point: lower interior point if the bracket kept its left part, else the upper one.
        fnew = f(lo.add(right, alpha=(GOLDEN - inner) * width).add_(inner * width))
        fc, fx = torch.where(right, fx, fnew), torch.where(right, fnew, fc)
    best = torch.minimum(fc, fx)
    return best - length * width
