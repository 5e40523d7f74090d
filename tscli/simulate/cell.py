"""The cell's obstacles as primitives (meshes made conservative boxes), and in a robot's base frame.

`cell_primitives` turns a process's obstacle entries into boxes, spheres and cylinders in the cell
(world) frame. Primitives stay as they are. A mesh is replaced by at most `max_boxes` oriented
boxes whose union contains its surface and (for a closed mesh) its volume, with `BOX_MARGIN`
added on every side (`tscli.collision.mesh_boxes.enclosing_boxes`: voxels, a kd cut, pairwise
merging, then each box shrunk to the mesh's part in it).

`obstacles_in_base` packs primitives into the `Obstacles` tensors the feasibility check takes,
in a robot's base frame; `floor_in_base` is the floor height in that frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Obstacles
from tscli.errors import TaskspaceError
from tscli.kinematics.rotations_np import quat_to_matrix
from tscli.collision.mesh_boxes import enclosing_boxes
from tscli.simulate.model import ObstacleEntry, Process, RobotPlacement

MAX_BOXES_PER_MESH = 8
"""Most boxes one mesh obstacle becomes."""
BOX_MARGIN = 1e-4
"""Added to every side of a mesh's enclosing boxes (m)."""
UPRIGHT_TOLERANCE = 1e-5
"""Largest horizontal component of a base's z axis for `floor_in_base` (a tilt of about 1e-5 rad)."""


class CellError(TaskspaceError):
    """A cell cannot be expressed in a robot's base frame (the base is not upright)."""


@dataclass(frozen=True)
class Primitive:
    """One obstacle primitive in the cell frame.

    Attributes:
        kind: "box", "sphere" or "cylinder".
        pose: (4, 4) float64, the primitive's frame in the cell frame (box centre, sphere centre,
            cylinder centre with its axis along the frame's z).
        size_m: box full extents (3,); None for spheres and cylinders.
        radius_m: sphere / cylinder radius (0 for a box).
        length_m: cylinder length along its z (0 otherwise).
        name: the obstacle's name; a mesh's boxes are "NAME/box0", "NAME/box1", ...
        source: where the obstacle came from (`ObstacleEntry.source`).
    """

    kind: str
    pose: np.ndarray = field(compare=False, repr=False)
    size_m: tuple[float, float, float] | None = None
    radius_m: float = 0.0
    length_m: float = 0.0
    name: str = ""
    source: str = ""

    def volume(self) -> float:
        """Volume (m^3)."""
        if self.kind == "box":
            assert self.size_m is not None
            return float(np.prod(self.size_m))
        if self.kind == "sphere":
            return 4.0 / 3.0 * np.pi * self.radius_m ** 3
        return np.pi * self.radius_m ** 2 * self.length_m


def pose_matrix(position, quat_xyzw) -> np.ndarray:
    """(4, 4) float64 from a position (3,) and a quaternion (x, y, z, w)."""
    pose = np.eye(4)
    pose[:3, :3] = quat_to_matrix(quat_xyzw)
    pose[:3, 3] = position
    return pose


def base_pose(placement: RobotPlacement) -> np.ndarray:
    """World-from-base (4, 4) float64 of a robot placement."""
    return pose_matrix(placement.base_position_m, placement.base_quat_xyzw)


def entry_primitives(entry: ObstacleEntry, max_boxes: int = MAX_BOXES_PER_MESH) -> list[Primitive]:
    """The primitives (cell frame) of one obstacle entry: itself, or a mesh's enclosing boxes."""
    pose = pose_matrix(entry.position_m, entry.quat_xyzw)
    if entry.shape == "box":
        return [Primitive("box", pose, size_m=entry.size_m, name=entry.name, source=entry.source)]
    if entry.shape == "sphere":
        return [Primitive("sphere", pose, radius_m=entry.radius_m, name=entry.name, source=entry.source)]
    if entry.shape == "cylinder":
        return [Primitive("cylinder", pose, radius_m=entry.radius_m, length_m=entry.length_m, name=entry.name,
                          source=entry.source)]
    if entry.shape == "mesh":
        boxes = enclosing_boxes(entry.mesh_vertices, entry.mesh_faces, max_boxes, BOX_MARGIN)
        return [Primitive("box", pose @ local, size_m=tuple(float(s) for s in size), name=f"{entry.name}/box{k}",
                          source=entry.source)
                for k, (local, size) in enumerate(boxes)]
    raise CellError(f"{entry.source}: obstacle '{entry.name}' has unknown shape '{entry.shape}'; fix: use box, "
                    "sphere, cylinder or mesh")


def cell_primitives(process: Process, max_boxes: int = MAX_BOXES_PER_MESH) -> list[Primitive]:
    """Every obstacle of the process as primitives in the cell frame, in obstacle order (a mesh
    becomes up to `max_boxes` enclosing boxes, see the module docstring)."""
    return [p for entry in process.obstacles for p in entry_primitives(entry, max_boxes)]


_KINDS = {"box": BOX, "sphere": SPHERE, "cylinder": CYLINDER}


def obstacles_in_base(primitives: list[Primitive], base_pose: np.ndarray, device: torch.device | str = "cpu",
                      dtype: torch.dtype = torch.float32) -> Obstacles:
    """The primitives as `Obstacles` (batch 1, K = len(primitives)) in the robot base frame.

    Args:
        primitives: in the cell frame.
        base_pose: world-from-base (4, 4).

    Returns:
        kind (1, K), pose (1, K, 4, 4) = base⁻¹ · primitive pose, size (1, K, 3) in the
        `tscli.collision.obstacles` convention (box half extents, sphere (r, 0, 0), cylinder
        (r, half length, 0)), valid all True; K = 0 gives `Obstacles.empty(1)`.
    """
    if not primitives:
        return Obstacles.empty(1, device=device, dtype=dtype)
    inv = np.linalg.inv(np.asarray(base_pose, dtype=np.float64))
    kind = torch.tensor([[_KINDS[p.kind] for p in primitives]], dtype=torch.int64)
    pose = torch.from_numpy(np.stack([inv @ p.pose for p in primitives])[None])
    sizes = []
    for p in primitives:
        if p.kind == "box":
            assert p.size_m is not None
            sizes.append([s / 2 for s in p.size_m])
        elif p.kind == "sphere":
            sizes.append([p.radius_m, 0.0, 0.0])
        else:
            sizes.append([p.radius_m, p.length_m / 2, 0.0])
    size = torch.tensor([sizes], dtype=torch.float64)
    valid = torch.ones(1, len(primitives), dtype=torch.bool)
    return Obstacles(kind.to(device), pose.to(device, dtype), size.to(device, dtype), valid.to(device))


def floor_in_base(floor_z_m: float, base_pose: np.ndarray) -> float:
    """The floor plane's height in the robot base frame (the base must be upright).

    Raises CellError when the base's z axis is not vertical and up (tilted more than
    UPRIGHT_TOLERANCE, or upside down).
    """
    pose = np.asarray(base_pose, dtype=np.float64)
    if np.hypot(pose[0, 2], pose[1, 2]) > UPRIGHT_TOLERANCE or pose[2, 2] <= 0.0:
        raise CellError("the robot base is tilted (its z axis is not vertical), so the floor is not a plane z = const "
                        "in its frame; fix: give base_quat_xyzw as a rotation about z only")
    return float(floor_z_m - pose[2, 3])
