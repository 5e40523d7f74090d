"""`simulate --workers N / --address ADDR`: the controllers of a process as Ray tasks.

    result = simulate_on_ray(process, setups, chosen, controllers, policy, recipe, planner_cfg, seed,
                             workers=2, address=None, robot_paths=[], on_progress=...)
    run_controllers_on_ray(processes, placements, robots, controllers, ...)   # robots in several processes

The caller solves every robot's target IK (`solve_targets`, as one process does) and sends the
solutions with the tasks. A task is one (robot, controller) for `joint_path` and `planner`, and
one task for the `policy` controller on all robots of the process: the policy runs them in one
batch as a one-process run does (a batch of B robots rounds its floating-point sums otherwise
than B batches of one, so splitting it would change the trajectories). For robots that each
stand in their own process (`run_controllers_on_ray`, `bench motion`) that task returns the
batch's runs unchecked and the checker runs on them in up to `CHECK_PARTS` further tasks
(`check_task`), parts of about equal work by the runs' path lengths (`_parts`), so checking the
paths of a large batch is spread over the workers; the robots of
one process are checked in the policy's task (their setups are built together). Each task rebuilds its
robots' setups from the process, the placements and the recipe's env (`build_setups`, the packs
from `tscli.cluster.worker_registry`), runs `run_controller` and returns the
`ControllerResult`s; the caller puts them together in the one-process order (their arrays
copied out of Ray's read-only object store: `owned`), so the document is
identical to `simulate` in one process apart from the wall times — and, for the planner, as
long as neither of its time budgets cuts a solve or a simplification (a cut one depends on the
machine's speed in one process too). `run_controllers_on_ray` is the same for robots that each
stand in their own process (`bench motion`: one per problem).
"""

from __future__ import annotations

import dataclasses
from typing import Iterable

import numpy as np
import torch

from tscli.cluster import ray_session, task_error, worker_registry
from tscli.policy.payload import policy_from_payload, policy_payload
from tscli.simulate.runner import (ControllerResult, PolicyBatch, ProgressCallback, RobotResult, SimulationResult,
                                   evaluate_policy_batch, run_controller, run_policy_batch, solve_targets)
from tscli.simulate.setup import RobotSetup, build_setups
from tscli.simulate.trajectory import CHECK_RESOLUTION_RAD


def run_task(process, placements: list, labels: list[str], solutions: list, ik_times: list[float],
             name: str, payload: dict | None, recipe, planner_cfg, seed: int, robot_paths: tuple[str, ...],
             timing: str = "retimed", rollouts=None, unchecked: bool = False) -> dict | PolicyBatch:
    """One task (runs in a worker): controller `name` on the robots `placements` (keyed by
    `labels`) from their target solutions, timed by `timing` (`rollouts`: the policy's, as in
    `run_controller`); `process`: the one process they all
    stand in, or a list of processes, one per placement (their setups sharing robot runtimes).
    {label: ControllerResult}; with `unchecked`, the policy's `PolicyBatch` (`check_task` checks it)."""
    robots = _robots(process, placements, labels, solutions, ik_times, recipe, robot_paths)
    policy = policy_from_payload(payload) if payload is not None else None
    if name == "policy" and unchecked:
        return run_policy_batch(robots, policy, recipe, rollouts, seed)
    run_controller(name, robots, policy, recipe, planner_cfg, seed, timing=timing, rollouts=rollouts)
    return {label: r.controllers[name] for label, r in robots.items()}


def check_task(process, placements: list, labels: list[str], solutions: list, ik_times: list[float], recipe,
               robot_paths: tuple[str, ...], timing: str, batch: PolicyBatch) -> dict:
    """One task (runs in a worker): the checker on a part of the policy's batch (`batch` holds
    the runs of these robots only). {label: ControllerResult}."""
    robots = _robots(process, placements, labels, solutions, ik_times, recipe, robot_paths)
    evaluate_policy_batch(robots, batch, timing)
    return {label: r.controllers["policy"] for label, r in robots.items()}


def _robots(process, placements: list, labels: list[str], solutions: list, ik_times: list[float], recipe,
            robot_paths: tuple[str, ...]) -> dict[str, RobotResult]:
    """The robots of a task, their setups rebuilt from the process(es) and placements."""
    torch.set_num_threads(1)
    registry = worker_registry(tuple(robot_paths))
    if isinstance(process, list):
        runtimes: dict = {}
        setups = [build_setups(each, [registry.get(p.id)], [p], recipe.env, runtimes=runtimes)[0]
                  for each, p in zip(process, placements)]
    else:
        setups = build_setups(process, [registry.get(p.id) for p in placements], placements, recipe.env)
    return {label: RobotResult(s, sol, t) for label, s, sol, t in zip(labels, setups, solutions, ik_times)}


def owned(result: ControllerResult) -> ControllerResult:
    """`result` with its arrays copied into writable memory of this process: `ray.get` hands
    numpy arrays back as read-only views of the object store, and torch warns on (and may not
    write) a tensor made from one, as the CSV writer does with `tcp_world`."""
    return dataclasses.replace(result, rows=np.array(result.rows), times=np.array(result.times),
                               tcp_world=np.array(result.tcp_world), clearance=np.array(result.clearance),
                               blocked=np.array(result.blocked), velocities=np.array(result.velocities),
                               accelerations=np.array(result.accelerations))


CHECK_PARTS = 8
"""The policy's batch is checked in at most this many tasks (parts of its robots of about equal work)."""


