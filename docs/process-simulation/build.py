"""Run `taskspace simulate` on every example cell in cells/ and write the robot-fit tables and the
policy-vs-planner summary into docs/process-simulation.md (between the GENERATED markers), every
number read from the results.

    .venv/bin/python docs/process-simulation/build.py            # all cells (minutes on 2 cores)
    .venv/bin/python docs/process-simulation/build.py --tables   # only re-read the results.json files
    .venv/bin/python docs/process-simulation/build.py --programs # only the robot programs' examples

Each cell's output goes to docs/process-simulation/<cell>/ (results.json, report.md, figures/),
with the shipped policy; the policy controller of each policy in OTHERS to
docs/process-simulation/<cell>-<label>/ (results.json). The per-step CSVs and JointTrajectory
JSONs and the robot programs are left out of the repository, and no replay.html is written (rerun the command to get them).

Zones: `pick_and_place` with a via point over the divider (between `lift` and `above_place`),
written to a temporary folder as a copy of the cell, run without zones
(docs/process-simulation/pick_and_place-via/) and with `zone_m = ZONE_M` on every target but the
first (pick_and_place-zones/): only the via can blend, the others are exact stops by rule (a
dwell or a linear neighbour), which results.json says per segment.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DOC = ROOT / "docs" / "process-simulation.md"
CELLS = ["pick_and_place", "machine_tending", "shelf_bins", "seam"]
SHIPPED = ("shipped", "tscli/data/policy", "")
OTHERS = [("process", "docs/results/process"), ("best", "docs/results/best"), ("cells", "docs/results/cells")]
"""(label, run folder) of the policies compared with the shipped one."""
BUILT_IN = ("lrmate200id4s", "crx10ia", "gofa5")
BEGIN, END = "<!-- GENERATED: robot-fit tables -->", "<!-- END GENERATED -->"
PROGRAMS_BEGIN, PROGRAMS_END = "<!-- GENERATED: robot programs -->", "<!-- END GENERATED PROGRAMS -->"
PROGRAM_CELL, PROGRAM_ROBOTS = "seam", ("crx10ia", "gofa5", "ur5e")
"""The cell and robots (one per vendor) of the example programs; joint_path's programs are shown."""
ZONE_M = 0.05
VIA = ('[[targets]]\nname = "over_divider"\nposition_m = [0.40, 0.0, 0.50]\nquat_xyzw = [1.0, 0.0, 0.0, 0.0]\n\n')
"""The via point the zone comparison adds to pick_and_place, before `above_place`."""
CONTROLLERS = ("policy", "joint_path", "planner")


def run(cell: str, *extra: str, folder: str | None = None, path: Path | None = None) -> None:
    out = HERE / (folder or cell)
    source = str(path) if path is not None else f"cells/{cell}.toml"
    command = [str(ROOT / ".venv" / "bin" / "taskspace"), "simulate", source, "--robot", "all",
               "-o", str(out.relative_to(ROOT)), "--force", "--no-replay", *extra]
    subprocess.run(command, cwd=ROOT, check=True)
    for written in [*out.glob("*.csv"), *out.glob("*-*.json"), *out.glob("*.ls"), *out.glob("*.mod"),
                    *out.glob("*.script")]:  # the CSVs, JointTrajectory JSONs and robot programs
        written.unlink()


def zone_cells(folder: Path) -> tuple[Path, Path]:
    """pick_and_place with the via point (VIA), without and with zones (ZONE_M on every target but
    the first), written into folder."""
    text = (ROOT / "cells" / "pick_and_place.toml").read_text()
    at = text.index('[[targets]]\nname = "above_place"')
    via = text[:at] + VIA + text[at:]
    zoned = re.sub(r'(\[\[targets\]\]\nname = "(?!above_pick")[^"]+"\n)', rf"\1zone_m = {ZONE_M}\n", via)
    paths = folder / "pick_and_place_via.toml", folder / "pick_and_place_zones.toml"
    paths[0].write_text(via.replace('name = "pick_and_place"', 'name = "pick_and_place_via"', 1))
    paths[1].write_text(zoned.replace('name = "pick_and_place"', 'name = "pick_and_place_zones"', 1))
    return paths


