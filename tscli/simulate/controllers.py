"""The three controllers of `taskspace simulate`: start joints + targets → control-step rows.

    runs = run_joint_path(setup, solutions)
    runs = run_planner(setup, solutions, PlannerConfig(...))

Each returns one `SegmentRun` per target, in order: the joint rows it commanded (one per control
step) and, where the controller itself gave up, why. Whether a segment collided or reached its
target is decided afterwards by one checker for all (`tscli.simulate.trajectory`). A segment
starts where the previous one ended (also after a failure); a target without a collision-free
IK solution is skipped (no motion).

- The joint goal of a free segment (`tscli.simulate.targets.goal_joints`): of the target's
  collision-free IK solutions and the one an LM iteration from the current joints reaches (the
  current configuration branch), the quickest to reach by synchronous joint motion; for a
  target given by joints, joint_path and planner take those joints (`segment_goal`).
- joint_path (no learning): the joint line to the joint goal, at the joint velocity limits.
- planner: OMPL RRT-Connect in joint space to the joint goal, else (a target by pose) to any
  collision-free IK solution, the cell's feasibility check as validity checker, shortcut-simplified
  (`tscli.simulate.planner`); each try has the configured time budget.
- policy: the trained policy on `CellEnv` through its runtime layers (`tscli.runtime`):
  `tscli.simulate.cell_env.run_policy`, which uses the segment helpers here.
- Linear segments start at the previous target (the first target's at the start pose): where the
  TCP is not there (the previous target was missed), the segment fails with no motion.
  joint_path and planner follow the TCP's straight line by incremental IK at
  `LINE_STEP_M` / `LINE_STEP_DEG` (MoveIt's Cartesian path: it stops at the first waypoint that
  has no IK solution, jumps in joint space or collides; `fraction` is the share done); the policy
  is given the same waypoints as successive targets.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import torch

from tscli.ik.incremental import IncrementalIK, IncrementalIKConfig
from tscli.kinematics.rotations import pose_error, rotation_log, so3_exp
from tscli.simulate.setup import RobotSetup, blocked
from tscli.simulate.targets import TargetIK, goal_joints
from tscli.simulate.trajectory import check_path, sample_line, sample_waypoints

LINE_STEP_M = 0.005
LINE_STEP_DEG = 1.0
LINE_JUMP_RAD = 0.2
"""Cartesian path: waypoint spacing, and the largest joint change between waypoints before the
path counts as a jump (a branch flip)."""

TIMEOUT = "timeout"
LINEAR_PATH_BLOCKED = "linear_path_blocked"
COLLISION = "collision"


@dataclass
class SegmentRun:
    """What a controller did for one target.

    Attributes:
        target: index of the target.
        rows: (S, n) joints at each control step (the segment's start excluded).
        failure: the controller's own reason for stopping short (a `TargetIK` reason, TIMEOUT,
            LINEAR_PATH_BLOCKED), or None.
        fraction: linear segments: the share of the line done; None for free segments.
        policy_commanded: (S,) bool, the policy's own step (policy controller only).
        planning_time_s: time spent planning (planner only).
    """

    target: int
    rows: torch.Tensor
    failure: str | None = None
    fraction: float | None = None
    policy_commanded: torch.Tensor | None = None
    planning_time_s: float = 0.0


def line_poses(start: torch.Tensor, end: torch.Tensor, step_m: float = LINE_STEP_M,
               step_deg: float = LINE_STEP_DEG) -> torch.Tensor:
    """(W, 4, 4) poses along the straight line start → end (4, 4), start excluded, end last:
    positions linear, rotations along the geodesic, no two further apart than the steps."""
    _, distance, angle = pose_error(start[None], end[None])
    W = max(1, math.ceil(max(float(distance) / step_m, math.degrees(float(angle)) / step_deg) - 1e-9))
    s = torch.arange(1, W + 1, dtype=start.dtype)[:, None] / W
    poses = torch.eye(4, dtype=start.dtype).repeat(W, 1, 1)
    poses[:, :3, 3] = start[:3, 3] + s * (end[:3, 3] - start[:3, 3])
    w = rotation_log((end[:3, :3] @ start[:3, :3].T)[None])[0]
    poses[:, :3, :3] = so3_exp(s * w[None]) @ start[:3, :3]
    return poses


def cartesian_path(setup: RobotSetup, q0: torch.Tensor, tcp_end: torch.Tensor) -> tuple[torch.Tensor, float]:
    """Joint waypoints (W', n) of the TCP's straight line from its pose at q0 (n,) to tcp_end
    (4, 4) (base frame), cut at the first waypoint without an IK solution, with a jump above
    LINE_JUMP_RAD or that collides (edges checked); and the fraction of the W waypoints done."""
    kin = setup.robot.kinematics
    tcp_inv = torch.linalg.inv(setup.tcp)
    poses = line_poses(setup.tcp_poses(q0[None])[0], tcp_end) @ tcp_inv
    ik = IncrementalIK(kin, IncrementalIKConfig(max_iterations=30))
    q, done = q0, []
    for pose in poses:
        result = ik.solve(q[None], pose[None])
        nxt = result.joints[0]
        if not bool(result.converged[0]) or float((nxt - q).abs().max()) > LINE_JUMP_RAD:
            break
        done.append(nxt)
        q = nxt
    if not done:
        return torch.zeros(0, q0.numel()), 0.0
    waypoints = torch.stack(done)
    check = check_path(setup, torch.cat([q0[None], waypoints]))
    if bool(check.collides.any()):
        waypoints = waypoints[:int(check.collides.float().argmax())]
    return waypoints, waypoints.shape[0] / poses.shape[0]


def off_the_line(setup: RobotSetup, index: int, q: torch.Tensor) -> bool:
    """A linear segment `index` cannot start from q (n,): its line starts at the previous target
    (the first target's at the start pose), and the TCP at q is not there."""
    return index > 0 and not tcp_reached(setup, q, index - 1)


def _linear_segment(setup: RobotSetup, index: int, q: torch.Tensor) -> SegmentRun:
    if off_the_line(setup, index, q):
        return SegmentRun(index, no_motion(setup), LINEAR_PATH_BLOCKED, 0.0)
    waypoints, fraction = cartesian_path(setup, q, setup.targets[index].tcp_base)
    rows = sample_waypoints(torch.cat([q[None], waypoints]), setup.velocity, setup.control_period_s)
    return SegmentRun(index, rows, None if fraction >= 1.0 else LINEAR_PATH_BLOCKED, fraction)


def no_motion(setup: RobotSetup) -> torch.Tensor:
    """The rows (0, n) of a segment that does not move."""
    return torch.zeros(0, setup.dof)


def run_segments(setup: RobotSetup, solutions: list[TargetIK], free_segment) -> list[SegmentRun]:
    """The segments of a classical controller in order: targets without a collision-free IK
    solution skipped, linear ones along the Cartesian path, free ones by
    `free_segment(index, q) → SegmentRun`; each starts where the last one ended."""
    q, runs = setup.start_q.clone(), []
    for i, target in enumerate(setup.targets):
        if solutions[i].reason is not None:
            runs.append(SegmentRun(i, no_motion(setup), solutions[i].reason))
            continue
        run = _linear_segment(setup, i, q) if target.motion == "linear" else free_segment(i, q)
        runs.append(run)
        if run.rows.shape[0]:
            q = run.rows[-1]
    return runs


def segment_goal(setup: RobotSetup, solutions: list[TargetIK], index: int, q: torch.Tensor) -> torch.Tensor:
    """(n,) the joint goal of joint_path and the planner for free segment `index` from q (n,): the
    target's own joints where it is given by joints, else `goal_joints`."""
    given = setup.targets[index].joint_goal
    return given.to(q.dtype) if given is not None else goal_joints(setup, solutions[index], index, q)


def run_joint_path(setup: RobotSetup, solutions: list[TargetIK]) -> list[SegmentRun]:
    """The joint_path controller (see the module docstring)."""
    def free_segment(i: int, q: torch.Tensor) -> SegmentRun:
        goal = segment_goal(setup, solutions, i, q)
        return SegmentRun(i, sample_line(q, goal, setup.velocity, setup.control_period_s))

    return run_segments(setup, solutions, free_segment)


def run_planner(setup: RobotSetup, solutions: list[TargetIK], cfg) -> list[SegmentRun]:
    """The planner controller: RRT-Connect per free segment (see the module docstring).

    Args:
        cfg: a `tscli.simulate.planner.PlannerConfig` (time budget per segment, seed).
    """
    from tscli.simulate.planner import plan_joint_path

    kin = setup.robot.kinematics
    lower, upper = kin.lower.double().numpy(), kin.upper.double().numpy()

    def is_valid(states: np.ndarray) -> np.ndarray:
        return (~blocked(setup.check(torch.as_tensor(states, dtype=torch.float32)))).numpy()

    def free_segment(i: int, q: torch.Tensor) -> SegmentRun:
        started = time.perf_counter()
        goals = solutions[i].joints
        first = segment_goal(setup, solutions, i, q)
        plan = plan_joint_path(is_valid, lower, upper, q.double().numpy(), first[None].double().numpy(), cfg)
        if plan.waypoints is None and goals.shape[0] > 1 and setup.targets[i].joint_goal is None:
            plan = plan_joint_path(is_valid, lower, upper, q.double().numpy(), goals.double().numpy(), cfg)
        spent = time.perf_counter() - started
        if plan.waypoints is None:  # the start in collision counts as one (the checker finds it)
            failure = COLLISION if plan.status == "invalid_start" else TIMEOUT
            return SegmentRun(i, q[None] if failure == COLLISION else no_motion(setup), failure, planning_time_s=spent)
        waypoints = torch.as_tensor(plan.waypoints, dtype=torch.float32)
        waypoints[0] = q
        return SegmentRun(i, sample_waypoints(waypoints, setup.velocity, setup.control_period_s),
                          planning_time_s=spent)

    return run_segments(setup, solutions, free_segment)


def tcp_reached(setup: RobotSetup, q: torch.Tensor, index: int) -> bool:
    """Whether the TCP at q (n,) is within target `index`'s tolerances."""
    target = setup.targets[index]
    _, d, a = pose_error(setup.tcp_poses(q[None]), target.tcp_base[None])
    return float(d) <= target.tolerance_m and float(a) <= target.tolerance_rad