def _parts(costs: list[float], parts: int) -> list[list[int]]:
    """The indices of costs in at most `parts` non-empty parts of nearly equal total cost, the
    costliest part first: each index, costliest first, joins the part with the least so far."""
    bins: list[list[int]] = [[] for _ in range(min(parts, len(costs)))]
    load = [0.0] * len(bins)
    for i in sorted(range(len(costs)), key=lambda i: -costs[i]):
        b = load.index(min(load))
        bins[b].append(i)
        load[b] += costs[i]
    order = sorted(range(len(bins)), key=lambda b: -load[b])
    return [sorted(bins[b]) for b in order]


def _check_cost(runs: list) -> float:
    """About the work of checking one robot's segment runs: the joint path's length in its
    largest-moving joint over the checker's `CHECK_RESOLUTION_RAD` (the edges' states) plus its
    rows (the retiming)."""
    cost = 0.0
    for run in runs:
        rows = run.rows
        cost += float(rows.shape[0])
        if rows.shape[0] > 1:
            cost += float((rows[1:] - rows[:-1]).abs().amax(dim=1).sum()) / CHECK_RESOLUTION_RAD
    return cost


def simulate_on_ray(process, setups: list[RobotSetup], placements: list, controllers: list[str], policy,
                    recipe, planner_cfg=None, seed: int = 0, workers: int | None = None,
                    address: str | None = None, robot_paths: Iterable[str] = (),
                    on_progress: ProgressCallback | None = None, timing: str = "retimed") -> SimulationResult:
    """`tscli.simulate.runner.simulate` with the controller runs as Ray tasks (the module
    docstring): a local instance with `workers` CPUs, or the cluster at `address`.

    `setups` are the caller's (for the report), built from `placements` with `recipe.env`; the
    tasks build the same ones. `policy` is used only by the policy controller; `planner_cfg`
    None: `run_controller`'s default. `on_progress(robot, controller)` is called as each robot's run
    arrives. A task's error is raised here as it was raised there; on any error or Ctrl-C the
    other tasks are cancelled.
    """
    robots = solve_targets(setups, None, seed)
    run_controllers_on_ray([process] * len(placements), placements, robots, controllers, policy, recipe,
                           planner_cfg, seed, workers, address, robot_paths, on_progress, timing)
    return SimulationResult(process, robots)


def run_controllers_on_ray(processes: list, placements: list, robots: dict[str, RobotResult], controllers: list[str],
                           policy, recipe, planner_cfg=None, seed: int = 0, workers: int | None = None,
                           address: str | None = None, robot_paths: Iterable[str] = (),
                           on_progress: ProgressCallback | None = None, timing: str = "retimed",
                           rollouts=None) -> None:
    """Each controller on every robot of `robots` (their target solutions solved) as Ray tasks,
    stored in each robot's `controllers` in the order of `controllers` (as `run_controller`
    stores them): the policy as one task over all robots (one batch), joint_path and planner as
    one task per robot, each timed by `timing` (`rollouts`: the policy's, `run_controller`). Robot
    i of `robots` stands in `processes[i]` at `placements[i]`."""
    labels = list(robots)
    results: dict[tuple[str, str], object] = {}
    with ray_session(workers, address) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(run_task)
        checker = ray.remote(num_cpus=1, max_retries=0)(check_task)
        recipe_ref, paths = ray.put(recipe), tuple(robot_paths)
        one = all(p is processes[0] for p in processes)
        shared = ray.put(processes[0]) if one else None
        payload = ray.put(policy_payload(policy)) if "policy" in controllers else None

        def submit(name: str, indices: list[int]):
            return task.remote(shared if one else [processes[i] for i in indices],
                               [placements[i] for i in indices], [labels[i] for i in indices],
                               [robots[labels[i]].solutions for i in indices],
                               [robots[labels[i]].ik_time_s for i in indices], name,
                               payload if name == "policy" else None, recipe_ref, planner_cfg, seed, paths, timing,
                               rollouts, unchecked=not one)

        def check(batch: PolicyBatch) -> list:
            refs = []
            for part in _parts([_check_cost(runs) for runs in batch.runs], CHECK_PARTS):
                own = dataclasses.replace(batch, runs=[batch.runs[i] for i in part], kept=[batch.kept[i] for i in part])
                refs.append(checker.remote([processes[i] for i in part],
                                           [placements[i] for i in part], [labels[i] for i in part],
                                           [robots[labels[i]].solutions for i in part],
                                           [robots[labels[i]].ik_time_s for i in part], recipe_ref, paths, timing,
                                           own))
            return refs

        pending = {}
        # the longest first: the policy's one batch, then the planners, then the joint lines
        for name in sorted(controllers, key=("policy", "planner", "joint_path").index):
            groups = [list(range(len(labels)))] if name == "policy" else [[i] for i in range(len(labels))]
            for indices in groups:
                pending[submit(name, indices)] = name
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    name = pending.pop(ref)
                    try:
                        done = ray.get(ref)
                    except Exception as exc:  # noqa: BLE001 - Ray wraps the task's own error
                        raise task_error(exc) from None
                    if isinstance(done, PolicyBatch):  # unchecked: its checks, in parts, on the free workers
                        pending.update({r: name for r in check(done)})
                        continue
                    for label, controller_result in done.items():
                        results[(label, name)] = owned(controller_result)
                        if on_progress:
                            on_progress(label, name)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    for name in controllers:
        for label in labels:
            robots[label].controllers[name] = results[(label, name)]
