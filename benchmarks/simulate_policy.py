"""The policy controller of `taskspace simulate` on a 10-target cell and 5 robots: wall time of the
batched run (all robots in one env, what `simulate` does) against the same robots one at a time,
measured in the same process.

    .venv/bin/python benchmarks/simulate_policy.py [--cell cells/shelf_bins.toml] [--repeat 2]

Target (issue 17): the batched policy run of a 10-target cell on 5 robots in ≤ 30 s on 2 cores.
Times exclude process start-up and policy loading; the IK of the targets (shared by the
controllers) is timed separately.
"""

from __future__ import annotations

import argparse
import os
import time

import torch


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cell", default="cells/shelf_bins.toml")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.robots.registry import discover
    from tscli.simulate.cell_env import run_policy
    from tscli.simulate.process import load_process
    from tscli.simulate.setup import build_setups, placements
    from tscli.simulate.targets import target_solutions

    policy = choose_policy(SHARED_POLICY_DIR).policy
    recipe = eval_recipe(policy.recipe_path)
    process = load_process(args.cell)
    registry = discover()
    chosen = placements(process, "all", list(registry.packs))
    setups = build_setups(process, [registry.get(p.id) for p in chosen], chosen, recipe.env)
    t = time.perf_counter()
    solutions = [target_solutions(s, torch.Generator().manual_seed(0)) for s in setups]
    ik_s = time.perf_counter() - t
    print(f"cell {args.cell}: {len(process.targets)} targets, robots {', '.join(s.pack.id for s in setups)}; "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"target IK, all robots: {ik_s:.2f} s")
    for r in range(args.repeat):
        t = time.perf_counter()
        runs = run_policy(setups, solutions, policy, recipe)
        batched = time.perf_counter() - t
        t = time.perf_counter()
        for s, sol in zip(setups, solutions):
            run_policy([s], [sol], policy, recipe)
        alone = time.perf_counter() - t
        steps = sum(int(seg.rows.shape[0]) for robot in runs for seg in robot)
        print(f"[{r}] batched {batched:.2f} s ({steps} robot-steps), one robot at a time {alone:.2f} s: "
              f"{alone / batched:.2f}x; load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
