"""Start and goal validity of MotionBenchMaker problems: taskspace's two-level verdict against FCL.

    .venv/bin/python benchmarks/mbm_validity.py PROBLEMS --robot-path PACKS --robot ID [--problems 1-90]

PROBLEMS is the unpacked MBM `problems/` folder (`tar xjf ../shared/mbm/ur5/problems.tar.bz2 -C DIR`),
PACKS a folder with the robot imported by `taskspace add-robot URDF --srdf SRDF`. Each problem's
start and goal joints are placed as `taskspace bench motion` places them (robot at its URDF root,
the scene in the root frame, no extra tool). The verdict is the one every user-facing check reads
(`RobotSetup.check`: capsules, contacts decided on the meshes); the reference is python-fcl on the
pack's meshes, the SRDF's disabled pairs skipped, every link against every scene primitive (as
MoveIt checks, no floor). Prints per scenario: configurations, agreement, called free by us but
colliding for FCL, called colliding by us but free for FCL.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch


def main(argv: list[str]) -> int:
    from tscli.bench.motion import find_problems, parse_range, problem_process
    from tscli.collision.fcl_reference import FclReference
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR
    from tscli.robots.registry import discover
    from tscli.simulate.setup import build_setups

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problems", type=Path)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--robot-path", type=Path, action="append", default=[])
    ap.add_argument("--problems", dest="range", default="1-90")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    first, last = parse_range(args.range)
    pack = discover(args.robot_path).get(args.robot)
    recipe = eval_recipe(SHARED_POLICY_DIR / "recipe.toml")
    problems = find_problems(args.problems, None, first, last)
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    runtimes: dict = {}
    reference = None
    t0 = time.perf_counter()
    for problem in problems:
        process, placement = problem_process(problem, pack, 0.01, 5.0)
        (setup,) = build_setups(process, [pack], [placement], recipe.env, runtimes=runtimes)
        goal = setup.targets[0].joint_goal
        q = torch.stack([setup.start_q, goal if goal is not None else setup.start_q]).to(torch.float32)
        report = setup.check(q)
        ours = (report.self_collision | report.obstacle_collision | report.tool_collision
                | report.floor_violation).numpy()
        model = setup.robot.collision
        if reference is None:
            reference = FclReference(pack, model)
        poses = setup.robot.kinematics.link_poses(q.double()).numpy()
        fcl = reference.check(poses, setup.obstacles.expand(2).to(dtype=torch.float64))
        theirs = fcl.self_collision | fcl.obstacle_collision
        for row in range(2 if goal is not None else 1):
            c = counts[problem.scenario]
            c["configurations"] += 1
            c["agree"] += int(ours[row] == theirs[row])
            c["free_but_colliding"] += int(not ours[row] and theirs[row])
            c["colliding_but_free"] += int(ours[row] and not theirs[row])
            c["fcl_colliding"] += int(theirs[row])
    total = defaultdict(int)
    print(f"{'scenario':28s} {'configs':>7s} {'agree':>7s} {'free but colliding':>19s} {'colliding but free':>19s} "
          f"{'FCL colliding':>13s}")
    for scenario, c in counts.items():
        for k, v in c.items():
            total[k] += v
        print(f"{scenario:28s} {c['configurations']:7d} {c['agree']:7d} {c['free_but_colliding']:19d} "
              f"{c['colliding_but_free']:19d} {c['fcl_colliding']:13d}")
    print(f"{'all':28s} {total['configurations']:7d} {total['agree']:7d} {total['free_but_colliding']:19d} "
          f"{total['colliding_but_free']:19d} {total['fcl_colliding']:13d}")
    print(f"agreement {total['agree'] / max(1, total['configurations']):.4f}; {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
