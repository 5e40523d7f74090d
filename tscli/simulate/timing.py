"""Time parameterization of a checked joint path under the joint velocity, acceleration and jerk limits.

    limits = joint_limits(pack)                        # the pack's, or estimated (limits.source says)
    timed = retime_path(waypoints, limits)             # rest to rest along the waypoints (K, n)
    timed.times, timed.positions, timed.velocities, timed.accelerations   # sampled every SAMPLE_S

Two libraries, each where it is exact:

- a straight joint line (two distinct waypoints, or waypoints in order along one line:
  `on_one_line`): Ruckig (`ruckig`, the community version: state to state) on the path
  parameter s ∈ [0, L] along the line, so the joints stay on the
  line and arrive together: the limits of s are the tightest of each joint's limit divided by
  its share of the line. With jerk limits the profile is jerk-limited (S-curve), without them
  trapezoidal (infinite jerk).
- any other path: TOPP-RA (`toppra`: time-optimal path following under velocity and
  acceleration limits, no jerk limits) along a cubic spline through the waypoints, parametrised
  by their cumulative joint-space distance. The spline passes through every waypoint; between
  them it may deviate a little from the straight edges, which is why the caller checks the
  sampled trajectory again. TOPP-RA enforces the limits at its gridpoints; a limit exceeded
  between them (at a sample or midway) is tightened and the path solved again.

Both start and end at rest. `extra` adds path coordinates with their own velocity limit (a
TCP arc length with a TCP speed limit, the waypoint index with none: `tscli.simulate.runner`);
the trajectory follows them, and `TimedPath.extra` holds their values at the samples.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

SAMPLE_S = 0.01
"""Time between the samples of a retimed trajectory (s)."""
DEFAULT_RAMP_S = 0.5
"""A pack without acceleration limits: each joint is taken to reach its velocity limit in this time."""
DUPLICATE_RAD = 1e-9
"""Consecutive waypoints closer than this in every joint are one."""
MAX_GRIDPOINTS = 1000
"""TOPP-RA's grid: the waypoints' path positions, thinned to at most this many, at least MIN_GRIDPOINTS."""
MIN_GRIDPOINTS = 100
GRID_STEP_RAD = 0.02
"""TOPP-RA's grid spacing along the path (joint-space distance): at most GRID_STEP_RAD and at most
1 / MIN_GRIDPOINTS of the path, within MAX_GRIDPOINTS (`_grid`)."""
END_REFINE = 8
"""The first and last grid interval are halved this many times towards the path's ends (`_grid`)."""
MAX_TIGHTENING = 4
LIMIT_SLACK = 1e-3
"""TOPP-RA holds the limits at its gridpoints; where the sampled trajectory (and the midpoints
between samples) exceeds a limit by more than LIMIT_SLACK, that limit is tightened by the excess
and the path solved again, at most MAX_TIGHTENING times."""
TIMINGS = ("retimed", "velocity")
"""`simulate --timing`: retimed (this module) or velocity (each edge at the velocity limits, no acceleration)."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits for retiming (n,) each; jerk None: not jerk-limited."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None
    source: str


def joint_limits(pack) -> JointLimits:
    """The pack's velocity, acceleration and jerk limits; without acceleration limits, each
    joint's velocity limit / DEFAULT_RAMP_S (an estimate, said so in `source`)."""
    velocity = np.asarray(pack.velocity, dtype=np.float64)
    if pack.acceleration is None:
        return JointLimits(velocity, velocity / DEFAULT_RAMP_S, None,
                           f"estimate: the pack has no acceleration limits; each joint reaches its velocity limit in "
                           f"{DEFAULT_RAMP_S} s (acceleration = velocity / {DEFAULT_RAMP_S} s)")
    jerk = None if pack.jerk is None else np.asarray(pack.jerk, dtype=np.float64)
    return JointLimits(velocity, np.asarray(pack.acceleration, dtype=np.float64), jerk, pack.limits_source)


