"""Robots × controllers on one process: the simulation result (the `--json` document) and CSVs.

    result = simulate(process, setups, controllers, policy, recipe, on_progress=...)
    result.document()                 # the JSON document
    write_trajectories(result, out)   # OUT/ID-CONTROLLER.csv

Per robot, the targets' IK solutions are solved once (`tscli.simulate.targets`); each
controller then runs the whole process (`tscli.simulate.controllers`) and its rows are checked
by one checker (`tscli.simulate.trajectory`). A segment is reached when the TCP ends within the
target's tolerances with no colliding step; its reason otherwise, first that applies:
`unreachable`, `no_collision_free_ik`, `joint_goal_blocked` (from the IK), `collision` (`joint_limit` where
every blocked edge only passes a joint limit), the controller's own
(`timeout`, `linear_path_blocked`), `linear_path_blocked` (a linear segment's TCP strayed from
the straight line by more than the target's `tolerance_m`; `fraction` is then cut where it
first did), `timeout` (it ended outside the tolerances).

Timing (`timing`): "retimed" (the default) retimes each segment's path rest to rest under the
pack's velocity, acceleration and jerk limits (`tscli.simulate.timing`) before the check, so the
trajectory checked, timed and written is the retimed one; "velocity" runs each edge of the
controller's rows at the speed where its slowest joint hits its velocity limit (no
acceleration). The velocity-only cycle time is reported with either. A free segment of the
policy or the planner (WAYPOINT_CONTROLLERS) is retimed through its waypoints (`waypoint_rows`:
the fewest rows whose joint interpolation keeps the TCP within PATH_DEVIATION_M of the rows, as
the robot programs' points), falling back to its rows where that path is blocked
(`retimed_piece`).

Zones (retimed only): where consecutive free segments meet at a target with `zone_m` > 0, the
corner is blended (`tscli.simulate.blend`) and the joined path retimed and checked as one; a
blended target is reached when the TCP passed within `zone_m` of it, and a blend that collides
falls back to the exact stop (`_apply_zones`; each segment's `zone` says what happened). A
linear target's `speed_mm_s` limits the TCP speed (`timed_rows`); every segment reports its TCP
speed (`tcp_speeds`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from tscli.json_text import finite_or_none
from tscli.kinematics.rotations import pose_error
from tscli.kinematics.rotations_np import matrix_to_quat
from tscli.simulate.cell_env import Rollouts, run_policy_rollouts
from tscli.simulate.controllers import LINEAR_PATH_BLOCKED, TIMEOUT, SegmentRun, run_joint_path, run_planner
from tscli.simulate.setup import RobotSetup
from tscli.simulate.targets import (JOINT_GOAL_BLOCKED, NO_COLLISION_FREE_IK, UNREACHABLE, TargetIK,
                                    target_solutions)
from tscli.simulate.timing import TIMINGS, JointLimits, joint_limits, retime_path
from tscli.simulate.trajectory import PathCheck, check_path, edge_times, trajectory_csv
from tscli.simulate.waypoints import DEFAULT_TOLERANCE_M, subsample

CONTROLLERS = ("policy", "joint_path", "planner")
COLLISION = "collision"
JOINT_LIMIT = "joint_limit"
WAYPOINT_CONTROLLERS = ("policy", "planner")
"""Controllers whose free segments are retimed through their waypoints first (`waypoint_rows`):
the policy's rows are uneven control steps, the planner's its corners joined by densified straight
edges; joint_path's rows are one joint line already (timed as that line by Ruckig)."""
WAYPOINT_MIN_ROWS = 4
"""A free segment with more rows than this (its start included) is retimed through its waypoints."""
PATH_DEVIATION_M = DEFAULT_TOLERANCE_M
"""The TCP deviation the waypoints' joint interpolation may have from the controller's rows (1 mm)."""

ProgressCallback = Callable[[str, str], None]
"""Called as (robot id, controller) when a controller run has finished."""


@dataclass
class ControllerResult:
    """One controller's run of the whole process on one robot.

    Attributes:
        summary: the JSON fields (completed, targets_reached, cycle_time_s, ..., segments).
        rows: (R, n) joints of every control step, the start first. times: (R,) seconds.
        row_targets: (R,) name of the target each row moves to ("start" for row 0).
        tcp_world: (R, 4, 4) TCP poses in the cell frame. clearance: (R,) metres (row 0: at start).
        blocked: (R,) bool, the checker flagged the row: the edge into it (row 0: the start itself)
            passes a blocked state (collision, floor, joint limits); a dwell row repeats its segment's last.
        velocities, accelerations: (R, n) joint velocities (rad/s) and accelerations (rad/s²).
    """

    summary: dict
    rows: np.ndarray
    times: np.ndarray
    row_targets: list[str]
    tcp_world: np.ndarray
    clearance: np.ndarray
    blocked: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


