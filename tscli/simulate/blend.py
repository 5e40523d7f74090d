"""Blending zones: the corner at a target with `zone_m` > 0 cut by a curve the TCP passes within the zone.

    blend = corner_blend(setup, into, out, center, zone_m)   # or a reason string
    into[:blend.keep_in], blend.curve, out[blend.skip_out:]  # the blended path

A free move into a target and the free move out of it meet at the target's joints q_t. The zone
is a sphere of radius r around the target's TCP position, r = zone_m, capped at half the TCP
distance to the previous and to the next target (so neighbouring zones never overlap, as a
controller shrinks overlapping zones). The blended path follows the move in up to where its TCP
enters the sphere (joints q_a, found on the edge that crosses it), then a cubic Bézier in
joint space from q_a to q_b tangent to the moves' edges there (for straight moves into and out of
q_t, as joint_path's, the quadratic Bézier with q_t as its control point: `bezier`),
then the move out from where its TCP leaves the sphere (q_b). The curve's TCP is checked to stay
within zone_m of the target (its samples' distance, measured by FK); where it does not, r is
shrunk (BLEND_SHRINK, at most BLEND_TRIES times) and the blend refused after that.

The caller (`tscli.simulate.runner`) retimes the joined path (the edges into and out of the
curve split to its spacing by `densify`) without a stop at the target and checks it with the one
checker; a blend that collides falls back to the exact stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from tscli.simulate.setup import RobotSetup

BLEND_STEP_RAD = 0.01
"""The Bézier's samples are no further apart than this in any joint."""
CROSSING_SAMPLES = 64
"""Samples of the edge that crosses the zone's sphere, to find where the TCP crosses it."""
BLEND_SHRINK = 0.7
BLEND_TRIES = 4
OUTSIDE_ZONE = "outside_zone"
"""A blend's reason when its curve's TCP left zone_m of the target even after shrinking."""
ZONE_TOO_SMALL = "zone_within_tolerance"
"""The move into the target ends farther from it than the zone's radius: nothing to blend."""


@dataclass
class CornerBlend:
    """The blended path through one corner.

    Attributes:
        curve: (C, n) q_a, the Bézier's samples, q_b.
        keep_in: the rows of the move in kept before q_a (`into[:keep_in]`).
        skip_out: the first row of the move out kept after q_b (`out[skip_out:]`).
        radius_m: the sphere's radius used (≤ zone_m).
        max_distance_m: the largest TCP distance from the target along the curve (≤ zone_m).
        min_distance_m: the smallest (the curve's closest approach, before retiming).
    """

    curve: torch.Tensor
    keep_in: int
    skip_out: int
    radius_m: float
    max_distance_m: float
    min_distance_m: float


def _crossing(setup: RobotSetup, q_out: torch.Tensor, q_in: torch.Tensor, center: torch.Tensor,
              radius: float) -> torch.Tensor:
    """The first joints (n,) on the joint edge q_out → q_in (q_out's TCP outside the sphere, q_in's
    inside) whose TCP is inside the sphere, to 1/CROSSING_SAMPLES of the edge."""
    s = torch.linspace(0.0, 1.0, CROSSING_SAMPLES + 1, dtype=q_out.dtype)[1:, None]
    states = q_out[None] + s * (q_in - q_out)[None]
    inside = (setup.tcp_poses(states)[:, :3, 3].double() - center).norm(dim=-1) <= radius
    return states[int(inside.float().argmax())]


def _unit(v: torch.Tensor, fallback: torch.Tensor) -> torch.Tensor:
    norm = float(v.norm())
    return v / norm if norm > 1e-12 else fallback / max(float(fallback.norm()), 1e-12)


