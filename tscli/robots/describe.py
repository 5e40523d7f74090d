"""Plain-data views of a pack, for `taskspace robots --json` and the tables built from it."""

from __future__ import annotations

from typing import Any

from tscli.robots.pack import RobotPack


def pack_summary(pack: RobotPack) -> dict[str, Any]:
    """The JSON-ready description of a pack (the fields `taskspace robots --json` promises)."""
    return {
        "id": pack.id,
        "vendor": pack.vendor,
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
        "home": list(pack.home),
        "reach_m": pack.datasheet.reach_m,
        "reach_measured_m": pack.datasheet.reach_measured_m,
        "payload_kg": pack.datasheet.payload_kg,
        "repeatability_mm": pack.datasheet.repeatability_mm,
        "source": pack.source,
    }


def pack_details(pack: RobotPack) -> dict[str, Any]:
    """Summary plus collision model and allowed pairs (`taskspace robots show ID --json`)."""
    out = pack_summary(pack)
    out["collision"] = [
        {
            "link": link.link,
            "mesh": str(link.mesh),
            "capsules": [{"p0": list(c.p0), "p1": list(c.p1), "radius": c.radius} for c in link.capsules],
        }
        for link in pack.links
    ]
    out["allowed_pairs"] = sorted(list(p) for p in pack.allowed_pairs)
    out["checked_pairs"] = [list(p) for p in pack.checked_pairs()]
    return out
