"""Contact queries of one slot, the PyBullet reference for the torch feasibility verdicts.

Every query is an explicit `getClosestPoints` between two bodies with a distance threshold
(PyBullet's collision filters do not apply to it), so the result does not depend on a prior
`stepSimulation` or `performCollisionDetection`. Robot links are the margin-0 ghost hulls of
`tscli.pybullet.robot_body`; obstacles, tool capsules and the floor plane are PyBullet primitives
(exact distances, no padding). Categories match `tscli.collision.report.FeasibilityReport`:

    self_collision      two robot links of a checked pair (`pack.checked_pairs()`)
    obstacle_collision  a robot collision link (base included) and an obstacle
    tool_collision      a tool capsule and an obstacle or a robot link it is checked against
    floor_violation     a moving robot link or a tool capsule and the floor plane
"""

from __future__ import annotations

from dataclasses import dataclass

import pybullet as p

from tscli.pybullet.slot import Slot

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


def _min_distance(client: int, a: int, b: int, threshold: float) -> float | None:
    """Closest distance of bodies a and b if within threshold, else None."""
    pts = p.getClosestPoints(a, b, threshold, physicsClientId=client)
    return min(pt[8] for pt in pts) if pts else None


def slot_contacts(slot: Slot, floor_body: int | None, threshold: float = 0.0) -> list[Contact]:
    """Every pair of `slot` within `threshold` (m); one entry per pair with its closest distance.

    Robot links are represented by their ghost bodies (`RobotBody.ghosts`).
    """
    robot = slot.robot
    c, ghost, name = robot.client, robot.ghosts, robot.link_names
    out: list[Contact] = []

    def query(kind: str, a: int, b: int, name_a: str, name_b: str) -> None:
        d = _min_distance(c, a, b, threshold)
        if d is not None:
            out.append(Contact(kind, name_a, name_b, d))

    for la, lb in slot.self_pairs:
        query("self_collision", ghost[la], ghost[lb], name[la], name[lb])
    active = [(f"obstacle {i}", ob.body) for i, ob in enumerate(slot.obstacles) if ob.active]
    for link in robot.collision_links:
        for ob_name, ob_body in active:
            query("obstacle_collision", ghost[link], ob_body, name[link], ob_name)
    if floor_body is not None:
        for link in slot.floor_links:
            query("floor_violation", ghost[link], floor_body, name[link], FLOOR_NAME)
    for tool in slot.tools:
        for ob_name, ob_body in active:
            query("tool_collision", tool.body, ob_body, TOOL_NAME, ob_name)
        for link in slot.tool_links:
            query("tool_collision", tool.body, ghost[link], TOOL_NAME, name[link])
        if floor_body is not None:
            query("floor_violation", tool.body, floor_body, TOOL_NAME, FLOOR_NAME)
    return out


def min_distances(contacts: list[Contact]) -> dict[str, float]:
    """Category → smallest distance among `contacts` (+inf where there is none)."""
    out = {k: float("inf") for k in CATEGORIES}
    for ct in contacts:
        out[ct.kind] = min(out[ct.kind], ct.distance)
    return out
