"""OUT/report.md of `taskspace simulate`: the robot-fit table, per-segment tables, a cycle-time bar
chart, the clearance along each path, and snapshots of each robot in the cell.

    write_report(result, folder, doc, gif=False)   # folder/report.md and folder/figures/
    ranked_rows(doc)                               # the robot-fit table's rows (also printed by the CLI)
    against_planner(policy_entry, planner_entry)   # the policy controller's result next to the planner's
"""

from __future__ import annotations

import math
from pathlib import Path

from tscli.simulate.runner import SimulationResult

FIGURES = "figures"


def _num(value, fmt: str, unit: str = "") -> str:
    return "–" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:{fmt}}{unit}"


CYCLE_RATIO = 1.25
"""The policy's cycle time may be at most this × the planner's for a process to meet the bar."""
MIN_POLICY_SHARE = 0.8
"""The share of steps the policy itself must command for a process to meet the bar."""


def against_planner(policy: dict, planner: dict, ratio: float = CYCLE_RATIO,
                    share: float = MIN_POLICY_SHARE) -> tuple[bool, bool, bool]:
    """A policy controller's results.json entry next to the planner's of the same process:
    (completed collision-free, that and a cycle time ≤ `ratio` × the planner's, policy share ≥ `share`)."""
    done = bool(policy["completed"]) and policy["collisions"] == 0
    fast = done and policy["cycle_time_s"] <= ratio * planner["cycle_time_s"]
    return done, fast, policy["policy_share"] >= share


def ranked(doc: dict) -> list[tuple[str, str, dict]]:
    """(controller, robot, entry) ranked per controller: most targets reached, then the shortest
    cycle time."""
    rows = []
    names = []
    for robot in doc["robots"].values():
        names += [n for n in robot["controllers"] if n not in names]
    for name in names:
        entries = [(rid, r["controllers"][name]) for rid, r in doc["robots"].items() if name in r["controllers"]]
        entries.sort(key=lambda e: (-e[1]["targets_reached"], e[1]["cycle_time_s"]))
        rows += [(name, rid, entry) for rid, entry in entries]
    return rows


def retimed(doc: dict) -> bool:
    """Whether any controller entry of the document was retimed (it then has a velocity-only figure)."""
    return any(e.get("timing", "velocity") != "velocity" for r in doc["robots"].values()
               for e in r["controllers"].values())


def fit_header(doc: dict) -> list[str]:
    """The robot-fit table's columns (`velocity-only` only for a retimed document)."""
    return [c for c in FIT_HEADER if c != "velocity-only" or retimed(doc)]


def ranked_rows(doc: dict) -> list[list[str]]:
    """The robot-fit table as text cells (`fit_header`): controller, robot, reached, cycle time,
    the velocity-only cycle time beside a retimed one, path length, min clearance, collisions,
    policy share, wall time."""
    out = []
    beside = retimed(doc)
    for name, rid, e in ranked(doc):
        share = e.get("policy_share")
        velocity_only = [_num(e.get("cycle_time_velocity_s"), ".2f", " s")] if beside else []
        out.append([name, rid, f"{e['targets_reached']}/{e['targets']}" + (" ✓" if e["completed"] else ""),
                    _num(e["cycle_time_s"], ".2f", " s"), *velocity_only, _num(e["path_length_m"], ".2f", " m"),
                    _num(e["min_clearance_m"], ".3f", " m"), str(e["collisions"]),
                    _num(share, ".2f") if name == "policy" else "–", _num(e["wall_time_s"], ".2f", " s")])
    return out


FIT_HEADER = ["controller", "robot", "reached", "cycle time", "velocity-only", "path", "min clearance", "collisions",
              "policy share", "wall"]


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def zone_text(zone: dict | None) -> str:
    """A segment's zone cell: "" (exact stop asked for), "0.05 m: passed at 2.1 mm", "0.05 m: exact (dwell)"."""
    if not zone:
        return ""
    if zone["applied"]:
        return f"{zone['zone_m']:g} m: passed at {zone['pass_distance_m'] * 1000:.1f} mm"
    return f"{zone['zone_m']:g} m: exact ({zone['reason']})"


def speed_text(s: dict) -> str:
    """A segment's TCP speed cell: "max / mean" in mm/s, with the requested speed of a linear move."""
    if s.get("tcp_speed_max_mm_s") is None:
        return "–"
    text = f"{s['tcp_speed_max_mm_s']:.0f} / {s['tcp_speed_mean_mm_s']:.0f}"
    if s.get("speed_mm_s") is not None:
        text += f" (asked {s['speed_mm_s']:g}{', held' if s['speed_held'] else ', not held'})"
    return text


