"""Does a policy meet issue 17's bar on the example cells? Its policy controller on every cell in
cells/ and every registered robot, against the planner results committed in
docs/process-simulation/<cell>/results.json (the planner does not depend on the policy).

    .venv/bin/python benchmarks/process_bar.py --run RUN [--out /tmp/bar]

A cell × robot meets the bar where the planner completes it and the policy completes it too,
collision-free, within 1.25× the planner's cycle time, with a policy share of at least 0.8.
Prints one line per cell × robot and the count; the simulate outputs stay in --out.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CELLS = ["pick_and_place", "machine_tending", "shelf_bins", "seam"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="run folder (or a .pt checkpoint) of the policy")
    parser.add_argument("--out", default="/tmp/process-bar", help="folder for the simulate outputs")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from tscli.simulate.report import against_planner

    flag = "--checkpoint" if args.run.endswith(".pt") else "--run"
    met = total = 0
    for cell in CELLS:
        out = Path(args.out) / cell
        done = subprocess.run([str(ROOT / ".venv" / "bin" / "taskspace"), "simulate", f"cells/{cell}.toml", "--robot",
                               "all", "--controller", "policy", flag, args.run, "-o", str(out), "--force", "--no-report"],
                              cwd=ROOT, capture_output=True, text=True)
        if done.returncode != 0:
            last = done.stderr.strip().splitlines()
            sys.exit(f"simulate cells/{cell}.toml failed: {last[-1] if last else done.returncode}")
        mine = json.loads((out / "results.json").read_text())["robots"]
        planned = json.loads((ROOT / "docs" / "process-simulation" / cell / "results.json").read_text())["robots"]
        for rid, r in planned.items():
            planner, policy = r["controllers"]["planner"], mine[rid]["controllers"]["policy"]
            if not planner["completed"]:
                continue
            total += 1
            _, fast, share = against_planner(policy, planner)
            ok = fast and share
            met += ok
            ratio = policy["cycle_time_s"] / planner["cycle_time_s"] if planner["cycle_time_s"] else float("nan")
            print(f"{cell:15} {rid:14} {'meets' if ok else 'misses'}  completed={policy['completed']!s:5} "
                  f"cycle/planner={ratio:4.2f}  share={policy['policy_share']:.2f}  collisions={policy['collisions']}")
    print(f"{args.run}: {met}/{total} cell × robot processes meet the bar")


if __name__ == "__main__":
    main()