def cycle_times(cell: str) -> str:
    """Per robot and controller: the velocity-only and the retimed cycle time and their ratio, and
    the policy's cycle time against the planner's with either timing."""
    from tscli.simulate.report import markdown_table

    doc = json.loads((HERE / cell / "results.json").read_text())
    rows = []
    for rid, r in doc["robots"].items():
        row = [rid]
        for name in CONTROLLERS:
            e = r["controllers"][name]
            row += [f"{e['cycle_time_velocity_s']:.2f} s", f"{e['cycle_time_s']:.2f} s",
                    f"{e['cycle_time_s'] / e['cycle_time_velocity_s']:.2f}×"]
        policy, planner = r["controllers"]["policy"], r["controllers"]["planner"]
        row += [f"{policy['cycle_time_velocity_s'] / planner['cycle_time_velocity_s']:.2f}×",
                f"{policy['cycle_time_s'] / planner['cycle_time_s']:.2f}×"]
        rows.append(row)
    header = ["robot"] + [f"{name}: {what}" for name in CONTROLLERS for what in ("velocity-only", "retimed", "ratio")]
    header += ["policy / planner, velocity-only", "policy / planner, retimed"]
    return f"#### {cell}: cycle time, velocity-only and retimed\n\n" + markdown_table(header, rows) + "\n"


def zones_table() -> str:
    """pick_and_place with the via point, without and with zones: cycle times per robot and controller."""
    from tscli.simulate.report import markdown_table

    exact = json.loads((HERE / "pick_and_place-via" / "results.json").read_text())["robots"]
    zoned = json.loads((HERE / "pick_and_place-zones" / "results.json").read_text())["robots"]
    rows = []
    for rid in exact:
        for name in CONTROLLERS:
            e, z = exact[rid]["controllers"][name], zoned[rid]["controllers"][name]
            applied = [s for s in z["segments"] if s["zone"] and s["zone"]["applied"]]
            passes = ", ".join(f"{s['target']} at {s['zone']['pass_distance_m'] * 1000:.1f} mm" for s in applied)
            others = sorted({s["zone"]["reason"] for s in z["segments"] if s["zone"] and not s["zone"]["applied"]})
            rows.append([rid, name, f"{e['targets_reached']}/{e['targets']}", f"{e['cycle_time_s']:.2f} s",
                         f"{z['targets_reached']}/{z['targets']}", f"{z['cycle_time_s']:.2f} s",
                         f"{z['cycle_time_s'] / e['cycle_time_s']:.3f}×", str(z["zones_applied"]), passes or "–",
                         ", ".join(others)])
    header = ["robot", "controller", "exact: reached", "exact: cycle", f"zones {ZONE_M} m: reached", "zones: cycle",
              "zones / exact", "zones applied", "passed at", "exact stops by rule or fallback"]
    return ("### pick_and_place with zones\n\n"
            f"`cells/pick_and_place.toml` with a via point `over_divider` at [0.40, 0.0, 0.50] before `above_place`, "
            f"without zones and with `zone_m = {ZONE_M}` on every target but the first "
            "(`docs/process-simulation/build.py` writes both copies).\n\n" + markdown_table(header, rows) + "\n")


def policies(cell: str) -> list[tuple[str, dict]]:
    """(label, robots of results.json) of the shipped policy and each of OTHERS, for one cell."""
    out = [(SHIPPED[0], json.loads((HERE / cell / "results.json").read_text())["robots"])]
    for label, _ in OTHERS:
        out.append((label, json.loads((HERE / f"{cell}-{label}" / "results.json").read_text())["robots"]))
    return out


def comparison(cell: str) -> str:
    """Every policy's controller against the planner, per robot."""
    from tscli.simulate.report import markdown_table

    runs = policies(cell)
    rows = []
    for rid, r in runs[0][1].items():
        planner = r["controllers"]["planner"]
        row = [rid, f"{planner['targets_reached']}/{planner['targets']}", f"{planner['cycle_time_s']:.2f} s"]
        for _, robots in runs:
            e = robots[rid]["controllers"]["policy"]
            ratio = e["cycle_time_s"] / planner["cycle_time_s"] if planner["cycle_time_s"] else float("nan")
            row += [f"{e['targets_reached']}/{e['targets']}" + (" ✓" if e["completed"] else ""), f"{ratio:.2f}×",
                    f"{e['policy_share']:.2f}", str(e["collisions"])]
        rows.append(row)
    header = ["robot", "planner reached", "planner cycle"]
    for label, _ in runs:
        header += [f"{label}: reached", "cycle / planner", "policy share", "collisions"]
    return f"#### {cell}: policy controllers\n\n" + markdown_table(header, rows) + "\n"


