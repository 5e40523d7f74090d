"""The process model: a cell's obstacles, the robots' placements, the targets and the tool, as read.

`tscli.simulate.process` reads a process file into these; the MoveIt scene readers
(`moveit_scene`, `moveit_yaml`) produce `ObstacleEntry` lists; the rest of `tscli.simulate` works
on them. Poses are in the cell (world) frame, quaternions x y z w.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
DEFAULT_TOLERANCE_M = 0.005
DEFAULT_TOLERANCE_DEG = 2.0


@dataclass(frozen=True)
class ObstacleEntry:
    """One obstacle of the cell, as written (a file's `[[cell.obstacles]]` or one `.scene` shape).

    Attributes:
        name: unique within the process.
        shape: "box", "sphere", "cylinder" or "mesh".
        position_m, quat_xyzw: the obstacle frame in the cell frame (quaternion x y z w, unit).
        size_m: box full extents (3,), None for other shapes.
        radius_m: sphere / cylinder radius (0 for other shapes).
        length_m: cylinder length along its z (0 for other shapes).
        mesh_vertices: (V, 3) float64 in the obstacle frame, scale applied (mesh only, read-only).
        mesh_faces: (F, 3) int64 vertex indices (mesh only, read-only).
        source: where it came from, e.g. "cells/x.toml cell.obstacles[2]" or
            "guard.scene object 'wall' shape 0 (line 5)".
    """

    name: str
    shape: str
    position_m: Vec3
    quat_xyzw: Quat = IDENTITY
    size_m: Vec3 | None = None
    radius_m: float = 0.0
    length_m: float = 0.0
    mesh_vertices: np.ndarray | None = field(default=None, compare=False, repr=False)
    mesh_faces: np.ndarray | None = field(default=None, compare=False, repr=False)
    source: str = ""


@dataclass(frozen=True)
class RobotPlacement:
    """Where one robot stands: its base frame in the cell frame, and its start joints (deg) or None
    for the pack's home."""

    id: str
    base_position_m: Vec3 = (0.0, 0.0, 0.0)
    base_quat_xyzw: Quat = IDENTITY
    start_joints_deg: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Target:
    """One TCP pose to reach (cell frame), how exactly, how long to stay, and how to get there.

    The pose is given either as `position_m` + `quat_xyzw`, or as joints (`joints_deg`, one
    per joint of the robot; `position_m` and `quat_xyzw` None): the TCP pose there by each
    robot's FK, and those joints the joint goal of joint_path and the planner.

    `zone_m`: the blend radius through this target (0: an exact stop). `speed_mm_s`: the TCP
    speed of a linear move into it (None: as fast as the joint limits allow).
    """

    name: str
    position_m: Vec3 | None
    quat_xyzw: Quat | None
    tolerance_m: float = DEFAULT_TOLERANCE_M
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG
    dwell_s: float = 0.0
    motion: str = "free"
    joints_deg: tuple[float, ...] | None = None
    zone_m: float = 0.0
    speed_mm_s: float | None = None


@dataclass(frozen=True)
class ToolSpec:
    """The `[tool]` table, in the tool link frame.

    Attributes:
        tcp_position_m, tcp_quat_xyzw: the TCP in the tool link frame.
        capsules: ((p0_m, p1_m, radius_m), ...) or None.
        mesh_vertices, mesh_faces: the tool mesh (V, 3) / (F, 3), scale applied, or None.
        Both geometries None: the caller's default tool geometry applies.
    """

    tcp_position_m: Vec3 = (0.0, 0.0, 0.0)
    tcp_quat_xyzw: Quat = IDENTITY
    capsules: tuple[tuple[Vec3, Vec3, float], ...] | None = None
    mesh_vertices: np.ndarray | None = field(default=None, compare=False, repr=False)
    mesh_faces: np.ndarray | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Process:
    """A whole process file.

    Attributes:
        name: the process name.
        source: the process file.
        floor_z_m: height of the floor plane in the cell frame.
        obstacles: the file's `[[cell.obstacles]]`, then the `.scene` file's shapes.
        robots: the `[[robots]]` placements (may be empty).
        targets: in the order to visit them (at least one).
        tool: the `[tool]` table or None.
    """

    name: str
    source: Path
    floor_z_m: float
    obstacles: tuple[ObstacleEntry, ...]
    robots: tuple[RobotPlacement, ...]
    targets: tuple[Target, ...]
    tool: ToolSpec | None
