"""Waypoints: the fewest rows of a joint path whose joint-space interpolation stays near it.

    keep = subsample(rows, tcp, tolerance_m=0.001)        # indices into rows, first and last kept
    deviation_m(rows, keep, tcp)                          # (R,) what joint interpolation between them misses

Used by the robot programs (`tscli.programs.build`: a program's joint moves) and by the retiming
of the policy's segments (`tscli.simulate.runner.waypoint_rows`).

Between two kept rows a and b the path moves by joint interpolation; a row k between them is
compared with the interpolated configuration at k's share of the joint-space arc length from a
to b: the distance of the two TCP positions. `subsample` keeps a row only where dropping it would
take that distance past `tolerance_m` (greedy from the start: the furthest b, found by doubling
then bisection, with every row in between within the tolerance).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

DEFAULT_TOLERANCE_M = 0.001
"""The TCP deviation the joint interpolation between the kept rows may have from the rows (1 mm)."""

TcpFn = Callable[[np.ndarray], np.ndarray]
"""(B, n) joints → (B, 3) TCP positions (m)."""


def interpolate(rows: np.ndarray, a: int, b: int) -> np.ndarray:
    """(b - a - 1, n) the joint line rows[a] → rows[b] at the arc-length shares of rows a+1 .. b-1."""
    seg = rows[a:b + 1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seg, axis=0), axis=1))])
    share = s[1:-1] / s[-1] if s[-1] > 0 else np.zeros(max(0, b - a - 1))
    return rows[a][None] + share[:, None] * (rows[b] - rows[a])[None]


def span_deviation(rows: np.ndarray, positions: np.ndarray, a: int, b: int, tcp: TcpFn) -> np.ndarray:
    """(b - a - 1,) TCP distance (m) of rows a+1 .. b-1 (positions (R, 3)) from the joint line a → b."""
    if b - a < 2:
        return np.zeros(0)
    return np.linalg.norm(tcp(interpolate(rows, a, b)) - positions[a + 1:b], axis=1)


def subsample(rows: np.ndarray, tcp: TcpFn, tolerance_m: float = DEFAULT_TOLERANCE_M,
              positions: np.ndarray | None = None) -> list[int]:
    """Indices of rows (R, n) to keep (module docstring), 0 and R - 1 always.

    Args:
        tcp: FK of the TCP position. positions: (R, 3) tcp(rows), if already computed.
    """
    rows = np.asarray(rows, dtype=np.float64)
    count = rows.shape[0]
    if count <= 2:
        return list(range(count))
    positions = tcp(rows) if positions is None else positions

    def fits(a: int, b: int) -> bool:
        d = span_deviation(rows, positions, a, b, tcp)
        return d.size == 0 or float(d.max()) <= tolerance_m

    keep, a = [0], 0
    while a < count - 1:
        good, step = a + 1, 1
        while good + step <= count - 1 and fits(a, good + step):
            good += step
            step *= 2
        bad = min(good + step, count - 1)
        if bad > good and not fits(a, bad):
            while bad - good > 1:  # fits(a, good), not fits(a, bad)
                mid = (good + bad) // 2
                good, bad = (mid, bad) if fits(a, mid) else (good, mid)
        elif bad > good:
            good = bad
        keep.append(good)
        a = good
    return keep


def deviation_m(rows: np.ndarray, keep: list[int], tcp: TcpFn, positions: np.ndarray | None = None) -> np.ndarray:
    """(R,) TCP distance of every row from the joint interpolation between the kept rows (0 at them)."""
    rows = np.asarray(rows, dtype=np.float64)
    positions = tcp(rows) if positions is None else positions
    out = np.zeros(rows.shape[0])
    for a, b in zip(keep[:-1], keep[1:]):
        out[a + 1:b] = span_deviation(rows, positions, a, b, tcp)
    return out