@dataclass
class RobotResult:
    """One robot of the process: its placement, target IK and controller results."""

    setup: RobotSetup
    solutions: list[TargetIK]
    ik_time_s: float
    controllers: dict[str, ControllerResult] = field(default_factory=dict)


@dataclass
class SimulationResult:
    """Every robot of a process."""

    process: object
    robots: dict[str, RobotResult]

    def document(self, csv_names: dict[tuple[str, str], str] | None = None,
                 json_names: dict[tuple[str, str], str] | None = None) -> dict:
        """The JSON document (see docs/process-simulation.md)."""
        process = self.process
        robots = {}
        for rid, r in self.robots.items():
            position = r.setup.base_pose[:3, 3]
            controllers = {}
            for name, c in r.controllers.items():
                entry = dict(c.summary)
                entry["trajectory_csv"] = (csv_names or {}).get((rid, name))
                entry["trajectory_json"] = (json_names or {}).get((rid, name))
                controllers[name] = entry
            robots[rid] = {"robot": r.setup.pack.id, "base_pose": {"position_m": [float(v) for v in position],
                                         "quat_xyzw": list(matrix_to_quat(r.setup.base_pose[:3, :3]))},
                           "ik_time_s": r.ik_time_s, "limits": limits_document(r.setup.pack),
                           "target_ik": [{"target": t.name, "solutions": int(s.joints.shape[0]),
                                          "reason": s.reason} for t, s in zip(r.setup.targets, r.solutions)],
                           "controllers": controllers}
        return finite_or_none({"cell": {"name": process.name, "source": str(process.source),
                                "obstacles": [o.name for o in process.obstacles],
                                "targets": [t.name for t in process.targets]},
                       "robots": robots})


def limits_document(pack) -> dict:
    """The joint limits the retiming uses (`tscli.simulate.timing.joint_limits`), for results.json."""
    limits = joint_limits(pack)
    return {"velocity_rad_s": limits.velocity.tolist(), "acceleration_rad_s2": limits.acceleration.tolist(),
            "jerk_rad_s3": None if limits.jerk is None else limits.jerk.tolist(), "source": limits.source}


