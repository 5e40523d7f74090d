"""Does a policy meet issue 17's bar on the example cells? Its policy controller on every cell in
cells/ and every registered robot, against the planner results committed in
docs/process-simulation/<cell>/results.json (the planner does not depend on the policy).

    .venv/bin/python benchmarks/process_bar.py --run RUN [--out /tmp/bar]
    .venv/bin/python benchmarks/process_bar.py --run RUN --shift=-0.03,0.04

A cell × robot meets the bar where the planner completes it and the policy completes it too,
collision-free, within 1.25× the planner's cycle time, with a policy share of at least 0.8.
Prints one line per cell × robot and the count; the simulate outputs stay in --out.

`--shift DX,DY` moves every robot's base by that many metres in the cell (cells that list no
robots get all registered robots there): layouts the policy was not chosen on. The planner then
runs on them too (a few minutes), instead of the committed results.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CELLS = ["pick_and_place", "machine_tending", "shelf_bins", "seam"]


def shifted_cell(cell: str, dx: float, dy: float, robots: list[str], folder: Path) -> Path:
    """A copy of cells/<cell>.toml in folder with every robot base moved by (dx, dy)."""
    text = (ROOT / "cells" / f"{cell}.toml").read_text()
    if "[[robots]]" in text:
        def move(m: re.Match) -> str:
            x, y, z = (float(v) for v in m.group(1).split(","))
            return f"base_position_m = [{x + dx:.4f}, {y + dy:.4f}, {z:.4f}]"
        text = re.sub(r"base_position_m = \[([^\]]*)\]", move, text)
    else:
        text += "".join(f'\n[[robots]]\nid = "{r}"\nbase_position_m = [{dx:.4f}, {dy:.4f}, 0.0]\n' for r in robots)
    # the copy lives elsewhere: its file references (scene, mesh obstacles, mesh tool) become absolute
    text = re.sub(r'\b(scene|file|mesh) = "(?!/)', lambda m: f'{m.group(1)} = "{ROOT / "cells"}/', text)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{cell}.toml"
    path.write_text(text)
    return path


def simulate(cell_file: Path, controller: str, out: Path, *extra: str) -> dict:
    done = subprocess.run([str(ROOT / ".venv" / "bin" / "taskspace"), "simulate", str(cell_file), "--robot", "all",
                           "--controller", controller, *extra, "-o", str(out), "--force", "--no-report"],
                          cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        last = done.stderr.strip().splitlines()
        sys.exit(f"simulate {cell_file} failed: {last[-1] if last else done.returncode}")
    return json.loads((out / "results.json").read_text())["robots"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="run folder (or a .pt checkpoint) of the policy")
    parser.add_argument("--out", default="/tmp/process-bar", help="folder for the simulate outputs")
    parser.add_argument("--shift", help="DX,DY: move every robot base by this (m) and run the planner too")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from tscli.robots.registry import discover
    from tscli.simulate.report import against_planner

    shift = None
    if args.shift:
        try:
            shift = tuple(float(v) for v in args.shift.split(","))
        except ValueError:
            shift = ()
        if len(shift) != 2:
            sys.exit(f"--shift {args.shift!r}: expected DX,DY in metres, e.g. --shift=-0.03,0.04")
    flag = "--checkpoint" if args.run.endswith(".pt") else "--run"
    robots = list(discover().packs)
    met = total = 0
    for cell in CELLS:
        out = Path(args.out) / cell
        cell_file = ROOT / "cells" / f"{cell}.toml"
        if shift:
            cell_file = shifted_cell(cell, *shift, robots, Path(args.out) / "cells")
            planned = simulate(cell_file, "planner", Path(args.out) / f"{cell}-planner")
        else:
            planned = json.loads((ROOT / "docs" / "process-simulation" / cell / "results.json").read_text())["robots"]
        mine = simulate(cell_file, "policy", out, flag, args.run)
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
    where = f" (robots shifted by {shift[0]:+.3f}, {shift[1]:+.3f} m)" if shift else ""
    print(f"{args.run}: {met}/{total} cell × robot processes meet the bar{where}")


if __name__ == "__main__":
    main()
