"""The policy's one batch of `bench motion` problems: wall time with the problems sharing one robot
runtime (what `bench motion` builds: one robot of the env over all its envs, each check and IK
solve one call) against the same setups each with its own copy of the runtime (one robot per
env, the env looping over them), in the same process, on the same problems. Prints both, the
ratio, on how many problems the two gave the same steps and how many reached their goal.

    .venv/bin/python benchmarks/motion_batch.py /tmp/mbm/problems --robot mbm_ur5 \
        --robot-path /tmp/mbmpacks --problems 1-3 [--rollouts 1] [--approach 0]

The controller's steps only (`run_policy_rollouts`): the targets' IK is solved once before and
not timed, the trajectory checker does not run.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import time
from pathlib import Path

import torch


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("folder", type=Path)
    parser.add_argument("--robot", required=True)
    parser.add_argument("--robot-path", action="append", default=[])
    parser.add_argument("--problems", default="1-3")
    parser.add_argument("--scenarios", default=None)
    parser.add_argument("--rollouts", type=int, default=1)
    parser.add_argument("--approach", type=float, default=0.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    from tscli.bench.motion import find_problems, parse_range, problem_process
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.robots.registry import discover
    from tscli.simulate.cell_env import Rollouts, run_policy_rollouts
    from tscli.simulate.setup import build_setups
    from tscli.simulate.targets import target_solutions

    pack = discover(args.robot_path).get(args.robot)
    policy = choose_policy(SHARED_POLICY_DIR, None).policy
    recipe = eval_recipe(policy.recipe_path)
    first, last = parse_range(args.problems)
    names = args.scenarios.split(",") if args.scenarios else None
    problems = find_problems(args.folder, names, first, last)
    runtimes: dict = {}
    shared = []
    for problem in problems:
        process, placement = problem_process(problem, pack, 0.01, 5.0)
        shared.extend(build_setups(process, [pack], [placement], recipe.env, runtimes=runtimes))
    solutions = [target_solutions(s, torch.Generator().manual_seed(0)) for s in shared]
    own = [dataclasses.replace(s, robot=copy.copy(s.robot)) for s in shared]  # a runtime object each
    rollouts = Rollouts(args.rollouts, 0.3, False, args.approach)
    times, rows, reached = {}, {}, {}
    for name, setups in (("one runtime per env", own), ("shared runtime", shared)):
        started = time.perf_counter()
        runs, _ = run_policy_rollouts(setups, solutions, policy, recipe, rollouts)
        times[name] = time.perf_counter() - started
        rows[name] = [torch.cat([r.rows for r in rs]) for rs in runs]
        reached[name] = sum(all(r.failure is None for r in rs) for rs in runs)
    same = sum(a.shape == b.shape and torch.allclose(a, b, atol=1e-4)
               for a, b in zip(rows["one runtime per env"], rows["shared runtime"]))
    steps = sum(r.shape[0] for r in rows["shared runtime"])
    print(f"{len(problems)} problems, {args.rollouts} rollout(s), approach {args.approach:g} m, {steps} steps")
    for name, t in times.items():
        print(f"  {name:20s} {t:8.1f} s  ({t / len(problems):.3f} s per problem), goal reached on "
              f"{reached[name]} (the controller's verdict)")
    print(f"  ratio {times['one runtime per env'] / times['shared runtime']:.1f}x; the same steps (1e-4 rad) on "
          f"{same} of {len(problems)} problems (float32 rounding differs with the batch size; a near-tie "
          f"verdict can then send a run another way)")


if __name__ == "__main__":
    main()