def line_deviation(points: torch.Tensor, end: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance (R,) of each TCP position of points (R, 3) from the straight line points[0] → end
    (3,), and how far along it each lies (R,) in [0, 1]."""
    start = points[0]
    axis = end - start
    length2 = float(axis @ axis)
    s = ((points - start) @ axis / length2).clamp(0.0, 1.0) if length2 > 0 else torch.zeros(points.shape[0])
    return (points - (start + s[:, None] * axis)).norm(dim=-1), s


def edge_kinematics(rows: torch.Tensor, edge_time: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations (R, n) of rows (R, n) timed by edge_time (R - 1,) with no
    acceleration model (`--timing velocity`): each row the velocity of the edge into it (row 0 at
    rest), accelerations their finite differences (unbounded: that timing ignores them)."""
    q = rows.double().numpy()
    dt = edge_time.double().numpy()[:, None]
    safe = np.where(dt > 0, dt, 1.0)
    v = np.concatenate([np.zeros((1, q.shape[1])), np.where(dt > 0, np.diff(q, axis=0) / safe, 0.0)])
    a = np.concatenate([np.zeros((1, q.shape[1])), np.where(dt > 0, np.diff(v, axis=0) / safe, 0.0)])
    return v, a


SPEED_HELD = 0.98
"""A linear segment held its requested TCP speed when the retimed TCP reached this share of it."""


def tcp_arc(setup: RobotSetup, rows: torch.Tensor) -> np.ndarray:
    """(R,) cumulative TCP path length (m) along rows (R, n), 0 at row 0."""
    p = setup.tcp_poses(rows.to(torch.float32))[:, :3, 3].double().numpy()
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def velocity_edges(setup: RobotSetup, rows: torch.Tensor, speed_mm_s: float | None = None) -> torch.Tensor:
    """(R - 1,) seconds per edge of rows (R, n) with no acceleration model (`--timing velocity`):
    the slowest joint at its velocity limit (`edge_times`), and with `speed_mm_s` no edge's TCP
    faster than that."""
    edge = edge_times(rows, setup.velocity)
    if speed_mm_s is None or rows.shape[0] < 2:
        return edge
    tcp_time = torch.as_tensor(np.diff(tcp_arc(setup, rows)) / (speed_mm_s / 1000.0), dtype=edge.dtype)
    return torch.maximum(edge, tcp_time)


def timed_rows(setup: RobotSetup, rows: torch.Tensor, limits: JointLimits | None, speed_mm_s: float | None = None,
               stops: bool = False) -> tuple[torch.Tensor, np.ndarray, np.ndarray, np.ndarray, str]:
    """A segment's rows (S + 1, n), its start first, as the trajectory to check and report:
    (rows, times from 0 (S' + 1,), velocities, accelerations, parameterization). With `limits`
    the path retimed under them (`tscli.simulate.timing.retime_path`), and with `speed_mm_s` the
    TCP's arc length a path coordinate limited to that speed (`stops`: rest to rest along every
    edge); else the rows themselves at the velocity limits (`velocity_edges`)."""
    if limits is None:
        edge = velocity_edges(setup, rows, speed_mm_s)
        v, a = edge_kinematics(rows, edge)
        return rows, np.concatenate([[0.0], np.cumsum(edge.double().numpy())]), v, a, "velocity"
    extra = extra_v = None
    if speed_mm_s is not None:
        extra, extra_v = tcp_arc(setup, rows)[:, None], np.array([speed_mm_s / 1000.0])
    timed = retime_path(rows.double().numpy(), limits, extra=extra, extra_velocity=extra_v, stops=stops)
    if timed.method == "none":  # no motion: the controller's rows (a start in collision stays one edge)
        zero = np.zeros((rows.shape[0], rows.shape[1]))
        return rows, np.zeros(rows.shape[0]), zero, zero.copy(), "none"
    return (torch.as_tensor(timed.positions, dtype=rows.dtype), timed.times, timed.velocities, timed.accelerations,
            timed.method)


def follow_rows(setup: RobotSetup, controller_rows: torch.Tensor, limits: JointLimits, speed_mm_s: float | None,
                piece: "_Piece") -> "_Piece":
    """A retimed segment whose checked trajectory is blocked where the controller's own rows
    (S + 1, n) are not (the spline through the rows swung into an obstacle or past a joint limit)
    is retimed closer to the rows: first the spline through the rows split to BLEND_STEP_RAD
    ("-dense"), then rest to rest along each of the rows' edges ("ruckig-stops", exactly the rows'
    path). The first whose check is clean is returned; `piece` when the rows themselves are blocked
    or neither is clean."""
    from tscli.simulate.blend import densify

    if check_path(setup, controller_rows).collides.any():
        return piece
    for rows, stops in ((densify(controller_rows), False), (controller_rows, True)):
        rows, times, vel, acc, method = timed_rows(setup, rows, limits, speed_mm_s, stops=stops)
        check = check_path(setup, rows)
        if not check.collides.any():
            return _Piece(rows, times, vel, acc, method if stops else f"{method}-dense", check)
    return piece


def waypoint_rows(setup: RobotSetup, rows: torch.Tensor, deviation_m: float = PATH_DEVIATION_M) -> torch.Tensor:
    """(K, n) the fewest of a segment's rows (S + 1, n), first and last kept, whose joint-space
    interpolation keeps the TCP within deviation_m of every row (`tscli.simulate.waypoints.subsample`,
    the robot programs' points)."""
    return rows[subsample(rows.double().numpy(), setup.tcp_positions, deviation_m)]


def retimed_piece(setup: RobotSetup, controller_rows: torch.Tensor, limits: JointLimits | None,
                  speed_mm_s: float | None = None, waypoints: bool = False) -> "_Piece":
    """One segment's trajectory as checked. With `waypoints` (and limits, a free segment of more
    than WAYPOINT_MIN_ROWS rows) the path through `waypoint_rows` is retimed first
    ("<method>-waypoints") and taken where its check is clean; else, or where it is blocked, the
    controller's rows (S + 1, n) are retimed (`timed_rows`), and where that is blocked,
    `follow_rows`."""
    if waypoints and limits is not None and speed_mm_s is None and controller_rows.shape[0] > WAYPOINT_MIN_ROWS:
        reduced = waypoint_rows(setup, controller_rows)
        if reduced.shape[0] < controller_rows.shape[0]:
            rows, seg_times, vel, acc, method = timed_rows(setup, reduced, limits)
            check = check_path(setup, rows)
            if not check.collides.any():
                return _Piece(rows, seg_times, vel, acc, f"{method}-waypoints", check)
    rows, seg_times, vel, acc, method = timed_rows(setup, controller_rows, limits, speed_mm_s)
    piece = _Piece(rows, seg_times, vel, acc, method, check_path(setup, rows))
    if limits is not None and piece.check.collides.any():
        piece = follow_rows(setup, controller_rows, limits, speed_mm_s, piece)
    return piece


@dataclass
class _Piece:
    """One segment's trajectory as checked: rows (S + 1, n) its start first, times (S + 1,) from
    0, velocities and accelerations (S + 1, n), the parameterization, and the check of its rows."""

    rows: torch.Tensor
    times: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    method: str
    check: PathCheck


def _verdict(target, run: SegmentRun, piece: _Piece, zone_m: float = 0.0) -> dict:
    """The module docstring's rules on one segment: reason (None: reached), errors, line fields.
    `zone_m` > 0: a blended target, reached when its TCP passed within zone_m of the position
    (the errors are those at the closest approach, the piece's last row)."""
    check = piece.check
    _, d, a = pose_error(check.tcp[-1:], target.tcp_base[None])
    hits = int(check.collides.sum())
    if zone_m > 0:
        within = float(d) <= zone_m
    else:
        within = float(d) <= target.tolerance_m and float(a) <= target.tolerance_rad
    fraction, deviation, failure = run.fraction, None, run.failure
    if target.motion == "linear" and run.rows.shape[0]:
        deviation, progress = line_deviation(check.tcp[:, :3, 3].double(), target.tcp_base[:3, 3].double())
        off = (deviation > target.tolerance_m).nonzero()
        if off.numel():
            fraction = min(fraction if fraction is not None else 1.0, float(progress[int(off[0]) - 1]))
            failure = failure or LINEAR_PATH_BLOCKED
        deviation = float(deviation.max())
    reason = failure if failure in (UNREACHABLE, NO_COLLISION_FREE_IK, JOINT_GOAL_BLOCKED) else None
    if reason is None and hits:
        limits_only = check.contacts is not None and not bool(check.contacts.any())
        reason = JOINT_LIMIT if limits_only else COLLISION
    reason = reason or failure or (None if within else TIMEOUT)
    return {"reason": reason, "d": float(d), "a": float(a), "hits": hits, "fraction": fraction,
            "deviation": deviation}


def tcp_speeds(piece: _Piece) -> tuple[float | None, float | None, np.ndarray, np.ndarray]:
    """(max, mean) TCP speed (mm/s) of a piece (None without motion), and per edge its speed
    (mm/s) and length (m)."""
    p = piece.check.tcp[:, :3, 3].double().numpy()
    length = np.linalg.norm(np.diff(p, axis=0), axis=1)
    dt = np.diff(piece.times)
    speed = np.where(dt > 0, length / np.where(dt > 0, dt, 1.0), 0.0) * 1000.0
    if piece.times[-1] <= 0 or not length.size:
        return None, None, speed, length
    return float(speed.max()), float(length.sum() / piece.times[-1] * 1000.0), speed, length


def zone_exact_reason(setups_targets, i: int, timing: str) -> str | None:
    """Why target `i` (zone_m > 0) is an exact stop by rule, or None where it may blend:
    "velocity_timing" (no acceleration: nothing to gain), "dwell", "linear_move" (a linear move
    into it), "next_linear" (a linear move out of it), "last_target"."""
    target = setups_targets[i]
    if timing != "retimed":
        return "velocity_timing"
    if target.dwell_s > 0:
        return "dwell"
    if target.motion == "linear":
        return "linear_move"
    if i + 1 >= len(setups_targets):
        return "last_target"
    if setups_targets[i + 1].motion == "linear":
        return "next_linear"
    return None


def _blend_group(setup: RobotSetup, limits: JointLimits, ctrl: list[torch.Tensor], first: int, last: int,
                 blends: dict) -> tuple[list[_Piece] | None, dict[int, str], dict[int, float]]:
    """Segments first..last (each corner between them blended: `blends[i]` the `CornerBlend` at
    target i) retimed as one path and checked; split at each blended target's closest approach.

    Returns (pieces, zones that fall back with their reason, closest approach per blended target);
    pieces None when a zone falls back (the caller drops it and tries again)."""
    from tscli.simulate.blend import densify

    parts, curve_ranges, length = [], {}, 0
    for i in range(first, last + 1):
        rows = ctrl[i]
        lo = blends[i - 1].skip_out if i > first else 0
        hi = blends[i].keep_in if i < last else rows.shape[0]
        if i > first and i < last and lo >= hi:
            return None, {i: "zones_overlap"}, {}
        straight = rows[lo:hi]
        if i > first:  # the edge from the last curve's end q_b, at the curve's spacing
            straight = torch.cat([densify(torch.cat([blends[i - 1].curve[-1:], straight[:1]]))[1:], straight[1:]])
        if i < last:  # the edge up to the next curve's start q_a, at the curve's spacing
            straight = torch.cat([straight[:-1], densify(torch.cat([straight[-1:], blends[i].curve[:1]]))[:-1]])
        parts.append(straight)
        length += straight.shape[0]
        if i < last:
            curve_ranges[i] = (length, length + blends[i].curve.shape[0] - 1)
            parts.append(blends[i].curve)
            length += blends[i].curve.shape[0]
    path = torch.cat(parts)
    index = np.arange(path.shape[0], dtype=np.float64)[:, None]
    timed = retime_path(path.double().numpy(), limits, extra=index, extra_velocity=np.array([math.inf]))
    if timed.method != "toppra":
        return None, {i: "no_parameterization" for i in curve_ranges}, {}
    rows = torch.as_tensor(timed.positions, dtype=path.dtype)
    check = check_path(setup, rows)
    at = timed.extra[:, 0]
    center = {i: setup.targets[i].tcp_base[:3, 3].double() for i in curve_ranges}
    tcp = check.tcp[:, :3, 3].double()
    splits, passes, fallback, previous = [0], {}, {}, 0
    for i, (lo, hi) in curve_ranges.items():
        window = np.nonzero((at >= lo - 0.5) & (at <= hi + 0.5))[0]
        window = window[window > previous]
        if not window.size:
            window = np.array([previous + 1 + int(np.argmin(np.abs(at[previous + 1:] - (lo + hi) / 2)))])
        d = (tcp[window] - center[i]).norm(dim=-1)
        k = int(window[int(d.argmin())])
        passes[i] = float(d.min())
        if passes[i] > setup.targets[i].zone_m:
            fallback[i] = "outside_zone"
        splits.append(k)
        previous = k
    splits.append(rows.shape[0] - 1)
    hits = check.collides.nonzero()[:, 0].numpy()
    for e in hits:  # the corner nearest to a colliding edge falls back
        nearest = min(curve_ranges, key=lambda i: 0 if curve_ranges[i][0] <= at[e + 1] <= curve_ranges[i][1]
                      else min(abs(at[e + 1] - curve_ranges[i][0]), abs(at[e + 1] - curve_ranges[i][1])))
        fallback.setdefault(nearest, COLLISION)
    if fallback:
        return None, fallback, passes
    pieces = []
    for a, b in zip(splits[:-1], splits[1:]):
        part = PathCheck(check.collides[a:b], check.clearance[a:b], check.tcp[a:b + 1], check.edge_time[a:b],
                         None if check.past_limits is None else check.past_limits[a:b],
                         None if check.contacts is None else check.contacts[a:b])
        vel = timed.velocities[a:b + 1].copy()
        pieces.append(_Piece(rows[a:b + 1], timed.times[a:b + 1] - timed.times[a], vel,
                             timed.accelerations[a:b + 1].copy(), "toppra-blended", part))
    return pieces, {}, passes


def _apply_zones(setup: RobotSetup, runs: list[SegmentRun], ctrl: list[torch.Tensor], pieces: list[_Piece],
                 verdicts: list[dict], limits: JointLimits | None, timing: str) -> dict[int, dict]:
    """Blend the corners at targets with zone_m > 0 where allowed (`zone_exact_reason`, both
    segments reached exactly, a blend in the zone: `tscli.simulate.blend`), replacing the
    pieces of each blended run of segments; the `zone` entry of each such target."""
    from tscli.simulate.blend import corner_blend

    zones: dict[int, dict] = {}
    blends: dict = {}
    tried: dict[tuple[int, int], tuple] = {}
    by_index = {run.target: k for k, run in enumerate(runs)}
    for k, run in enumerate(runs):
        target = setup.targets[run.target]
        if target.zone_m <= 0:
            continue
        zones[k] = {"zone_m": target.zone_m, "applied": False, "radius_m": None, "pass_distance_m": None,
                    "reason": zone_exact_reason(setup.targets, run.target, timing)}
        if zones[k]["reason"] is None and (k + 1 >= len(runs) or by_index.get(run.target + 1) != k + 1):
            zones[k]["reason"] = "last_target"
        if zones[k]["reason"] is None and (verdicts[k]["reason"] is not None or verdicts[k + 1]["reason"] is not None):
            zones[k]["reason"] = "not_reached"
        if zones[k]["reason"] is None:
            blend = corner_blend(setup, ctrl[k], ctrl[k + 1], target.tcp_base[:3, 3].double(), target.zone_m)
            if isinstance(blend, str):
                zones[k]["reason"] = blend
            else:
                blends[k] = blend
                zones[k]["radius_m"] = blend.radius_m
    while blends:
        groups, k = [], 0
        while k < len(runs):
            j = k
            while j in blends:
                j += 1
            if j > k:
                groups.append((k, j))
            k = j + 1
        for key in groups:
            if key not in tried:  # a group's corners are all those between its ends: the same group, the same result
                tried[key] = _blend_group(setup, limits, ctrl, *key, blends)
        results = [(first, last, *tried[(first, last)]) for first, last in groups]
        fallbacks = [(fallback, passes) for _, _, group_pieces, fallback, passes in results if group_pieces is None]
        for fallback, passes in fallbacks:  # those zones are exact stops; the rest are tried again
            for i, why in fallback.items():
                zones[i].update(reason=why, radius_m=None, pass_distance_m=passes.get(i))
                blends.pop(i)
        if fallbacks:
            continue
        for first, last, group_pieces, _, passes in results:
            pieces[first:last + 1] = group_pieces
            for i, d in passes.items():
                zones[i].update(applied=True, pass_distance_m=d)
        break
    return zones


def evaluate_runs(setup: RobotSetup, runs: list[SegmentRun], wall_time_s: float, name: str,
                  timing: str = "retimed") -> ControllerResult:
    """Check a controller's segment runs and summarise them (the module docstring's rules).

    With `timing` "retimed" each segment's path is first retimed under the pack's velocity and
    acceleration (and jerk) limits (`timed_rows`; a linear target's `speed_mm_s` limits the TCP
    speed), the corners at targets with a zone blended (`_apply_zones`), and what is checked,
    timed and written is that trajectory; "velocity" keeps the controller's rows at the velocity
    limits. The velocity-only figure (exact stops) is reported beside the retimed one
    (`cycle_time_velocity_s`).
    """
    if timing not in TIMINGS:
        raise ValueError(f"unknown timing {timing!r}")
    limits = joint_limits(setup.pack) if timing == "retimed" else None
    q = setup.start_q
    n = q.numel()
    ctrl, pieces, verdicts, velocity_times = [], [], [], []
    for run in runs:
        target = setup.targets[run.target]
        speed = target.speed_mm_s if target.motion == "linear" else None
        controller_rows = torch.cat([q[None], run.rows.to(q.dtype)])
        velocity_times.append(float(velocity_edges(setup, controller_rows, speed).sum()))
        free = target.motion != "linear"
        piece = retimed_piece(setup, controller_rows, limits, speed, waypoints=free and name in WAYPOINT_CONTROLLERS)
        ctrl.append(controller_rows)
        pieces.append(piece)
        verdicts.append(_verdict(target, run, piece))
        if run.rows.shape[0]:
            q = run.rows[-1].to(q.dtype)
    zones = _apply_zones(setup, runs, ctrl, pieces, verdicts, limits, timing)

    all_rows, all_times, all_targets, all_clear, all_blocked = [setup.start_q[None]], [0.0], ["start"], [], []
    all_vel, all_acc = [np.zeros((1, n))], [np.zeros((1, n))]
    segments, t_now, collisions, steps_total, own_total, t_velocity = [], 0.0, 0, 0, 0, 0.0
    for k, (run, piece) in enumerate(zip(runs, pieces)):
        target = setup.targets[run.target]
        zone = zones.get(k)
        blended = zone is not None and zone["applied"]
        verdict = _verdict(target, run, piece, target.zone_m if blended else 0.0)
        rows, seg_times, check, reason = piece.rows, piece.times, piece.check, verdict["reason"]
        motion = float(seg_times[-1])
        dwell = target.dwell_s if reason is None else 0.0
        clearance = float(check.clearance.min()) if check.clearance.numel() else math.inf
        moved = rows.shape[0] - 1
        joint_error = (float((rows[-1] - target.joint_goal.to(rows.dtype)).abs().max())
                       if target.joint_goal is not None else None)
        speed_max, speed_mean, edge_speed, edge_length = tcp_speeds(piece)
        requested = target.speed_mm_s if target.motion == "linear" else None
        held = held_share = None
        if requested is not None and speed_max is not None:
            held = speed_max >= SPEED_HELD * requested
            fast = edge_speed >= SPEED_HELD * requested
            held_share = float(edge_length[fast].sum() / edge_length.sum()) if edge_length.sum() > 0 else None
        segments.append({"target": target.name, "reached": reason is None, "reason": reason,
                         "position_error_m": verdict["d"], "angle_error_deg": math.degrees(verdict["a"]),
                         "joint_goal_error_rad": joint_error,
                         "steps": int(run.rows.shape[0]), "rows": moved, "time_s": motion + dwell,
                         "time_velocity_s": velocity_times[k] + dwell, "parameterization": piece.method,
                         "path_length_m": check.path_length_m, "min_clearance_m": clearance,
                         "fraction": verdict["fraction"], "max_line_deviation_m": verdict["deviation"],
                         "tcp_speed_max_mm_s": speed_max, "tcp_speed_mean_mm_s": speed_mean,
                         "speed_mm_s": requested, "speed_held": held, "speed_held_share": held_share,
                         "zone": zone})
        all_rows.append(rows[1:])
        all_times.extend((t_now + seg_times[1:]).tolist())
        all_targets.extend([target.name] * moved)
        all_clear.append(check.clearance)
        all_blocked.append(check.collides)
        all_vel.append(piece.vel[1:])
        all_acc.append(piece.acc[1:])
        t_now += motion
        t_velocity += velocity_times[k] + dwell
        if dwell > 0:
            all_rows.append(rows[-1:])
            all_times.append(t_now + dwell)
            all_targets.append(target.name)
            all_clear.append(check.clearance[-1:] if check.clearance.numel() else torch.full((1,), math.inf))
            all_blocked.append(check.collides[-1:] if check.collides.numel() else torch.zeros(1, dtype=torch.bool))
            all_vel.append(np.zeros((1, n)))
            all_acc.append(np.zeros((1, n)))
            t_now += dwell
        collisions += verdict["hits"]
        steps_total += int(run.rows.shape[0])
        if run.policy_commanded is not None:
            own_total += int(run.policy_commanded.sum())
    rows_np = torch.cat(all_rows).double().numpy()
    start = check_path(setup, setup.start_q[None].repeat(2, 1))
    clear_np = torch.cat([start.clearance[:1]] + all_clear).double().numpy()
    blocked_np = torch.cat([start.collides[:1]] + all_blocked).numpy()
    tcp = setup.to_world(setup.tcp_poses(torch.as_tensor(rows_np, dtype=torch.float32)))
    reached = sum(s["reached"] for s in segments)
    summary = {"completed": reached == len(segments) and len(segments) > 0, "targets_reached": reached,
               "targets": len(segments), "cycle_time_s": t_now, "timing": timing,
               "cycle_time_velocity_s": t_velocity,
               "path_length_m": float(sum(s["path_length_m"] for s in segments)),
               "min_clearance_m": float(clear_np.min()) if clear_np.size else math.inf,
               "collisions": collisions, "steps": steps_total, "wall_time_s": wall_time_s,
               "zones_applied": sum(1 for z in zones.values() if z["applied"]),
               "segments": segments}
    if name == "policy":
        summary["policy_share"] = own_total / steps_total if steps_total else None
    if name == "planner":
        summary["planning_time_s"] = float(sum(r.planning_time_s for r in runs))
    return ControllerResult(summary, rows_np, np.asarray(all_times), all_targets, tcp, clear_np, blocked_np,
                            np.concatenate(all_vel), np.concatenate(all_acc))


def solve_targets(setups: list[RobotSetup], labels: list[str] | None = None, seed: int = 0) -> dict[str, RobotResult]:
    """The IK solutions of every target on every setup (`target_solutions`, seeded with `seed` per
    robot), keyed by `labels` (default: the robot ids); no controller results yet."""
    robots: dict[str, RobotResult] = {}
    for label, setup in zip(labels or [s.pack.id for s in setups], setups):
        started = time.perf_counter()
        solutions = target_solutions(setup, torch.Generator().manual_seed(seed))
        robots[label] = RobotResult(setup, solutions, time.perf_counter() - started)
    return robots


def run_controller(name: str, robots: dict[str, RobotResult], policy=None, recipe=None, planner_cfg=None,
                   seed: int = 0, on_progress: ProgressCallback | None = None, timing: str = "retimed",
                   rollouts=None) -> None:
    """Run controller `name` on every robot of `robots`, storing its `ControllerResult` in each
    robot's `controllers`.

    The policy controller runs all robots in one batch (`run_policy_rollouts`): its `wall_time_s` is the
    batch's, with `batched_with` the number of robots in it.

    Args:
        policy, recipe: the `LoadedPolicy` and its `Recipe` (needed for the policy controller).
        planner_cfg: `tscli.simulate.planner.PlannerConfig` (default: its defaults, seeded with `seed`).
        timing: "retimed" or "velocity" (`evaluate_runs`).
        rollouts: `tscli.simulate.cell_env.Rollouts` for the policy (None: one rollout per robot);
            the summary gives `rollouts` (K) and `rollout` (the one kept).
    """
    if name == "policy":
        batch = run_policy_batch(robots, policy, recipe, rollouts, seed)
        evaluate_policy_batch(robots, batch, timing, on_progress)
        return
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}")
    if name == "planner" and planner_cfg is None:
        from tscli.simulate.planner import PlannerConfig
        planner_cfg = PlannerConfig(seed=seed)
    for label, r in robots.items():
        started = time.perf_counter()
        if name == "joint_path":
            runs = run_joint_path(r.setup, r.solutions)
        else:
            runs = run_planner(r.setup, r.solutions, planner_cfg)
        r.controllers[name] = evaluate_runs(r.setup, runs, time.perf_counter() - started, name, timing)
        if on_progress:
            on_progress(label, name)


