"""The planner controller's core on a blocked joint line: batched edge checks vs OMPL's per-state ones.

    python benchmarks/planner_edge_checks.py [--robot crx10ia] [--seeds 10] [--per-state-seeds 3]
                                             [--per-state-budget 60]

The scene: one box (centre (0.55, −0.15, 0.55) m, half-extents 0.1 m, base frame) on the tool
path of the home configuration; start = home with J1 = +1 rad, goal = home with J1 = −1 rad, so
the joint line sweeps the tool through the box. Validity = `feasibility_checker` (the project's
batched capsule check: self, obstacle, tool, floor, joint limits), torch on 1 thread.

- batch: `plan_joint_path` as shipped (RRT-Connect 2 s budget, simplification 0.5 s, edges
  checked in one `is_valid` call each at 0.01 rad max-norm steps), one run per seed.
- batch_solve_only / per_state_solve_only: RRT-Connect alone (no line check, no simplification,
  `--per-state-budget` seconds), edges checked by the batched validator or by OMPL's
  DiscreteMotionValidator (one `is_valid` call per state, Euclidean steps of 0.01 rad, so
  somewhat more states per edge).
Also the cost of one `is_valid` call for batches of 1, 100 and 1000 states.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch

from tscli.collision.obstacles import Box, Obstacles
from tscli.env.config import EnvConfig
from tscli.env.robot_runtime import RobotRuntime
from tscli.robots.registry import get_pack
from tscli.simulate.planner import (PlannerConfig, _CountingCheck, _solve, edge_states, feasibility_checker,
                                    path_states, plan_joint_path, time_parameterize)


def summary(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="crx10ia")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--per-state-seeds", type=int, default=3)
    parser.add_argument("--per-state-budget", type=float, default=60.0)
    args = parser.parse_args()
    torch.set_num_threads(1)

    pack = get_pack(args.robot)
    robot = RobotRuntime.build(pack, slice(0, 1), EnvConfig(num_envs=1))
    box = Obstacles.from_specs([[Box((0.55, -0.15, 0.55), (0.1, 0.1, 0.1))]])
    is_valid = feasibility_checker(robot, box)
    lo, hi = (t.double().numpy() for t in robot.kinematics.sampling_bounds())
    start, goal = np.array(pack.home), np.array(pack.home)
    start[0], goal[0] = 1.0, -1.0
    line = edge_states(start, goal, 0.01)
    out: dict = {"robot": args.robot, "line_states": len(line), "line_blocked": bool(not is_valid(line).all()),
                 "torch_threads": torch.get_num_threads()}

    rng = np.random.default_rng(0)
    cost = {}
    for m in (1, 100, 1000):
        q = start + 0.05 * rng.standard_normal((m, len(start)))
        is_valid(q)
        t = time.perf_counter()
        for _ in range(20):
            is_valid(q)
        cost[str(m)] = (time.perf_counter() - t) / 20 * 1e3
    out["is_valid_ms_per_call"] = cost

    runs = []
    for seed in range(args.seeds):
        r = plan_joint_path(is_valid, lo, hi, start, goal[None], PlannerConfig(seed=seed))
        row = {"seed": seed, "status": r.status, "time_s": r.planning_time_s, "states_checked": r.states_checked,
               "check_calls": r.check_calls}
        if r.waypoints is not None:
            row.update(waypoints=len(r.waypoints),
                       motion_time_s=float(time_parameterize(r.waypoints, np.array(pack.velocity))[-1]),
                       valid_at_1mrad=bool(is_valid(path_states(r.waypoints, 0.001)).all()))
        runs.append(row)
    done = [r for r in runs if r["status"] == "exact"]
    out["batch"] = {"runs": runs, "solved": f"{len(done)}/{len(runs)}",
                    "time_s": summary([r["time_s"] for r in runs]),
                    "states_checked": summary([r["states_checked"] for r in runs]),
                    "check_calls": summary([r["check_calls"] for r in runs]),
                    "motion_time_s": summary([r["motion_time_s"] for r in done]) if done else None}

    for name, batch_edges, seeds in (("batch_solve_only", True, args.seeds),
                                     ("per_state_solve_only", False, args.per_state_seeds)):
        rows = []
        for seed in range(seeds):
            check = _CountingCheck(is_valid, len(start))
            cfg = PlannerConfig(time_budget_s=args.per_state_budget, simplify_budget_s=0.0, seed=seed)
            t = time.perf_counter()
            found = _solve(check, lo, hi, start, goal[None], cfg, batch_edges=batch_edges)
            path = None if found is None else found[0]
            rows.append({"seed": seed, "solved": path is not None, "time_s": time.perf_counter() - t,
                         "states_checked": check.states, "check_calls": check.calls,
                         "waypoints": None if path is None else len(path),
                         "motion_time_s": None if path is None else
                         float(time_parameterize(path, np.array(pack.velocity))[-1])})
        out[name] = {"runs": rows, "budget_s": args.per_state_budget,
                     "time_s": summary([r["time_s"] for r in rows]),
                     "states_checked": summary([r["states_checked"] for r in rows])}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
