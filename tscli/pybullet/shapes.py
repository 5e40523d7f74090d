"""PyBullet bodies for obstacles, the tool and visual-only markers.

Obstacle kinds and size conventions are those of `tscli.collision.obstacles`:
    BOX       (hx, hy, hz)            half-extents
    SPHERE    (radius, -, -)
    CYLINDER  (radius, half_length, -) axis = local z
and CAPSULE (radius, length) for tool capsules (axis = local z, centred).

PyBullet cannot resize a shape, and it cannot delete visual shapes; `ShapeFactory` therefore
caches visual shapes by kind, size (rounded to 0.1 mm) and colour, so re-creating obstacles of
the same sizes episode after episode does not grow the client without bound.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pybullet as p

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE
from tscli.pybullet.errors import SimError
from tscli.pybullet.transforms import matrix_to_pose

CAPSULE = 3
"""Tool capsule kind (not an obstacle kind)."""

OBSTACLE_RGBA = (0.85, 0.25, 0.2, 1.0)
TOOL_RGBA = (0.95, 0.6, 0.1, 1.0)


class ShapeFactory:
    """Creates collision and visual shapes in one client; visual shapes are cached.

    Attributes:
        client: PyBullet physics client id.
    """

    def __init__(self, client: int):
        self.client = client
        self._visual_cache: dict[tuple, int] = {}

    def collision(self, kind: int, size: Sequence[float]) -> int:
        """A new collision shape of `kind` with parameters `size` (see the module docstring)."""
        s = [float(v) for v in size]
        c = self.client
        if kind == BOX:
            return p.createCollisionShape(p.GEOM_BOX, halfExtents=s[:3], physicsClientId=c)
        if kind == SPHERE:
            return p.createCollisionShape(p.GEOM_SPHERE, radius=s[0], physicsClientId=c)
        if kind == CYLINDER:
            return p.createCollisionShape(p.GEOM_CYLINDER, radius=s[0], height=2.0 * s[1], physicsClientId=c)
        if kind == CAPSULE:
            if s[1] <= 1e-9:
                return p.createCollisionShape(p.GEOM_SPHERE, radius=s[0], physicsClientId=c)
            return p.createCollisionShape(p.GEOM_CAPSULE, radius=s[0], height=s[1], physicsClientId=c)
        raise SimError(f"unknown shape kind {kind}; expected 0 (box), 1 (sphere), 2 (cylinder) or 3 (capsule)")

    def visual(self, kind: int, size: Sequence[float], rgba: Sequence[float]) -> int:
        """A visual shape of `kind` and `size` in colour `rgba`, shared between equal requests."""
        key = (kind, tuple(round(float(v), 4) for v in size), tuple(rgba))
        if key in self._visual_cache:
            return self._visual_cache[key]
        s = [float(v) for v in key[1]]
        c, col = self.client, list(rgba)
        if kind == BOX:
            vid = p.createVisualShape(p.GEOM_BOX, halfExtents=s[:3], rgbaColor=col, physicsClientId=c)
        elif kind == SPHERE or (kind == CAPSULE and s[1] <= 1e-9):
            vid = p.createVisualShape(p.GEOM_SPHERE, radius=s[0], rgbaColor=col, physicsClientId=c)
        elif kind == CYLINDER:
            vid = p.createVisualShape(p.GEOM_CYLINDER, radius=s[0], length=2.0 * s[1], rgbaColor=col, physicsClientId=c)
        elif kind == CAPSULE:
            vid = p.createVisualShape(p.GEOM_CAPSULE, radius=s[0], length=s[1], rgbaColor=col, physicsClientId=c)
        else:
            raise SimError(f"unknown shape kind {kind}; expected 0 (box), 1 (sphere), 2 (cylinder) or 3 (capsule)")
        self._visual_cache[key] = vid
        return vid

    def body(self, collision: int, visual: int, pose_world: np.ndarray) -> int:
        """A static (mass 0) body with the given shapes (-1 for none) at a world pose (4, 4)."""
        pos, orn = matrix_to_pose(pose_world)
        return p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=pos,
            baseOrientation=orn,
            physicsClientId=self.client,
        )

    def compound_visual(
        self, parts: Sequence[tuple[int, Sequence[float], Sequence[float], np.ndarray]], pose_world: np.ndarray
    ) -> int:
        """A visual-only body made of parts (kind, size, rgba, local pose (4, 4)), each its own colour.

        Every part is a massless link on a fixed joint, so each keeps its colour; the body has
        no collision shape and takes no part in contacts.
        """
        visuals, positions, orientations = [], [], []
        for kind, size, rgba, local in parts:
            visuals.append(self.visual(kind, size, rgba))
            pos, orn = matrix_to_pose(local)
            positions.append(pos)
            orientations.append(orn)
        n = len(parts)
        pos, orn = matrix_to_pose(pose_world)
        return p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=-1,
            basePosition=pos,
            baseOrientation=orn,
            linkMasses=[0.0] * n,
            linkCollisionShapeIndices=[-1] * n,
            linkVisualShapeIndices=visuals,
            linkPositions=positions,
            linkOrientations=orientations,
            linkInertialFramePositions=[(0.0, 0.0, 0.0)] * n,
            linkInertialFrameOrientations=[(0.0, 0.0, 0.0, 1.0)] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[p.JOINT_FIXED] * n,
            linkJointAxis=[(0.0, 0.0, 1.0)] * n,
            physicsClientId=self.client,
        )