@dataclass
class TimedPath:
    """A retimed path sampled in time, row 0 the start (at rest), the last row the end (at rest).

    Attributes:
        times: (S,) seconds from the start. positions, velocities, accelerations: (S, n).
        duration: seconds (times[-1]).
        method: "ruckig", "toppra", "ruckig-stops" or "none" (no motion).
        extra: (S, m) the `extra` path coordinates at the samples (None without them).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    duration: float
    method: str
    extra: np.ndarray | None = None


UNBOUNDED = 1e12
"""The velocity or acceleration limit given to a path coordinate that has none (TOPP-RA needs a number)."""


def distinct(waypoints: np.ndarray) -> np.ndarray:
    """Indices of the waypoints (K, n) that differ from the one before by more than DUPLICATE_RAD
    in a joint; the first always."""
    step = np.abs(np.diff(waypoints, axis=0)).max(axis=1) > DUPLICATE_RAD
    return np.concatenate([[0], np.nonzero(step)[0] + 1])


COLLINEAR_RAD = 1e-6
"""Waypoints no further than this (in joint space) from the straight line of their ends, in order along it,
are that line (a joint line sampled at control steps: Ruckig times it exactly)."""


def on_one_line(points: np.ndarray, tolerance: float = COLLINEAR_RAD) -> bool:
    """Whether the points (K, n) lie on the straight line points[0] → points[-1], in order along it."""
    axis = points[-1] - points[0]
    length2 = float(axis @ axis)
    if length2 == 0.0:
        return False
    s = (points - points[0]) @ axis / length2
    off = np.linalg.norm(points - (points[0] + s[:, None] * axis), axis=1)
    return bool(off.max() <= tolerance and np.all(np.diff(s) >= 0.0))


def retime_path(waypoints: np.ndarray, limits: JointLimits, sample_s: float = SAMPLE_S,
                extra: np.ndarray | None = None, extra_velocity: np.ndarray | None = None,
                stops: bool = False) -> TimedPath:
    """The fastest rest-to-rest motion along waypoints (K, n) within `limits` (module docstring),
    sampled every `sample_s` (the end included).

    Args:
        extra: (K, m) further path coordinates (e.g. the TCP's arc length), each with a velocity
            limit `extra_velocity` (m,) (inf: none); they bound the speed along the path, and their
            values at the samples are returned in `TimedPath.extra`.

    Where TOPP-RA finds no parameterization, or with `stops`, the path stops at every waypoint
    (method "ruckig-stops": exactly the waypoints' straight edges).
    """
    waypoints = np.asarray(waypoints, dtype=np.float64)
    keep = distinct(waypoints)
    points = waypoints[keep]
    n = waypoints.shape[1]
    if extra is not None:
        extra = np.asarray(extra, dtype=np.float64)[keep]
        extra_velocity = np.asarray(extra_velocity, dtype=np.float64)
    if points.shape[0] < 2:
        zero = np.zeros((1, n))
        return TimedPath(np.zeros(1), waypoints[-1:].copy(), zero, zero.copy(), 0.0, "none",
                         None if extra is None else extra[-1:].copy())
    if stops:
        return _stops(points, limits, sample_s, extra, extra_velocity)
    if points.shape[0] == 2 or (extra is None and on_one_line(points)):
        return _line(points[0], points[-1], limits, sample_s, extra, extra_velocity)
    try:
        return _toppra(points, limits, sample_s, extra, extra_velocity)
    except RuntimeError:
        return _stops(points, limits, sample_s, extra, extra_velocity)


def _stops(points: np.ndarray, limits: JointLimits, sample_s: float, extra: np.ndarray | None,
           extra_velocity: np.ndarray | None) -> TimedPath:
    """Rest to rest along each edge of the points (where TOPP-RA finds no parameterization):
    slower, never infeasible."""
    parts = [_line(points[i], points[i + 1], limits, sample_s, None if extra is None else extra[i:i + 2],
                   extra_velocity) for i in range(points.shape[0] - 1)]
    offsets = np.concatenate([[0.0], np.cumsum([p.duration for p in parts])])
    times = np.concatenate([parts[0].times[:1]] + [p.times[1:] + t for p, t in zip(parts, offsets)])
    stack = lambda name: np.concatenate([getattr(parts[0], name)[:1]] + [getattr(p, name)[1:] for p in parts])  # noqa: E731
    return TimedPath(times, stack("positions"), stack("velocities"), stack("accelerations"), float(offsets[-1]),
                     "ruckig-stops", None if extra is None else stack("extra"))


def sample_times(duration: float, sample_s: float) -> np.ndarray:
    """0, sample_s, 2 sample_s, ... and the duration itself (no gap shorter than 1e-9 s before it)."""
    count = max(0, math.ceil(duration / sample_s - 1e-9) - 1)
    return np.concatenate([np.arange(count + 1) * sample_s, [duration]]) if duration > 0 else np.zeros(1)


def _line(q0: np.ndarray, q1: np.ndarray, limits: JointLimits, sample_s: float,
          extra: np.ndarray | None, extra_velocity: np.ndarray | None) -> TimedPath:
    """Ruckig on the path parameter of the straight line q0 → q1."""
    import ruckig

    delta = q1 - q0
    length = float(np.linalg.norm(delta))
    share = np.abs(delta) / length  # joint j moves share_j per unit of s
    moving = share > 0
    v_s = float(np.min(limits.velocity[moving] / share[moving]))
    a_s = float(np.min(limits.acceleration[moving] / share[moving]))
    j_s = math.inf if limits.jerk is None else float(np.min(limits.jerk[moving] / share[moving]))
    if extra is not None:  # extra coordinates grow linearly along the line too
        e_share = np.abs(extra[1] - extra[0]) / length
        e_moving = (e_share > 0) & np.isfinite(extra_velocity)
        if e_moving.any():
            v_s = min(v_s, float(np.min(extra_velocity[e_moving] / e_share[e_moving])))
    otg = ruckig.Ruckig(1)
    inp, traj = ruckig.InputParameter(1), ruckig.Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [length]
    inp.current_velocity = inp.current_acceleration = inp.target_velocity = inp.target_acceleration = [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_s], [a_s], [j_s]
    result = otg.calculate(inp, traj)
    if result != ruckig.Result.Working:
        raise RuntimeError(f"ruckig: {result} on a line of {length:.6g} rad")
    times = sample_times(traj.duration, sample_s)
    s = np.empty((times.size, 3))
    for i, t in enumerate(times):
        p, v, a = traj.at_time(float(t))
        s[i] = (p[0], v[0], a[0])
    s[-1] = (length, 0.0, 0.0)
    u = delta / length
    positions = q0[None] + s[:, :1] * u[None]
    positions[-1] = q1
    along = None if extra is None else extra[0][None] + s[:, :1] / length * (extra[1] - extra[0])[None]
    return TimedPath(times, positions, s[:, 1:2] * u[None], s[:, 2:3] * u[None], float(traj.duration), "ruckig",
                     along)


def _grid(ss: np.ndarray) -> np.ndarray:
    """TOPP-RA gridpoints: the waypoints' path positions thinned to MAX_GRIDPOINTS, or each
    interval subdivided evenly to at most min(path length / MIN_GRIDPOINTS, GRID_STEP_RAD) (wider
    where that would pass MAX_GRIDPOINTS), so that the grid is as fine between far-apart waypoints
    as between close ones; then the first and last
    interval halved END_REFINE times towards the ends, where the path starts and stops at rest
    (TOPP-RA's path acceleration is constant per interval: a ramp shorter than one interval would
    otherwise be stretched over it)."""
    if ss.size > MAX_GRIDPOINTS:
        pick = np.unique(np.round(np.linspace(0, ss.size - 1, MAX_GRIDPOINTS)).astype(int))
        grid = ss[pick]
    else:
        step = min(ss[-1] / MIN_GRIDPOINTS, GRID_STEP_RAD)
        if ss[-1] / step + ss.size > MAX_GRIDPOINTS:
            step = ss[-1] / (MAX_GRIDPOINTS - ss.size)
        parts = np.maximum(1, np.ceil(np.diff(ss) / step - 1e-9)).astype(int)
        fine = [np.linspace(a, b, k + 1)[:-1] for a, b, k in zip(ss[:-1], ss[1:], parts)]
        grid = np.concatenate(fine + [ss[-1:]])
    halves = 0.5 ** np.arange(1, END_REFINE + 1)
    head = grid[0] + (grid[1] - grid[0]) * halves
    tail = grid[-1] - (grid[-1] - grid[-2]) * halves
    return np.unique(np.concatenate([grid, head, tail]))


def _toppra(points: np.ndarray, limits: JointLimits, sample_s: float, extra: np.ndarray | None,
            extra_velocity: np.ndarray | None) -> TimedPath:
    """TOPP-RA along a cubic spline through the points (K ≥ 3, n), chord-length parametrised."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    n = points.shape[1]
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    coords = points if extra is None else np.concatenate([points, extra], axis=1)
    velocity, acceleration = limits.velocity, limits.acceleration
    if extra is not None:
        velocity = np.concatenate([velocity, np.where(np.isfinite(extra_velocity), extra_velocity, UNBOUNDED)])
        acceleration = np.concatenate([acceleration, np.full(extra.shape[1], np.inf)])
    path = toppra.SplineInterpolator(ss, coords)
    grid = _grid(ss)
    scale_v, scale_a = np.ones_like(velocity), np.ones_like(acceleration)
    for _ in range(MAX_TIGHTENING + 1):
        traj = _toppra_solve(toppra, path, grid, velocity * scale_v, acceleration * scale_a)
        duration = float(traj.duration)
        times = sample_times(duration, sample_s)
        probe = np.sort(np.concatenate([times, (times[1:] + times[:-1]) / 2]))
        over_v = np.abs(np.asarray(traj(probe, 1))).max(axis=0) / velocity
        over_a = np.abs(np.asarray(traj(probe, 2))).max(axis=0) / acceleration
        if over_v.max() <= 1 + LIMIT_SLACK and over_a.max() <= 1 + LIMIT_SLACK:
            break
        scale_v = scale_v / np.maximum(over_v, 1.0) * (1 - LIMIT_SLACK)
        scale_a = scale_a / np.maximum(over_a, 1.0) * (1 - LIMIT_SLACK)
    positions = np.asarray(traj(times))[:, :n]
    velocities = np.asarray(traj(times, 1))[:, :n]
    accelerations = np.asarray(traj(times, 2))[:, :n]
    positions[0], positions[-1] = points[0], points[-1]
    velocities[[0, -1]] = 0.0
    along = None if extra is None else np.asarray(traj(times))[:, n:]
    if along is not None:
        along[0], along[-1] = extra[0], extra[-1]
    return TimedPath(times, positions, velocities, accelerations, duration, "toppra", along)


def _toppra_solve(toppra, path, grid: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray):
    """One TOPP-RA solve, rest to rest, piecewise-constant path acceleration between gridpoints."""
    acc = np.where(np.isfinite(acceleration), acceleration, UNBOUNDED)  # an unbounded coordinate: no real bound
    constraints = [toppra.constraint.JointVelocityConstraint(np.stack([-velocity, velocity], axis=1)),
                   toppra.constraint.JointAccelerationConstraint(np.stack([-acc, acc], axis=1))]
    instance = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise RuntimeError("toppra: no parameterization")
    return traj
