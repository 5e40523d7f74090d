"""OMPL RRT-Connect in joint space with the project's own feasibility check as the validity check.

`plan_joint_path` plans one segment: from a start configuration (n,) to any of several goal
configurations (G, n) (a target's IK solutions), inside joint bounds. Validity is a caller's
batched function `is_valid(q (M, n) float64) -> (M,) bool` (for a robot: `feasibility_checker`,
one torch call per batch). OMPL sees it through two Python objects:

- a state validity checker (single states, a batch of 1), which OMPL calls on the start and
  goal states, on the states RRT-Connect adds to its goal tree and in the simplifier's repairs;
- a motion validator that checks an edge by interpolating it linearly at `resolution_rad`
  (the largest step of any joint between two checked states, both end states included) and
  calling `is_valid` once for all its states. It replaces OMPL's DiscreteMotionValidator,
  which would call the single-state checker once per state (one torch call each).

The planner (RRT-Connect, OMPL's default range: 0.2 × the diagonal of the joint box) runs
within `time_budget_s`. Before it, the straight joint line to each goal is checked (one batched
call for all goals); when one is free, the result is that line (to the nearest such goal in
max-norm) and OMPL is not called. After it,
OMPL's PathSimplifier (shortcutting, B-spline smoothing, vertex reduction, switching to a closer
goal among the goal states) runs within `simplify_budget_s`, and every edge of the final path is
checked again with `is_valid` at `resolution_rad` (the raw RRT-Connect path where the simplified
one fails): the returned path is valid by the caller's check, not only by OMPL's.

Reproducibility: OMPL's random generators are seeded from one process-wide seed generator;
`plan_joint_path` reseeds it with `cfg.seed + 1` (OMPL refuses 0) before it builds the planner,
so a call gives the same path for the same inputs and seed as long as neither the solve nor the
simplification is cut by its time budget (both stop on a wall clock, so a cut one depends on
the machine's speed). The straight-line shortcut and the final check are deterministic.

`time_parameterize` and `densify` turn waypoints into timestamps and control-period samples with
synchronous joint motion: on each edge every joint moves linearly and the slowest one (relative
to its velocity limit) runs at its limit, the convention of the project's cycle times
(`ReachEnv.motion_time`).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from tscli.errors import TaskspaceError

IsValid = Callable[[np.ndarray], np.ndarray]
STATUSES = ("exact", "timeout", "invalid_start", "invalid_goal", "invalid_path")


class PlannerError(TaskspaceError):
    """The planner was given malformed input (shapes, bounds, budgets, velocities)."""


@dataclass(frozen=True)
class PlannerConfig:
    """Budgets and resolution of one planned segment.

    Attributes:
        time_budget_s: wall-clock limit of the RRT-Connect solve (s).
        simplify_budget_s: wall-clock limit of the path simplification (s); 0 skips it. OMPL
            checks it between its simplification steps, so one step may run past it.
        resolution_rad: the largest joint step (max over joints, rad) between two checked
            states along an edge.
        seed: seed of OMPL's random generators (reseeded on every call).
    """

    time_budget_s: float = 2.0
    simplify_budget_s: float = 0.5
    resolution_rad: float = 0.01
    seed: int = 0


@dataclass
class PlannedPath:
    """The result of `plan_joint_path`.

    Attributes:
        waypoints: (W, n) float64 joint waypoints, the start first and one of the goals last
            (exactly); None when no path was found.
        status: "exact" (found and verified), "timeout" (no exact solution within the budget),
            "invalid_start" (the start is invalid or outside the bounds), "invalid_goal"
            (every goal is invalid or outside the bounds) or "invalid_path" (OMPL found a path
            but neither the simplified nor the raw one passes the final check; not seen so far).
        planning_time_s: wall time of the whole call (line check, solve, simplification and the
            final check).
        states_checked: joint states passed to `is_valid` in all (single ones and edge batches).
        goal_index: the row of `goals` the path ends at; None without a path.
        check_calls: calls of `is_valid` (each one batch).
    """

    waypoints: np.ndarray | None
    status: str
    planning_time_s: float
    states_checked: int
    goal_index: int | None = None
    check_calls: int = 0


class _CountingCheck:
    """`is_valid` with counts of its calls and of the states it was given."""

    def __init__(self, is_valid: IsValid, n: int) -> None:
        self.is_valid = is_valid
        self.n = n
        self.states = 0
        self.calls = 0

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, self.n)
        self.states += q.shape[0]
        self.calls += 1
        out = np.asarray(self.is_valid(q), dtype=bool).reshape(-1)
        if out.shape[0] != q.shape[0]:
            raise PlannerError(f"is_valid returned {out.shape[0]} flags for {q.shape[0]} states: "
                               "return one bool per row of its (M, n) input")
        return out


def edge_states(a: np.ndarray, b: np.ndarray, resolution_rad: float) -> np.ndarray:
    """The states checked along the edge a → b (n,): (S, n), both ends included, consecutive states
    at most `resolution_rad` apart in every joint (S = ceil(max |b − a| / resolution) + 1).
    The same states (bit for bit, in reverse order) for b → a."""
    if tuple(b) < tuple(a):
        return np.ascontiguousarray(edge_states(b, a, resolution_rad)[::-1])
    steps = max(1, math.ceil(float(np.max(np.abs(b - a))) / resolution_rad - 1e-9))
    t = np.linspace(0.0, 1.0, steps + 1)[:, None]
    return a[None, :] + t * (b - a)[None, :]


def path_states(waypoints: np.ndarray, resolution_rad: float) -> np.ndarray:
    """Every state `edge_states` checks along the path (W, n) → (S, n), start first."""
    if waypoints.shape[0] == 1:
        return waypoints.copy()
    return np.concatenate([edge_states(waypoints[i], waypoints[i + 1], resolution_rad)[(i > 0):]
                           for i in range(waypoints.shape[0] - 1)])


def path_is_valid(is_valid: IsValid, waypoints: np.ndarray, resolution_rad: float) -> bool:
    """Every state along the path (W, n) at `resolution_rad` is valid (one `is_valid` call)."""
    return bool(np.all(is_valid(path_states(waypoints, resolution_rad))))


def _check_inputs(lower, upper, start, goals, cfg: PlannerConfig):
    lower = np.asarray(lower, dtype=np.float64).reshape(-1)
    upper = np.asarray(upper, dtype=np.float64).reshape(-1)
    n = lower.shape[0]
    start = np.asarray(start, dtype=np.float64)
    goals = np.asarray(goals, dtype=np.float64)
    if goals.ndim == 1:
        goals = goals[None, :]
    if n == 0 or upper.shape != (n,) or start.shape != (n,) or goals.ndim != 2 or goals.shape[1] != n:
        raise PlannerError(f"plan_joint_path: lower/upper ({lower.shape}, {upper.shape}), start {start.shape} "
                           f"and goals {goals.shape} must be (n,), (n,), (n,) and (G, n)")
    if goals.shape[0] == 0:
        raise PlannerError("plan_joint_path: goals is empty: give at least one goal configuration (G ≥ 1)")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise PlannerError("plan_joint_path: joint bounds must be finite with lower < upper: use the sampling "
                           "bounds (±π for unlimited joints)")
    if not np.all(np.isfinite(start)) or not np.all(np.isfinite(goals)):
        raise PlannerError("plan_joint_path: start and goals must be finite")
    if not (cfg.time_budget_s > 0 and cfg.simplify_budget_s >= 0 and cfg.resolution_rad > 0):
        raise PlannerError(f"PlannerConfig: time_budget_s ({cfg.time_budget_s}) and resolution_rad "
                           f"({cfg.resolution_rad}) must be > 0, simplify_budget_s ({cfg.simplify_budget_s}) ≥ 0")
    return lower, upper, start, goals


def _inside(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    return np.all((q >= lower) & (q <= upper), axis=-1)


def plan_joint_path(is_valid: IsValid, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
                    goals: np.ndarray, cfg: PlannerConfig = PlannerConfig()) -> PlannedPath:
    """A valid joint path from `start` (n,) to one of `goals` (G, n) inside [lower, upper] (n,).

    is_valid: (M, n) float64 → (M,) bool, called on batches (edges) and single states.
    Raises PlannerError on malformed input; exceptions of `is_valid` propagate.
    """
    t0 = time.perf_counter()
    lower, upper, start, goals = _check_inputs(lower, upper, start, goals, cfg)
    n = lower.shape[0]
    check = _CountingCheck(is_valid, n)

    def result(waypoints, status, goal_index=None) -> PlannedPath:
        return PlannedPath(waypoints, status, time.perf_counter() - t0, check.states, goal_index, check.calls)

    if not (_inside(start, lower, upper) and check(start[None])[0]):
        return result(None, "invalid_start")
    good = _inside(goals, lower, upper)
    if good.any():
        good[good] = check(goals[good])
    if not good.any():
        return result(None, "invalid_goal")
    goal_rows = np.flatnonzero(good)

    # the straight joint line to the goals, nearest (max-norm) first: one batch for all of them
    order = goal_rows[np.argsort(np.max(np.abs(goals[goal_rows] - start), axis=1), kind="stable")]
    lines = [edge_states(start, goals[g], cfg.resolution_rad) for g in order]
    flags = check(np.concatenate(lines))
    bounds = np.cumsum([0] + [len(s) for s in lines])
    for k, g in enumerate(order):
        if flags[bounds[k]:bounds[k + 1]].all():
            return result(np.stack([start, goals[g]]), "exact", int(g))

    found = _solve(check, lower, upper, start, goals[goal_rows], cfg)
    if found is None:
        return result(None, "timeout")
    # the simplifier inserts states on checked edges, whose new sub-edges were not checked at
    # these exact states: the final check may refuse a simplified path; then the raw one
    for path in found:
        # the path ends at a copy of one goal state: snap it to the input row
        g = int(goal_rows[int(np.argmin(np.max(np.abs(goals[goal_rows] - path[-1]), axis=1)))])
        path[0], path[-1] = start, goals[g]
        if path_is_valid(check, path, cfg.resolution_rad):
            return result(path, "exact", g)
    return result(None, "invalid_path")


@functools.cache
def _ompl_checkers():
    """OMPL subclasses (imported on first use): a single-state checker and an edge checker, both
    calling a `_CountingCheck`. They hold no OMPL object (no reference cycle through C++)."""
    from ompl import base as ob

    class StateCheck(ob.StateValidityChecker):
        def __init__(self, si, check: _CountingCheck) -> None:
            super().__init__(si)
            self.check = check

        def isValid(self, state) -> bool:
            return bool(self.check(_values(state, self.check.n)[None])[0])

    class EdgeCheck(ob.MotionValidator):
        def __init__(self, si, check: _CountingCheck, resolution_rad: float) -> None:
            super().__init__(si)
            self.check = check
            self.resolution_rad = resolution_rad

        def checkMotion(self, s1, s2) -> bool:
            n = self.check.n
            return bool(self.check(edge_states(_values(s1, n), _values(s2, n), self.resolution_rad)).all())

    return StateCheck, EdgeCheck


def _values(state, n: int) -> np.ndarray:
    """An OMPL real-vector state → (n,) float64."""
    return np.array([state[i] for i in range(n)], dtype=np.float64)


def _solve(check: _CountingCheck, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
           goals: np.ndarray, cfg: PlannerConfig, batch_edges: bool = True) -> list[np.ndarray] | None:
    """RRT-Connect + simplification: [simplified, raw] waypoints (W, n) each (only [raw] when
    nothing was simplified), or None without an exact solution.

    batch_edges=False (benchmarks only): OMPL's own DiscreteMotionValidator checks edges, one
    single-state call per state, with a Euclidean step of `resolution_rad` between states.

    Every OMPL object lives in this call only, so all are freed when it returns (nanobind then
    reports no leak at interpreter exit).
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)  # OMPL logs to the console otherwise; results are returned
    ou.RNG.setSeed(int(cfg.seed) % (2**31 - 2) + 1)
    state_check, edge_check = _ompl_checkers()
    n = lower.shape[0]
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    si = setup.getSpaceInformation()
    si.setStateValidityChecker(state_check(si, check))
    if batch_edges:
        si.setMotionValidator(edge_check(si, check, cfg.resolution_rad))
    else:
        si.setStateValidityCheckingResolution(cfg.resolution_rad / space.getMaximumExtent())

    def state_of(q: np.ndarray):
        s = space.allocState()
        for i in range(n):
            s[i] = float(q[i])
        return s

    setup.setStartState(state_of(start))
    goal = ob.GoalStates(si)
    for q in goals:
        goal.addState(state_of(q))
    setup.setGoal(goal)
    setup.setPlanner(og.RRTConnect(si))
    setup.solve(float(cfg.time_budget_s))
    if not setup.haveExactSolutionPath():
        return None
    path = setup.getSolutionPath()

    def waypoints() -> np.ndarray:
        return np.stack([_values(path.getState(i), n) for i in range(path.getStateCount())])

    raw = waypoints()
    if cfg.simplify_budget_s <= 0 or len(raw) <= 2:
        return [raw]
    setup.getPathSimplifier().simplify(path, float(cfg.simplify_budget_s), False)
    return [waypoints(), raw]


