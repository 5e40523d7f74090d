"""Plain-data views of a pack, for `taskspace robots --json` and the tables built from it."""

from __future__ import annotations

import math
from typing import Any

from tscli.robots.pack import FclCheck, RobotPack


def pack_summary(pack: RobotPack) -> dict[str, Any]:
    """The JSON-ready description of a pack (the fields `taskspace robots --json` promises)."""
    return {
        "id": pack.id,
        "vendor": pack.vendor,
        "j23_factor": pack.j23_factor,
        "model": pack.model,
        "dof": pack.dof,
        "urdf": str(pack.urdf),
        "root": str(pack.root),
        "base_link": pack.base_link,
        "flange_link": pack.flange_link,
        "tool_link": pack.tool_link,
        "joint_names": list(pack.joint_names),
        "lower": list(pack.lower),
        "upper": list(pack.upper),
        "velocity": list(pack.velocity),
        "acceleration": list(pack.acceleration) if pack.acceleration is not None else None,
        "jerk": list(pack.jerk) if pack.jerk is not None else None,
        "limits_source": pack.limits_source,
        "home": list(pack.home),
        "reach_m": pack.datasheet.reach_m,
        "reach_measured_m": pack.datasheet.reach_measured_m,
        "payload_kg": pack.datasheet.payload_kg,
        "repeatability_mm": pack.datasheet.repeatability_mm,
        "source": pack.source,
    }


def joint_rows(pack: RobotPack) -> tuple[list[str], list[list[str]]]:
    """The joints table of `robots show` / `add-robot`: header and one row per joint, in degrees
    (acceleration and jerk columns only where the pack has them)."""
    header = ["joint", "lower (deg)", "upper (deg)", "velocity (deg/s)"]
    header += ["acceleration (deg/s²)"] if pack.acceleration is not None else []
    header += ["jerk (deg/s³)"] if pack.jerk is not None else []
    rows = []
    for i, name in enumerate(pack.joint_names):
        row = [name, f"{math.degrees(pack.lower[i]):.1f}", f"{math.degrees(pack.upper[i]):.1f}",
               f"{math.degrees(pack.velocity[i]):.0f}"]
        row += [f"{math.degrees(pack.acceleration[i]):.0f}"] if pack.acceleration is not None else []
        row += [f"{math.degrees(pack.jerk[i]):.0f}"] if pack.jerk is not None else []
        rows.append(row + [f"{math.degrees(pack.home[i]):.1f}"])
    return header + ["home (deg)"], rows


def limits_line(pack: RobotPack) -> str:
    """Where the pack's acceleration (and jerk) limits come from, one line."""
    if pack.acceleration is None:
        return ("acceleration limits: none in this pack (simulate's default timing estimates them: see "
                "docs/process-simulation.md, Timing)")
    what = "acceleration and jerk" if pack.jerk is not None else "acceleration (no jerk)"
    return f"{what} limits: {pack.limits_source}"


def pack_details(pack: RobotPack) -> dict[str, Any]:
    """Summary plus collision model, the URDF root's frame, allowed pairs and the recorded
    capsule-vs-FCL check (`taskspace robots show ID --json`; `fcl_check` is null when the pack
    has none)."""
    out = pack_summary(pack)
    out["collision"] = [
        {
            "link": link.link,
            "mesh": str(link.mesh),
            "capsules": [{"p0": list(c.p0), "p1": list(c.p1), "radius": c.radius} for c in link.capsules],
        }
        for link in pack.links
    ]
    out["root_link"] = pack.root_frame
    out["root_to_base_xyz_m"] = list(pack.root_to_base_xyz_m)
    out["root_to_base_quat_xyzw"] = list(pack.root_to_base_quat_xyzw)
    out["allowed_pairs"] = sorted(list(p) for p in pack.allowed_pairs)
    out["checked_pairs"] = [list(p) for p in pack.checked_pairs()]
    out["exact_pairs"] = sorted(list(p) for p in pack.exact_pairs)
    check = pack.fcl_check
    out["fcl_check"] = None if check is None else {
        "samples": check.samples,
        "seed": check.seed,
        "obstacles": check.obstacles,
        "bloat_mm": dict(check.bloat_mm),
        **{category: {**vars(getattr(check, category)), "false_alarm_rate": check.false_alarm_rate(category)}
           for category in check.categories()},
    }
    return out


FALSE_ALARM_LIMIT = 0.05
"""`add-robot` and `robots show` warn when the capsules' false-alarm rate of a category is above this."""


LABELS = {"self_collision": "self-collision", "floor_violation": "floor", "obstacle_collision": "obstacles"}


def check_lines(check: FclCheck, exact_pairs=()) -> list[tuple[str, bool]]:
    """The capsule-vs-FCL figures of a `FclCheck` (and, where recorded, the two-level verdict's
    and the capsules' bloat per link) as text lines, each with a warning flag (a missed
    collision, or a false-alarm rate of the verdicts users read above FALSE_ALARM_LIMIT, with
    what to do). `exact_pairs`: the pack's pairs the capsule check skips (their collisions are
    the capsules' expected misses when the two-level verdict misses none)."""
    obstacles = f", 3 to {check.obstacles} random obstacles" if check.obstacles else ""
    lines = [(f"collision check vs FCL on the meshes, {check.samples} random configurations (no tool, floor z = 0"
              f"{obstacles}):", False)]
    for category in check.categories():
        label = LABELS[category]
        c = getattr(check, category)
        rate = check.false_alarm_rate(category)
        free = check.samples - c.fcl
        line = (f"  {label}: FCL {100 * c.fcl / check.samples:.1f} %, capsules {100 * c.capsules / check.samples:.1f} "
                f"% (missed {c.missed}, false alarms {c.false_alarms} = {100 * rate:.1f} % of the configurations FCL "
                f"finds free)")
        if c.exact_missed is not None:
            exact_rate = c.exact_false_alarms / free if free else 0.0
            line += (f"; two-level verdict: missed {c.exact_missed}, false alarms {c.exact_false_alarms} = "
                     f"{100 * exact_rate:.1f} %")
        lines.append((line, False))
        skipped = category == "self_collision" and exact_pairs and c.missed and c.exact_missed == 0
        if skipped:
            pairs = ", ".join(f"{a}-{b}" for a, b in sorted(exact_pairs))
            lines.append((f"{label}: the capsule check skips the exact pairs ({pairs}), so its {c.missed} misses are "
                          f"theirs; the two-level verdict decides them on the meshes", False))
        elif c.missed or c.exact_missed:
            lines.append((f"{label}: {'the capsules' if c.missed else 'the two-level verdict'} missed "
                          f"{c.missed or c.exact_missed} collisions that FCL found on the meshes; the capsules must "
                          f"enclose the meshes: please report this", True))
        if rate > FALSE_ALARM_LIMIT:
            meshes = (" (simulate, eval and the planner decide their contacts on the meshes; training checks the "
                      "capsules alone)" if c.exact_missed is not None else "")
            lines.append((f"{label}: {100 * rate:.1f} % false alarms (over {100 * FALSE_ALARM_LIMIT:.0f} %): the "
                          f"capsules are much larger than the meshes{meshes}; try more capsules per link "
                          f"(--max-capsules), end the chain earlier (--tip-link, e.g. before a gripper), or meshes "
                          f"without thin flat parts", True))
    if check.bloat_mm:
        bloat = ", ".join(f"{link} {value:.1f}" for link, value in check.bloat_mm.items())
        lines.append((f"capsule bloat over the mesh (mm, the most a capsule distance understates the mesh's): {bloat}",
                      False))
    return lines
