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
from tscli.simulate.trajectory import check_path, trajectory_csv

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
    """

    summary: dict
    rows: np.ndarray
    times: np.ndarray
    row_targets: list[str]
    tcp_world: np.ndarray
    clearance: np.ndarray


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

    def document(self, csv_names: dict[tuple[str, str], str] | None = None) -> dict:
        """The JSON document (see docs/process-simulation.md)."""
        process = self.process
        robots = {}
        for rid, r in self.robots.items():
            position = r.setup.base_pose[:3, 3]
            controllers = {}
            for name, c in r.controllers.items():
                entry = dict(c.summary)
                entry["trajectory_csv"] = (csv_names or {}).get((rid, name))
                controllers[name] = entry
            robots[rid] = {"robot": r.setup.pack.id, "base_pose": {"position_m": [float(v) for v in position],
                                         "quat_xyzw": list(matrix_to_quat(r.setup.base_pose[:3, :3]))},
                           "ik_time_s": r.ik_time_s,
                           "target_ik": [{"target": t.name, "solutions": int(s.joints.shape[0]),
                                          "reason": s.reason} for t, s in zip(r.setup.targets, r.solutions)],
                           "controllers": controllers}
        return finite_or_none({"cell": {"name": process.name, "source": str(process.source),
                                "obstacles": [o.name for o in process.obstacles],
                                "targets": [t.name for t in process.targets]},
                       "robots": robots})


def line_deviation(points: torch.Tensor, end: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance (R,) of each TCP position of points (R, 3) from the straight line points[0] → end
    (3,), and how far along it each lies (R,) in [0, 1]."""
    start = points[0]
    axis = end - start
    length2 = float(axis @ axis)
    s = ((points - start) @ axis / length2).clamp(0.0, 1.0) if length2 > 0 else torch.zeros(points.shape[0])
    return (points - (start + s[:, None] * axis)).norm(dim=-1), s


def evaluate_runs(setup: RobotSetup, runs: list[SegmentRun], wall_time_s: float, name: str) -> ControllerResult:
    """Check a controller's segment runs and summarise them (the module docstring's rules)."""
    q = setup.start_q
    all_rows, all_times, all_targets, all_clear = [q[None]], [0.0], ["start"], []
    segments, t_now, collisions, steps_total, own_total = [], 0.0, 0, 0, 0
    for run in runs:
        target = setup.targets[run.target]
        rows = torch.cat([q[None], run.rows.to(q.dtype)])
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
        times = t_now + torch.cumsum(check.edge_time, 0).numpy()
        motion = float(check.edge_time.sum())
        dwell = target.dwell_s if reason is None else 0.0
        clearance = float(check.clearance.min()) if check.clearance.numel() else math.inf
        joint_error = (float((rows[-1] - target.joint_goal.to(rows.dtype)).abs().max())
                       if target.joint_goal is not None else None)
        segments.append({"target": target.name, "reached": reason is None, "reason": reason,
                         "position_error_m": float(d), "angle_error_deg": math.degrees(float(a)),
                         "joint_goal_error_rad": joint_error,
                         "steps": int(run.rows.shape[0]), "time_s": motion + dwell,
                         "path_length_m": check.path_length_m, "min_clearance_m": clearance,
                         "fraction": fraction, "max_line_deviation_m": deviation})
        all_rows.append(run.rows.to(q.dtype))
        all_times.extend(times.tolist())
        all_targets.extend([target.name] * run.rows.shape[0])
        all_clear.append(check.clearance)
        t_now += motion
        if dwell > 0:
            all_rows.append(rows[-1:])
            all_times.append(t_now + dwell)
            all_targets.append(target.name)
            all_clear.append(check.clearance[-1:] if check.clearance.numel() else torch.full((1,), math.inf))
            t_now += dwell
        collisions += hits
        steps_total += int(run.rows.shape[0])
        if run.policy_commanded is not None:
            own_total += int(run.policy_commanded.sum())
        if run.rows.shape[0]:
            q = run.rows[-1].to(q.dtype)
    rows_np = torch.cat(all_rows).double().numpy()
    start_clear = check_path(setup, setup.start_q[None].repeat(2, 1)).clearance
    clear_np = torch.cat([start_clear[:1]] + all_clear).double().numpy()
    tcp = setup.to_world(setup.tcp_poses(torch.as_tensor(rows_np, dtype=torch.float32)))
    reached = sum(s["reached"] for s in segments)
    summary = {"completed": reached == len(segments) and len(segments) > 0, "targets_reached": reached,
               "targets": len(segments), "cycle_time_s": t_now,
               "path_length_m": float(sum(s["path_length_m"] for s in segments)),
               "min_clearance_m": float(clear_np.min()) if clear_np.size else math.inf,
               "collisions": collisions, "steps": steps_total, "wall_time_s": wall_time_s,
               "segments": segments}
    if name == "policy":
        summary["policy_share"] = own_total / steps_total if steps_total else None
    if name == "planner":
        summary["planning_time_s"] = float(sum(r.planning_time_s for r in runs))
    return ControllerResult(summary, rows_np, np.asarray(all_times), all_targets, tcp, clear_np)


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
                   seed: int = 0, on_progress: ProgressCallback | None = None) -> None:
    """Run controller `name` on every robot of `robots`, storing its `ControllerResult` in each
    robot's `controllers`.

    The policy controller runs all robots in one batch (`run_policy`): its `wall_time_s` is the
    batch's, with `batched_with` the number of robots in it.

    Args:
        policy, recipe: the `LoadedPolicy` and its `Recipe` (needed for the policy controller).
        planner_cfg: `tscli.simulate.planner.PlannerConfig` (default: its defaults, seeded with `seed`).
    """
    if name == "policy":
        started = time.perf_counter()
        batch = run_policy([r.setup for r in robots.values()], [r.solutions for r in robots.values()],
                           policy, recipe, seed)
        wall = time.perf_counter() - started
        for (label, r), runs in zip(robots.items(), batch):
            r.controllers[name] = evaluate_runs(r.setup, runs, wall, name)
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
        r.controllers[name] = evaluate_runs(r.setup, runs, time.perf_counter() - started, name)
        if on_progress:
            on_progress(label, name)


def simulate(process, setups: list[RobotSetup], controllers: list[str], policy=None, recipe=None,
             planner_cfg=None, seed: int = 0, on_progress: ProgressCallback | None = None,
             labels: list[str] | None = None) -> SimulationResult:
    """Run every controller on every robot setup (see the module docstring and `run_controller`).

    Args:
        labels: the key of each setup in the result (default: its robot id).
    """
    robots = solve_targets(setups, labels, seed)
    for name in controllers:
        run_controller(name, robots, policy, recipe, planner_cfg, seed, on_progress)
    return SimulationResult(process, robots)


def trajectory_text(setup: RobotSetup, c: ControllerResult) -> str:
    """The CSV of one controller run (`tscli.simulate.trajectory.trajectory_csv`)."""
    return trajectory_csv(setup.pack.joint_names, c.times, c.row_targets, c.rows, c.tcp_world)