def segment_rows(entry: dict) -> list[list[str]]:
    return [[s["target"], "yes" if s["reached"] else "no", s["reason"] or "", _num(s["position_error_m"] * 1000, ".2f"),
             _num(s["angle_error_deg"], ".2f"), str(s["steps"]), _num(s["time_s"], ".2f"),
             _num(s.get("time_velocity_s"), ".2f"),
             _num(s["path_length_m"], ".3f"), _num(s["min_clearance_m"], ".3f"), _num(s["fraction"], ".2f"),
             zone_text(s.get("zone")), speed_text(s)]
            for s in entry["segments"]]


SEGMENT_HEADER = ["target", "reached", "reason", "pos. error (mm)", "angle error (°)", "steps", "time (s)",
                  "velocity-only (s)", "path (m)", "min clearance (m)", "fraction", "zone", "TCP speed max / mean (mm/s)"]


def cycle_time_chart(doc: dict, path: Path) -> None:
    """A grouped bar chart: cycle time per robot and controller (hatched: not completed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = list(doc["robots"])
    names = []
    for r in doc["robots"].values():
        names += [n for n in r["controllers"] if n not in names]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(robots) + 1), 3.2))
    width = 0.8 / max(1, len(names))
    for k, name in enumerate(names):
        for i, rid in enumerate(robots):
            e = doc["robots"][rid]["controllers"].get(name)
            if e is None:
                continue
            ax.bar(i + k * width, e["cycle_time_s"], width, color=f"C{k}", label=name if i == 0 else None,
                   hatch=None if e["completed"] else "//", edgecolor="black", linewidth=0.5)
    ax.set_xticks([i + width * (len(names) - 1) / 2 for i in range(len(robots))], robots)
    ax.set_ylabel("cycle time (s)")
    ax.set_title("cycle time (hatched: process not completed)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def clearance_chart(result: SimulationResult, rid: str, path: Path) -> None:
    """Clearance to the cell's obstacles along each controller's path of one robot, against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6.0, 2.6))
    for k, (name, c) in enumerate(result.robots[rid].controllers.items()):
        clear = np.where(np.isfinite(c.clearance), c.clearance, np.nan)
        ax.plot(c.times[:clear.size], clear, label=name, color=f"C{k}", linewidth=1)
    ax.axhline(0.0, color="red", linewidth=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("clearance (m)")
    ax.set_title(f"{rid}: clearance to the cell along the path", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(result: SimulationResult, folder: Path, doc: dict, gif: bool = False) -> Path:
    """folder/report.md with its figures in folder/figures/."""
    folder = Path(folder)
    figures = folder / FIGURES
    figures.mkdir(exist_ok=True)
    cell = doc["cell"]
    lines = [f"# Process simulation: {cell['name']}", "",
             f"Process file: `{cell['source']}`; {len(cell['targets'])} targets, {len(cell['obstacles'])} obstacles. "
             "Robots ranked per controller by targets reached, then cycle time: the path retimed under the joint "
             "velocity and acceleration limits, every target an exact stop but those blended by a zone, plus the dwells "
             "(`velocity-only`: each edge at the joint velocity limits, no acceleration, every target an exact stop, "
             "the older figure; with `--timing velocity` the cycle time is that one). A target counts as reached only "
             "with zero colliding steps; a blended one when its TCP passed within the zone.",
             ""]
    if (folder / "replay.html").is_file():
        lines += ["Interactive 3-D replay of every robot and controller (open in a browser, no network needed): "
                  "[replay.html](replay.html).", ""]
    lines += ["## Robot fit", "", markdown_table(fit_header(doc), ranked_rows(doc)), ""]
    cycle_time_chart(doc, figures / "cycle_time.png")
    lines += [f"![cycle time]({FIGURES}/cycle_time.png)", ""]
    try:
        from tscli.pybullet.cell_snapshots import snapshot_robot
    except ImportError:
        snapshot_robot = None
    for rid, robot in doc["robots"].items():
        lines += [f"## {rid}", ""]
        if snapshot_robot is not None:
            for name in snapshot_robot(result, rid, figures, gif=gif):
                lines += [f"![{rid}]({FIGURES}/{name})", ""]
        clearance_chart(result, rid, figures / f"{rid}-clearance.png")
        lines += [f"![clearance]({FIGURES}/{rid}-clearance.png)", ""]
        for name, entry in robot["controllers"].items():
            lines += [f"### {rid} / {name}", "", markdown_table(SEGMENT_HEADER, segment_rows(entry)), "",
                      f"Trajectory: `{entry['trajectory_csv']}`"
                      + (f", `{entry['trajectory_json']}`" if entry.get("trajectory_json") else ""), ""]
    path = folder / "report.md"
    path.write_text("\n".join(lines))
    return path