def summary() -> str:
    """Per policy, over every cell × robot where the planner completes: how many meet each part of
    the bar, and all of it."""
    from tscli.simulate.report import CYCLE_RATIO, MIN_POLICY_SHARE, against_planner, markdown_table

    counts: dict[str, list[int]] = {}
    processes = 0
    for cell in CELLS:
        runs = policies(cell)
        for rid, r in runs[0][1].items():
            planner = r["controllers"]["planner"]
            if not planner["completed"]:
                continue
            processes += 1
            for label, robots in runs:
                done, fast, share = against_planner(robots[rid]["controllers"]["policy"], planner)
                c = counts.setdefault(label, [0, 0, 0, 0, 0])
                c[0] += done
                c[1] += fast
                c[2] += share
                c[3] += fast and share
                c[4] += fast and share and rid in BUILT_IN
    built_in = sum(1 for cell in CELLS for rid, r in policies(cell)[0][1].items()
                   if rid in BUILT_IN and r["controllers"]["planner"]["completed"])
    names = {SHIPPED[0]: f"shipped (`{SHIPPED[1]}`)", **{label: f"{label} (`{path}`)" for label, path in OTHERS}}
    rows = [[names[label], *map(str, c[:4]), f"{c[4]} of {built_in}"] for label, c in counts.items()]
    header = ["policy", "completes, collision-free", f"and cycle time ≤ {CYCLE_RATIO}× the planner's",
              f"policy share ≥ {MIN_POLICY_SHARE}", "all three", "all three, built-in robots"]
    return (f"Of the {processes} cell × robot processes the planner completes:\n\n"
            + markdown_table(header, rows) + "\n")


def table(cell: str) -> str:
    from tscli.simulate.report import fit_header, markdown_table, ranked_rows

    doc = json.loads((HERE / cell / "results.json").read_text())
    rows = ranked_rows(doc)
    lines = [f"### {cell}", "", f"`taskspace simulate cells/{cell}.toml --robot all` "
             f"([report]({'process-simulation'}/{cell}/report.md))", "", markdown_table(fit_header(doc), rows), ""]
    return "\n".join(lines)


def programs() -> str:
    """Simulate PROGRAM_CELL with joint_path on PROGRAM_ROBOTS (this checkout's code) and return
    the three programs it writes, as markdown, with the command."""
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        args = ["simulate", f"cells/{PROGRAM_CELL}.toml", "--robot", ",".join(PROGRAM_ROBOTS), "--controller",
                "joint_path", "--no-report", "--no-replay"]
        subprocess.run([sys.executable, "-m", "tscli", *args, "-o", str(out)], cwd=ROOT, check=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
        doc = json.loads((out / "results.json").read_text())
        parts = [f"`taskspace {' '.join(args)} -o OUT` writes, among its other files:", ""]
        for rid in PROGRAM_ROBOTS:
            entry = doc["robots"][rid]["controllers"]["joint_path"]["program"]
            parts += [f"`OUT/{entry['file']}` ({entry['points']} points, deviation {entry['max_deviation_mm']:.4f} mm, "
                      f"re-check: {entry['collisions']} colliding edges, clearance "
                      f"{entry['min_clearance_m'] * 1000:.0f} mm):", "", "```", (out / entry["file"]).read_text().rstrip(),
                      "```", ""]
    return "\n".join(parts)


def main() -> None:
    sys.path.insert(0, str(ROOT))
    if "--programs" in sys.argv:
        text = DOC.read_text()
        head, rest = text.split(PROGRAMS_BEGIN, 1)
        _, tail = rest.split(PROGRAMS_END, 1)
        DOC.write_text(head + PROGRAMS_BEGIN + "\n\n" + programs() + "\n" + PROGRAMS_END + tail)
        return
    if "--tables" not in sys.argv:
        for cell in CELLS:
            run(cell)
            for label, path in OTHERS:
                run(cell, "--controller", "policy", "--run", path, "--no-report", folder=f"{cell}-{label}")
        with tempfile.TemporaryDirectory() as tmp:
            via, zoned = zone_cells(Path(tmp))
            run("pick_and_place", "--no-report", folder="pick_and_place-via", path=via)
            run("pick_and_place", "--no-report", folder="pick_and_place-zones", path=zoned)
    text = DOC.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    body = "\n".join(table(c) + "\n" + cycle_times(c) + "\n" + comparison(c) for c in CELLS)
    body += "\n" + zones_table()
    body += "\n### Summary: policy against planner\n\n" + summary()
    DOC.write_text(head + BEGIN + "\n\n" + body + "\n" + END + tail)


if __name__ == "__main__":
    main()
