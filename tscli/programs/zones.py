"""A move's blend radius (`zone_m`, 0 = exact stop) in each format's terms.

- FANUC: 0 → `FINE`; > 0 → `CNTk`, k = 100 × radius / (half the shorter of the TCP moves into and
  out of the point), at least 1, at most 100. FANUC's CNT is not a distance (how much of the
  corner the controller cuts also depends on speed): this k is an approximation.
- RAPID: 0 → `fine`; > 0 → the largest standard zonedata `zN` whose TCP radius is at most the
  radius (`z0`, 0.3 mm, for a smaller one).
- URScript: 0 → `r=0`; > 0 → `r` = the radius in metres, at most 0.49 × the shorter of the TCP
  moves into and out of the point (URScript skips blends that overlap).
"""

from __future__ import annotations

import numpy as np

RAPID_ZONES_MM = ((0, 0.3), (1, 1.0), (5, 5.0), (10, 10.0), (15, 15.0), (20, 20.0), (30, 30.0), (40, 40.0),
                  (50, 50.0), (60, 60.0), (80, 80.0), (100, 100.0), (150, 150.0), (200, 200.0))
"""(N of zN, its TCP zone radius in mm): RAPID's predefined zonedata."""
UR_BLEND_SHARE = 0.49


def neighbour_lengths(points, index: int) -> float:
    """The shorter TCP distance (m) from point `index` to the one before and the one after (inf
    for a missing neighbour)."""
    here = points[index].tcp_base[:3, 3]
    lengths = [float(np.linalg.norm(points[j].tcp_base[:3, 3] - here)) for j in (index - 1, index + 1)
               if 0 <= j < len(points)]
    return min(lengths) if lengths else float("inf")


def fanuc_zone(zone_m: float, points, index: int) -> str:
    if zone_m <= 0:
        return "FINE"
    half = neighbour_lengths(points, index) / 2.0
    if not (0 < half < float("inf")):  # no neighbour, or one the TCP does not move to: the widest blend
        return "CNT100"
    return f"CNT{min(100, max(1, int(round(100.0 * zone_m / half))))}"


def rapid_zone(zone_m: float) -> str:
    if zone_m <= 0:
        return "fine"
    mm = zone_m * 1000.0
    name = RAPID_ZONES_MM[0][0]
    for n, radius in RAPID_ZONES_MM:
        if radius <= mm + 1e-9:
            name = n
    return f"z{name}"


def urscript_blend(zone_m: float, points, index: int) -> float:
    if zone_m <= 0:
        return 0.0
    return float(min(zone_m, UR_BLEND_SHARE * neighbour_lengths(points, index)))
