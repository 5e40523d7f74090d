"""Run `taskspace simulate` on every example cell in cells/ and write the robot-fit tables into
docs/process-simulation.md (between the GENERATED markers), every number read from the results.

    .venv/bin/python docs/process-simulation/build.py            # all cells (minutes on 2 cores)
    .venv/bin/python docs/process-simulation/build.py --tables   # only re-read the results.json files

Each cell's output goes to docs/process-simulation/<cell>/ (results.json, report.md, figures/);
the per-step CSVs are left out of the repository (rerun the command to get them).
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
BEGIN, END = "<!-- GENERATED: robot-fit tables -->", "<!-- END GENERATED -->"


def run(cell: str) -> None:
    out = HERE / cell
    command = [str(ROOT / ".venv" / "bin" / "taskspace"), "simulate", f"cells/{cell}.toml", "--robot", "all",
               "-o", str(out.relative_to(ROOT)), "--force"]
    subprocess.run(command, cwd=ROOT, check=True)
    for csv in out.glob("*.csv"):
        csv.unlink()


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
    text = DOC.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    DOC.write_text(head + BEGIN + "\n\n" + "\n".join(table(c) for c in CELLS) + "\n" + END + tail)


if __name__ == "__main__":
    main()
