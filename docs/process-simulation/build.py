"""Run `taskspace simulate` on every example cell in cells/ and write the robot-fit tables into
docs/process-simulation.md (between the GENERATED markers), every number read from the results.

    .venv/bin/python docs/process-simulation/build.py            # all cells (minutes on 2 cores)
    .venv/bin/python docs/process-simulation/build.py --tables   # only re-read the results.json files

Each cell's output goes to docs/process-simulation/<cell>/ (results.json, report.md, figures/),
with the shipped policy; the policy controller of the cell-trained policy (docs/results/cells)
to docs/process-simulation/<cell>-cells/ (results.json). The per-step CSVs are left out of the
repository (rerun the command to get them).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DOC = ROOT / "docs" / "process-simulation.md"
CELLS = ["pick_and_place", "machine_tending", "shelf_bins", "seam"]
CELL_POLICY = "docs/results/cells"
BEGIN, END = "<!-- GENERATED: robot-fit tables -->", "<!-- END GENERATED -->"


def run(cell: str, *extra: str, folder: str | None = None) -> None:
    out = HERE / (folder or cell)
    command = [str(ROOT / ".venv" / "bin" / "taskspace"), "simulate", f"cells/{cell}.toml", "--robot", "all",
               "-o", str(out.relative_to(ROOT)), "--force", *extra]
    subprocess.run(command, cwd=ROOT, check=True)
    for csv in out.glob("*.csv"):
        csv.unlink()


def comparison(cell: str) -> str:
    """Shipped policy vs the cell-trained one, against the planner, per robot."""
    shipped = json.loads((HERE / cell / "results.json").read_text())["robots"]
    trained = json.loads((HERE / f"{cell}-cells" / "results.json").read_text())["robots"]
    rows = []
    for rid, r in shipped.items():
        planner, a, b = r["controllers"]["planner"], r["controllers"]["policy"], trained[rid]["controllers"]["policy"]

        def cell_text(e):
            ratio = e["cycle_time_s"] / planner["cycle_time_s"] if planner["cycle_time_s"] else float("nan")
            return (f"{e['targets_reached']}/{e['targets']}" + (" ✓" if e["completed"] else ""),
                    f"{ratio:.2f}×", f"{e['policy_share']:.2f}", str(e["collisions"]))

        rows.append([rid, f"{planner['targets_reached']}/{planner['targets']}", f"{planner['cycle_time_s']:.2f} s",
                     *cell_text(a), *cell_text(b)])
    from tscli.simulate.report import markdown_table

    header = ["robot", "planner reached", "planner cycle", "shipped: reached", "cycle / planner", "policy share",
              "collisions", "cell-trained: reached", "cycle / planner", "policy share", "collisions"]
    return f"#### {cell}: policy controllers\n\n" + markdown_table(header, rows) + "\n"


def table(cell: str) -> str:
    sys.path.insert(0, str(ROOT))
    from tscli.simulate.report import FIT_HEADER, markdown_table, ranked_rows

    doc = json.loads((HERE / cell / "results.json").read_text())
    rows = ranked_rows(doc)
    lines = [f"### {cell}", "", f"`taskspace simulate cells/{cell}.toml --robot all` "
             f"([report]({'process-simulation'}/{cell}/report.md))", "", markdown_table(FIT_HEADER, rows), ""]
    return "\n".join(lines)


def main() -> None:
    if "--tables" not in sys.argv:
        for cell in CELLS:
            run(cell)
            run(cell, "--controller", "policy", "--run", CELL_POLICY, "--no-report", folder=f"{cell}-cells")
    text = DOC.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    body = "\n".join(table(c) + "\n" + comparison(c) for c in CELLS)
    DOC.write_text(head + BEGIN + "\n\n" + body + "\n" + END + tail)


if __name__ == "__main__":
    main()
