"""What one env slot of a PyBullet world holds: its robot, obstacles, tool and markers."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tscli.pybullet.markers import PathTrace
from tscli.pybullet.robot_body import RobotBody


@dataclass
class ObstacleBody:
    """One obstacle body of a slot.

    Attributes:
        body: PyBullet body id.
        collision: its collision shape id (PyBullet cannot free it; a new size gets a new shape).
        kind: BOX, SPHERE or CYLINDER (`tscli.collision.obstacles`).
        size: shape parameters (3,), see `tscli.pybullet.shapes`.
        active: in the scene (False: parked far away and ignored by the contact queries).
    """

    body: int
    collision: int
    kind: int
    size: tuple[float, float, float]
    active: bool = False


@dataclass
class ToolBody:
    """One tool capsule as a body that follows the tool link.

    Attributes:
        body: PyBullet body id (collision filter group 0: it takes no part in simulated contacts,
            only in the contact queries).
        offset: pose (4, 4) of the body in the tool link frame (capsule centre, z along the segment).
    """

    body: int
    offset: np.ndarray


@dataclass
class Slot:
    """One env of the world.

    Attributes:
        index: slot number.
        robot: the robot body; its base_link frame is the frame every pose of the slot is in.
        obstacles: obstacle bodies (active or parked).
        tools: tool capsule bodies.
        tool_link: link the tool is fixed to.
        tool_links: collision links checked against the tool.
        self_pairs: checked link pairs as PyBullet link index pairs.
        floor_links: moving collision links (checked against the floor), PyBullet indices.
        target: target marker body id, or None before the first `set_target`.
        outline: workspace outline body id, or None.
        path: the tool-path trace, or None before the first point.
        tool_stale: the robot moved since the tool bodies were last placed.
    """

    index: int
    robot: RobotBody
    obstacles: list[ObstacleBody] = field(default_factory=list)
    tools: list[ToolBody] = field(default_factory=list)
    tool_link: str = ""
    tool_links: list[int] = field(default_factory=list)
    self_pairs: list[tuple[int, int]] = field(default_factory=list)
    floor_links: list[int] = field(default_factory=list)
    target: int | None = None
    outline: int | None = None
    path: PathTrace | None = None
    tool_stale: bool = True
