"""Robots × controllers on one process: the simulation result (the `--json` document) and CSVs.

    result = simulate(process, setups, controllers, policy, recipe, on_progress=...)
    result.document()                 # the JSON document
    write_trajectories(result, out)   # OUT/ID-CONTROLLER.csv

Per robot, the targets' IK solutions are solved once (`tscli.simulate.targets`); each
controller then runs the whole process (`tscli.simulate.controllers`) and its rows are checked
by one checker (`tscli.simulate.trajectory`). A segment is reached when the TCP ends within the
target's tolerances with no colliding step; its reason otherwise, first that applies:
`unreachable`, `no_collision_free_ik`, `joint_goal_blocked` (from the IK), `collision`, the controller's own
(`timeout`, `linear_path_blocked`), `linear_path_blocked` (a linear segment's TCP strayed from
the straight line by more than the target's `tolerance_m`; `fraction` is then cut where it
first did), `timeout` (it ended outside the tolerances).

Timing (`timing`): "retimed" (the default) retimes each segment's path rest to rest under the
pack's velocity, acceleration and jerk limits (`tscli.simulate.timing`) before the check, so the
trajectory checked, timed and written is the retimed one; "velocity" runs each edge of the
controller's rows at the speed where its slowest joint hits its velocity limit (no
acceleration). The velocity-only cycle time is reported with either.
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
from tscli.simulate.cell_env import run_policy
from tscli.simulate.controllers import LINEAR_PATH_BLOCKED, TIMEOUT, SegmentRun, run_joint_path, run_planner
from tscli.simulate.setup import RobotSetup
from tscli.simulate.targets import (JOINT_GOAL_BLOCKED, NO_COLLISION_FREE_IK, UNREACHABLE, TargetIK,
                                    target_solutions)
from tscli.simulate.timing import TIMINGS, JointLimits, joint_limits, retime_path
from tscli.simulate.trajectory import check_path, edge_times, trajectory_csv

CONTROLLERS = ("policy", "joint_path", "planner")
COLLISION = "collision"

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


def timed_rows(setup: RobotSetup, rows: torch.Tensor, limits: JointLimits | None
               ) -> tuple[torch.Tensor, np.ndarray, np.ndarray, np.ndarray, str]:
    """A segment's rows (S + 1, n), its start first, as the trajectory to check and report:
    (rows, times from 0 (S' + 1,), velocities, accelerations, parameterization). With `limits`
    the path retimed under them (`tscli.simulate.timing.retime_path`), else the rows themselves
    at the velocity limits (`edge_times`)."""
    if limits is None:
        edge = edge_times(rows, setup.velocity)
        v, a = edge_kinematics(rows, edge)
        return rows, np.concatenate([[0.0], np.cumsum(edge.double().numpy())]), v, a, "velocity"
    timed = retime_path(rows.double().numpy(), limits)
    if timed.method == "none":  # no motion: the controller's rows (a start in collision stays one edge)
        zero = np.zeros((rows.shape[0], rows.shape[1]))
        return rows, np.zeros(rows.shape[0]), zero, zero.copy(), "none"
    return (torch.as_tensor(timed.positions, dtype=rows.dtype), timed.times, timed.velocities, timed.accelerations,
            timed.method)


def evaluate_runs(setup: RobotSetup, runs: list[SegmentRun], wall_time_s: float, name: str,
                  timing: str = "retimed") -> ControllerResult:
    """Check a controller's segment runs and summarise them (the module docstring's rules).

    With `timing` "retimed" each segment's path is first retimed under the pack's velocity and
    acceleration (and jerk) limits (`timed_rows`), and what is checked, timed and written is
    that trajectory; "velocity" keeps the controller's rows at the velocity limits. The
    velocity-only figure is reported beside the retimed one (`cycle_time_velocity_s`).
    """
    if timing not in TIMINGS:
        raise ValueError(f"unknown timing {timing!r}")
    limits = joint_limits(setup.pack) if timing == "retimed" else None
    q = setup.start_q
    n = q.numel()
    all_rows, all_times, all_targets, all_clear, all_blocked = [q[None]], [0.0], ["start"], [], []
    all_vel, all_acc = [np.zeros((1, n))], [np.zeros((1, n))]
    segments, t_now, collisions, steps_total, own_total, t_velocity = [], 0.0, 0, 0, 0, 0.0
    for run in runs:
        target = setup.targets[run.target]
        controller_rows = torch.cat([q[None], run.rows.to(q.dtype)])
        velocity_motion = float(edge_times(controller_rows, setup.velocity).sum())
        rows, seg_times, vel, acc, method = timed_rows(setup, controller_rows, limits)
        check = check_path(setup, rows)
        _, d, a = pose_error(check.tcp[-1:], target.tcp_base[None])
        hits = int(check.collides.sum())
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
            reason = COLLISION
        reason = reason or failure or (None if within else TIMEOUT)
        motion = float(seg_times[-1])
        dwell = target.dwell_s if reason is None else 0.0
        clearance = float(check.clearance.min()) if check.clearance.numel() else math.inf
        moved = rows.shape[0] - 1
        joint_error = (float((rows[-1] - target.joint_goal.to(rows.dtype)).abs().max())
                       if target.joint_goal is not None else None)
        segments.append({"target": target.name, "reached": reason is None, "reason": reason,
                         "position_error_m": float(d), "angle_error_deg": math.degrees(float(a)),
                         "joint_goal_error_rad": joint_error,
                         "steps": int(run.rows.shape[0]), "rows": moved, "time_s": motion + dwell,
                         "time_velocity_s": velocity_motion + dwell, "parameterization": method,
                         "path_length_m": check.path_length_m, "min_clearance_m": clearance,
                         "fraction": fraction, "max_line_deviation_m": deviation})
        all_rows.append(rows[1:])
        all_times.extend((t_now + seg_times[1:]).tolist())
        all_targets.extend([target.name] * moved)
        all_clear.append(check.clearance)
        all_blocked.append(check.collides)
        all_vel.append(vel[1:])
        all_acc.append(acc[1:])
        t_now += motion
        t_velocity += velocity_motion + dwell
        if dwell > 0:
            all_rows.append(rows[-1:])
            all_times.append(t_now + dwell)
            all_targets.append(target.name)
            all_clear.append(check.clearance[-1:] if check.clearance.numel() else torch.full((1,), math.inf))
            all_blocked.append(check.collides[-1:] if check.collides.numel() else torch.zeros(1, dtype=torch.bool))
            all_vel.append(np.zeros((1, n)))
            all_acc.append(np.zeros((1, n)))
            t_now += dwell
        collisions += hits
        steps_total += int(run.rows.shape[0])
        if run.policy_commanded is not None:
            own_total += int(run.policy_commanded.sum())
        if run.rows.shape[0]:
            q = run.rows[-1].to(q.dtype)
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
                   seed: int = 0, on_progress: ProgressCallback | None = None, timing: str = "retimed") -> None:
    """Run controller `name` on every robot of `robots`, storing its `ControllerResult` in each
    robot's `controllers`.

    The policy controller runs all robots in one batch (`run_policy`): its `wall_time_s` is the
    batch's, with `batched_with` the number of robots in it.

    Args:
        policy, recipe: the `LoadedPolicy` and its `Recipe` (needed for the policy controller).
        planner_cfg: `tscli.simulate.planner.PlannerConfig` (default: its defaults, seeded with `seed`).
        timing: "retimed" or "velocity" (`evaluate_runs`).
    """
    if name == "policy":
        started = time.perf_counter()
        batch = run_policy([r.setup for r in robots.values()], [r.solutions for r in robots.values()],
                           policy, recipe, seed)
        wall = time.perf_counter() - started
        for (label, r), runs in zip(robots.items(), batch):
            r.controllers[name] = evaluate_runs(r.setup, runs, wall, name, timing)
            r.controllers[name].summary["batched_with"] = len(robots)
            if on_progress:
                on_progress(label, name)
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