def bezier(q_a: torch.Tensor, q_t: torch.Tensor, q_b: torch.Tensor, d_in: torch.Tensor | None = None,
           d_out: torch.Tensor | None = None, step_rad: float = BLEND_STEP_RAD) -> torch.Tensor:
    """(M, n) interior samples (its ends excluded) of the cubic Bézier q_a → q_b leaving q_a along
    the unit direction d_in and arriving at q_b along d_out, its inner control points
    2/3 |q_t - q_a| and 2/3 |q_b - q_t| from the ends (the corner q_t's distances): with d_in
    towards q_t and d_out away from it (straight moves into and out of the corner) it is the
    quadratic Bézier with control point q_t. Consecutive samples (and the ends) are no further
    apart than step_rad in any joint."""
    d_in = _unit(q_t - q_a if d_in is None else d_in, q_t - q_a)
    d_out = _unit(q_b - q_t if d_out is None else d_out, q_b - q_t)
    p1 = q_a + (2.0 / 3.0) * float((q_t - q_a).norm()) * d_in
    p2 = q_b - (2.0 / 3.0) * float((q_b - q_t).norm()) * d_out
    span = 3.0 * max(float((p1 - q_a).abs().amax()), float((p2 - p1).abs().amax()), float((q_b - p2).abs().amax()))
    count = max(2, math.ceil(span / step_rad))
    s = torch.arange(1, count, dtype=q_a.dtype)[:, None] / count
    return ((1 - s) ** 3 * q_a[None] + 3 * s * (1 - s) ** 2 * p1[None] + 3 * s ** 2 * (1 - s) * p2[None]
            + s ** 3 * q_b[None])


def densify(rows: torch.Tensor, step_rad: float = BLEND_STEP_RAD) -> torch.Tensor:
    """rows (K, n) with each edge split evenly so that no two consecutive rows are further apart
    than step_rad in any joint (the edges next to a Bézier: the spline TOPP-RA times through the
    rows then follows them instead of swinging between a far-apart row and the curve's dense
    samples)."""
    if rows.shape[0] < 2:
        return rows
    delta = rows[1:] - rows[:-1]
    parts = (delta.abs().amax(dim=1) / step_rad).ceil().clamp_min(1).long()
    edge = torch.repeat_interleave(torch.arange(rows.shape[0] - 1), parts)
    first = torch.cumsum(parts, 0) - parts
    s = (torch.arange(edge.numel()) - first[edge]).to(rows.dtype) / parts[edge].to(rows.dtype)
    return torch.cat([rows[edge] + s[:, None] * delta[edge], rows[-1:]])


def corner_blend(setup: RobotSetup, into: torch.Tensor, out: torch.Tensor, center: torch.Tensor,
                 zone_m: float) -> CornerBlend | str:
    """The blended path through the corner where `into` (A, n) (its last row the target's joints)
    meets `out` (B, n) (its first row the same joints), in the module docstring's way; `center`
    (3,) the target's TCP position (base frame). A reason string where there is no blend."""
    q_t = into[-1]
    tcp_in = setup.tcp_poses(into)[:, :3, 3].double()
    tcp_out = setup.tcp_poses(out)[:, :3, 3].double()
    d_in, d_out = (tcp_in - center).norm(dim=-1), (tcp_out - center).norm(dim=-1)
    radius = min(zone_m, 0.5 * float(d_in[0]), 0.5 * float(d_out[-1]))
    for _ in range(BLEND_TRIES + 1):
        if radius <= float(d_in[-1]) or radius <= float(d_out[0]):
            return ZONE_TOO_SMALL
        outside_in = (d_in > radius).nonzero()
        outside_out = (d_out > radius).nonzero()
        k, m = int(outside_in[-1]), int(outside_out[0])  # last row of the move in outside, first of the move out
        q_a = _crossing(setup, into[k], into[k + 1], center, radius)
        q_b = _crossing(setup, out[m], out[m - 1], center, radius)
        curve = torch.cat([q_a[None], bezier(q_a, q_t, q_b, into[k + 1] - into[k], out[m] - out[m - 1]), q_b[None]])
        d = (setup.tcp_poses(curve)[:, :3, 3].double() - center).norm(dim=-1)
        if float(d.max()) <= zone_m:
            return CornerBlend(curve, k + 1, m, radius, float(d.max()), float(d.min()))
        radius *= BLEND_SHRINK
    return OUTSIDE_ZONE