@dataclass
class PolicyBatch:
    """The policy controller's one batch over some robots, before the checker.

    Attributes:
        runs: per robot, the segment runs of the rollout kept. kept: per robot, that rollout's
            number. wall_time_s: the batch's wall time. rollouts: rollouts per robot (K).
        robots: the robots in the batch (the `batched_with` of each result).
    """

    runs: list
    kept: list[int]
    wall_time_s: float
    rollouts: int
    robots: int


def run_policy_batch(robots: dict[str, RobotResult], policy, recipe, rollouts: Rollouts | None = None,
                     seed: int = 0) -> PolicyBatch:
    """The policy on all `robots` (their target solutions solved) in one batch, timed
    (`rollouts` None: one per robot)."""
    rollouts = rollouts or Rollouts()
    started = time.perf_counter()
    runs, kept = run_policy_rollouts([r.setup for r in robots.values()], [r.solutions for r in robots.values()],
                                     policy, recipe, rollouts, seed)
    return PolicyBatch(runs, kept, time.perf_counter() - started, rollouts.count, len(robots))


def evaluate_policy_batch(robots: dict[str, RobotResult], batch: PolicyBatch, timing: str = "retimed",
                          on_progress: ProgressCallback | None = None) -> None:
    """Check and summarise the batch's runs of `robots` (in the batch's order; a part of the
    batch's robots with that part of its runs and kept), stored as their `policy` results."""
    for (label, r), runs, k in zip(robots.items(), batch.runs, batch.kept):
        r.controllers["policy"] = evaluate_runs(r.setup, runs, batch.wall_time_s, "policy", timing)
        r.controllers["policy"].summary.update(batched_with=batch.robots, rollouts=batch.rollouts, rollout=k)
        if on_progress:
            on_progress(label, "policy")


def simulate(process, setups: list[RobotSetup], controllers: list[str], policy=None, recipe=None,
             planner_cfg=None, seed: int = 0, on_progress: ProgressCallback | None = None,
             labels: list[str] | None = None, timing: str = "retimed") -> SimulationResult:
    """Run every controller on every robot setup (see the module docstring and `run_controller`).

    Args:
        labels: the key of each setup in the result (default: its robot id).
        timing: "retimed" or "velocity" (`evaluate_runs`).
    """
    robots = solve_targets(setups, labels, seed)
    for name in controllers:
        run_controller(name, robots, policy, recipe, planner_cfg, seed, on_progress, timing)
    return SimulationResult(process, robots)


def trajectory_text(setup: RobotSetup, c: ControllerResult) -> str:
    """The CSV of one controller run (`tscli.simulate.trajectory.trajectory_csv`)."""
    return trajectory_csv(setup.pack.joint_names, c.times, c.row_targets, c.rows, c.tcp_world, c.velocities,
                          c.accelerations)
