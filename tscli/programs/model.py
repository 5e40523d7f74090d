"""A robot program in vendor-neutral form: the points (joints, TCP pose) and the moves between them.

Joints are in the pack's (URDF) convention, radians; each writer converts them to its controller's
convention (`tscli.programs.joints`). Poses are of the TCP in the robot's base frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

JOINT, LINEAR = "joint", "linear"


@dataclass(frozen=True)
class ProgramPoint:
    """One position of the program.

    Attributes:
        joints_rad: (n,) the joints (pack convention).
        tcp_base: (4, 4) float64 the TCP pose in the base frame (m).
        row: the row of the trajectory CSV it was taken from.
        target: the target's name when this point is a target's row, else None (a via point, or
            the start).
    """

    joints_rad: np.ndarray
    tcp_base: np.ndarray
    row: int
    target: str | None = None


@dataclass(frozen=True)
class ProgramMove:
    """One motion instruction: to `points[point]`, then wait `dwell_s`.

    Attributes:
        point: index into `Program.points`.
        motion: JOINT (joint interpolation) or LINEAR (the TCP on a straight line).
        joint_speed_fraction: (0, 1] the highest share of a joint's velocity limit reached on the
            move (FANUC `k%`).
        joint_velocity_rad_s, joint_acceleration_rad_s2: the leading joint's peak velocity and
            acceleration on the move (URScript `movej` v, a).
        tcp_speed_mm_s: the linear speed (a linear move: the target's `speed_mm_s` or the retimed
            peak; a joint move: the retimed peak TCP speed, RAPID's speeddata).
        tcp_acceleration_mm_s2: the peak TCP acceleration on the move (URScript `movel` a).
        orientation_speed_deg_s: the peak TCP reorientation speed (RAPID's speeddata v_ori).
        zone_m: blend radius through the point (0: an exact stop).
        dwell_s: time to wait at the point (an exact stop).
        duration_s: the move's time in the retimed trajectory (the first move, to the start: 0).
    """

    point: int
    motion: str
    joint_speed_fraction: float
    joint_velocity_rad_s: float
    joint_acceleration_rad_s2: float
    tcp_speed_mm_s: float
    tcp_acceleration_mm_s2: float
    orientation_speed_deg_s: float
    zone_m: float = 0.0
    dwell_s: float = 0.0
    duration_s: float = 0.0


@dataclass
class Program:
    """A whole program.

    Attributes:
        name: the program's name (sanitised per format by each writer).
        robot: the pack id. vendor, model: the pack's. controller: the simulation's controller.
        joint_names: (n,) the pack's joint names.
        j23_factor: FANUC's J2/J3 interaction of the pack (`RobotPack.j23_factor`), None if not set.
        tcp_flange: (4, 4) float64 the TCP in the tool link (the controller's flange frame, `tool0`).
        points: the positions, the start first. moves: one per point, in order (the first moves to
            the start at APPROACH_SPEED_FRACTION of the limits).
        comments: lines the writers put at the top.
        deviation: the waypoint subsample's figures (`tscli.programs.build`).
    """

    name: str
    robot: str
    vendor: str
    model: str
    controller: str
    joint_names: tuple[str, ...]
    j23_factor: int | None
    tcp_flange: np.ndarray
    points: list[ProgramPoint]
    moves: list[ProgramMove]
    comments: list[str] = field(default_factory=list)
    deviation: dict = field(default_factory=dict)
