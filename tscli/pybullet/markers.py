"""Visual-only markers: a target frame (RGB axes), a box outline, a floor grid texture and a
tool-path trace.

TinyRenderer does not draw PyBullet debug lines, so every marker is made of real visual shapes
(thin boxes and small spheres) without collision shapes: they show in images and never touch
anything.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from tscli.collision.obstacles import BOX, SPHERE
from tscli.pybullet.shapes import ShapeFactory
from tscli.pybullet.transforms import translation

AXIS_RGBA = ((0.9, 0.1, 0.1, 1.0), (0.1, 0.75, 0.1, 1.0), (0.1, 0.2, 0.95, 1.0))
OUTLINE_RGBA = (0.25, 0.45, 0.8, 1.0)
PATH_RGBA = (0.55, 0.1, 0.75, 1.0)
GRID_BASE_RGB = (132, 138, 146)
GRID_LINE_RGB = (98, 102, 110)
PARK_Z = -100.0
"""Height (m) where unused marker bodies wait, far below everything."""


def frame_parts(axis_length: float, thickness: float) -> list:
    """Parts of a frame marker: x, y, z axes as red, green, blue bars from the origin, and a dot."""
    h, t = 0.5 * axis_length, 0.5 * thickness
    parts = [(SPHERE, (1.6 * t, 0.0, 0.0), (0.95, 0.95, 0.95, 1.0), np.eye(4))]
    for axis in range(3):
        half = [t, t, t]
        half[axis] = h
        offset = [0.0, 0.0, 0.0]
        offset[axis] = h
        parts.append((BOX, tuple(half), AXIS_RGBA[axis], translation(offset)))
    return parts


def box_outline_parts(lo: np.ndarray, hi: np.ndarray, thickness: float, rgba=OUTLINE_RGBA) -> tuple[list, np.ndarray]:
    """Parts of the 12 edges of the axis-aligned box lo–hi, relative to the box centre, and the centre (3,)."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    t = 0.5 * thickness
    parts = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        size = [t, t, t]
        size[axis] = half[axis] + t
        for s0 in (-1.0, 1.0):
            for s1 in (-1.0, 1.0):
                offset = np.zeros(3)
                offset[others[0]] = s0 * half[others[0]]
                offset[others[1]] = s1 * half[others[1]]
                parts.append((BOX, tuple(size), rgba, translation(offset)))
    return parts, centre


def grid_texture(cells_x: int, cells_y: int, pixels_per_cell: int = 32) -> np.ndarray:
    """An (H, W, 3) uint8 floor texture: `cells_x` by `cells_y` squares with 1-pixel grid lines.

    A thin grid drawn as geometry costs TinyRenderer about 1 s per frame (long thin triangles);
    as a texture on the floor box it costs nothing extra.
    """
    h, w = cells_y * pixels_per_cell, cells_x * pixels_per_cell
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = GRID_BASE_RGB
    img[::pixels_per_cell, :] = GRID_LINE_RGB
    img[:, ::pixels_per_cell] = GRID_LINE_RGB
    return img


class PathTrace:
    """The tool path as a chain of small spheres, filled in so that neighbours touch.

    A pool of `capacity` visual-only bodies is created on first use; points past the capacity
    are dropped (thin the path before if it is longer).

    Attributes:
        factory: shape factory of the client.
        radius: sphere radius (m).
        capacity: most spheres shown.
        points: path points so far, world frame.
    """

    def __init__(self, factory: ShapeFactory, radius: float, capacity: int = 400):
        self.factory = factory
        self.radius = radius
        self.capacity = capacity
        self.points: list[np.ndarray] = []
        self._bodies: list[int] = []
        self._used = 0

    def clear(self) -> None:
        """Hide every sphere and forget the path."""
        for body in self._bodies[: self._used]:
            p.resetBasePositionAndOrientation(body, (0.0, 0.0, PARK_Z), (0, 0, 0, 1), physicsClientId=self.factory.client)
        self._used = 0
        self.points = []

    def add(self, point_world: np.ndarray) -> None:
        """Append a point (3,) world frame; spheres are added along the segment from the last one."""
        point = np.asarray(point_world, dtype=float)
        if self.points:
            last = self.points[-1]
            gap = float(np.linalg.norm(point - last))
            n = max(1, int(np.ceil(gap / (1.5 * self.radius))))
            for k in range(1, n + 1):
                self._place(last + (point - last) * (k / n))
        else:
            self._place(point)
        self.points.append(point)

    def _place(self, xyz: np.ndarray) -> None:
        if self._used >= self.capacity:
            return
        if self._used == len(self._bodies):
            vis = self.factory.visual(SPHERE, (self.radius, 0.0, 0.0), PATH_RGBA)
            self._bodies.append(self.factory.body(-1, vis, translation((0.0, 0.0, PARK_Z))))
        body = self._bodies[self._used]
        p.resetBasePositionAndOrientation(body, xyz.tolist(), (0, 0, 0, 1), physicsClientId=self.factory.client)
        self._used += 1

    def bodies(self) -> list[int]:
        """Bodies of the spheres in use."""
        return self._bodies[: self._used]
