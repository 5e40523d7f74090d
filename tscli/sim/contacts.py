"""Contact queries of one slot, the PyBullet reference for the torch feasibility verdicts.

PyBullet does not test a body's links against each other unless asked, and the simulation's
contact filters are not used here: every query is an explicit `getClosestPoints` with a
distance threshold, so the result does not depend on a prior `stepSimulation` or
`performCollisionDetection`. Categories match `tscli.collision.report.FeasibilityReport`:

    self_collision      two robot links of a checked pair (`pack.checked_pairs()`)
    obstacle_collision  a robot collision link (base included) and an obstacle
    tool_collision      a tool capsule and an obstacle or a robot link it is checked against
    floor_violation     a moving robot link or a tool capsule and the floor plane
"""

from __future__ import annotations

from dataclasses import dataclass

import pybullet as p

from tscli.sim.slot import Slot

CATEGORIES = ("self_collision", "obstacle_collision", "tool_collision", "floor_violation")
TOOL_NAME = "<tool>"
FLOOR_NAME = "<floor>"


@dataclass(frozen=True)
class Contact:
    """One pair closer than the query threshold.

    Attributes:
        kind: one of CATEGORIES.
        a, b: the two parts (link names, "<tool>", "<floor>" or "obstacle i").
        distance: PyBullet's closest distance (m), negative when they overlap.
    """

    kind: str
    a: str
    b: str
    distance: float


def _closest(client: int, a: int, b: int, threshold: float, link_a: int | None = None, link_b: int | None = None):
    kwargs = {}
    if link_a is not None:
        kwargs["linkIndexA"] = link_a
    if link_b is not None:
        kwargs["linkIndexB"] = link_b
    return p.getClosestPoints(a, b, threshold, physicsClientId=client, **kwargs)


def slot_contacts(slot: Slot, floor_body: int | None, threshold: float = 0.0) -> list[Contact]:
    """Every pair of `slot` within `threshold` (m); one entry per pair with its closest distance."""
    robot = slot.robot
    c, body = robot.client, robot.body
    name = robot.link_names
    out: list[Contact] = []

    for la, lb in slot.self_pairs:
        pts = _closest(c, body, body, threshold, la, lb)
        if pts:
            out.append(Contact("self_collision", name[la], name[lb], min(pt[8] for pt in pts)))

    collision_links = set(robot.collision_links)
    active = [(i, ob) for i, ob in enumerate(slot.obstacles) if ob.active]
    for i, ob in active:
        best: dict[int, float] = {}
        for pt in _closest(c, body, ob.body, threshold):
            if pt[3] in collision_links:
                best[pt[3]] = min(best.get(pt[3], float("inf")), pt[8])
        out += [Contact("obstacle_collision", name[link], f"obstacle {i}", d) for link, d in best.items()]

    floor_links = set(slot.floor_links)
    if floor_body is not None:
        best = {}
        for pt in _closest(c, body, floor_body, threshold):
            if pt[3] in floor_links:
                best[pt[3]] = min(best.get(pt[3], float("inf")), pt[8])
        out += [Contact("floor_violation", name[link], FLOOR_NAME, d) for link, d in best.items()]

    for tool in slot.tools:
        for i, ob in active:
            pts = _closest(c, tool.body, ob.body, threshold)
            if pts:
                out.append(Contact("tool_collision", TOOL_NAME, f"obstacle {i}", min(pt[8] for pt in pts)))
        for link in slot.tool_links:
            pts = _closest(c, tool.body, body, threshold, link_b=link)
            if pts:
                out.append(Contact("tool_collision", TOOL_NAME, name[link], min(pt[8] for pt in pts)))
        if floor_body is not None:
            pts = _closest(c, tool.body, floor_body, threshold)
            if pts:
                out.append(Contact("floor_violation", TOOL_NAME, FLOOR_NAME, min(pt[8] for pt in pts)))
    return out


def min_distances(contacts: list[Contact]) -> dict[str, float]:
    """Category → smallest distance among `contacts` (+inf where there is none)."""
    out = {k: float("inf") for k in CATEGORIES}
    for ct in contacts:
        out[ct.kind] = min(out[ct.kind], ct.distance)
    return out