def time_parameterize(waypoints: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Timestamps (W,) of waypoints (W, n), 0 first: each edge takes max_j |Δq_j| / velocity_j (s),
    the time of synchronous linear joint motion with the slowest joint at its limit."""
    waypoints = np.asarray(waypoints, dtype=np.float64)
    velocity = np.asarray(velocity, dtype=np.float64).reshape(-1)
    if waypoints.ndim != 2 or waypoints.shape[0] == 0 or velocity.shape != (waypoints.shape[1],):
        raise PlannerError(f"time_parameterize: waypoints {waypoints.shape} and velocity {velocity.shape} "
                           "must be (W ≥ 1, n) and (n,)")
    if not np.all(velocity > 0):
        raise PlannerError("time_parameterize: every joint velocity limit must be > 0 (rad/s or m/s)")
    edge = np.max(np.abs(np.diff(waypoints, axis=0)) / velocity, axis=1) if waypoints.shape[0] > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(edge)])


def densify(waypoints: np.ndarray, velocity: np.ndarray, control_period_s: float) -> np.ndarray:
    """The time-parameterized path (W, n) sampled every `control_period_s`: (T, n), the start
    first and the last waypoint last (T = ceil(duration / period) + 1; the last interval may be
    shorter). Samples lie on the piecewise-linear path, so no joint exceeds its velocity limit
    between two samples."""
    if not control_period_s > 0:
        raise PlannerError(f"densify: control_period_s = {control_period_s}: use a period > 0 (s)")
    waypoints = np.asarray(waypoints, dtype=np.float64)
    stamps = time_parameterize(waypoints, velocity)
    total = float(stamps[-1])
    count = max(0, math.ceil(total / control_period_s - 1e-9))
    t = np.minimum(np.arange(count + 1) * control_period_s, total)
    if count == 0:
        return waypoints[:1].copy()
    out = np.empty((t.shape[0], waypoints.shape[1]))
    for j in range(waypoints.shape[1]):
        out[:, j] = np.interp(t, stamps, waypoints[:, j])
    out[-1] = waypoints[-1]
    return out


def feasibility_checker(robot, obstacles) -> IsValid:
    """`is_valid` for one robot in one scene: (M, n) float64 joints → (M,) bool, True where
    `robot.check` (the two-level verdict: contacts decided on the meshes) reports no collision
    (self, obstacle, tool), no floor violation and no joint limit violation. The workspace box and the IK residual are not validity conditions here.

    robot: a `tscli.env.robot_runtime.RobotRuntime`; obstacles: `Obstacles` with batch 1
    (its base frame), or None for no obstacles.
    """
    if obstacles is not None and obstacles.batch != 1:
        raise PlannerError(f"feasibility_checker: obstacles have batch {obstacles.batch}: give one scene (batch 1)")
    dtype = robot.kinematics.lower.dtype
    if obstacles is not None:
        obstacles = obstacles.to(dtype=dtype)

    def is_valid(q: np.ndarray) -> np.ndarray:
        qt = torch.as_tensor(np.ascontiguousarray(q), dtype=dtype).reshape(-1, robot.kinematics.dof)
        with torch.no_grad():
            report, _ = robot.check(qt, None if obstacles is None else obstacles.expand(qt.shape[0]), exact=True)
        ok = ~(report.collision | report.floor_violation | report.joint_limit_violation)
        return ok.cpu().numpy()

    return is_valid
