"""Headless snapshots of one slot of a `PyBulletWorld` with PyBullet's TinyRenderer (CPU).

The world must be built with `visuals=True` for obstacles, tool, floor and markers to have
colours (the robot's own URDF visuals always render). TinyRenderer draws visual shapes only,
not debug lines, so the target frame, workspace outline and tool path are real visual bodies
(`tscli.pybullet.markers`). The camera looks at the slot's robot from a fixed direction at a distance
proportional to its reach, so a 0.55 m and a 1.25 m arm fill the frame alike. While one slot is
rendered the other slots are moved out of view (`PyBulletWorld.isolate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from tscli.pybullet.errors import SimError
from tscli.pybullet.images import save_png, write_gif
from tscli.pybullet.world import PyBulletWorld

__all__ = ["Camera", "Renderer", "check_image_size", "snapshot", "save_png", "write_gif", "MAX_IMAGE_SIDE",
           "MIN_IMAGE_SIDE"]

MIN_IMAGE_SIDE = 16
MAX_IMAGE_SIDE = 4096
"""Image sides a snapshot may have, in pixels. TinyRenderer allocates its colour, depth and shadow
buffers for the whole image at once; at 100 000 x 100 000 the allocation aborts the process."""


def check_image_size(width: int, height: int, what: str = "image size") -> None:
    """SimError (one line, naming `what`) unless both sides lie in MIN_IMAGE_SIDE .. MAX_IMAGE_SIDE."""
    if not (MIN_IMAGE_SIDE <= width <= MAX_IMAGE_SIDE and MIN_IMAGE_SIDE <= height <= MAX_IMAGE_SIDE):
        raise SimError(f"{what} {width}x{height}: each side must be {MIN_IMAGE_SIDE} to {MAX_IMAGE_SIDE} pixels; "
                       f"fix: e.g. 480x360")


@dataclass
class Camera:
    """Where the camera stands, relative to the slot's robot base.

    Attributes:
        yaw_deg, pitch_deg: view direction (PyBullet convention: yaw about world z, pitch < 0 looks down).
        distance: camera distance from the look-at point (× reach).
        target_height: height of the look-at point above the base (× reach).
        target_forward: offset of the look-at point along base x (× reach).
        fov_deg: vertical field of view.
        light_direction: direction the light comes from (world).
        shadow: draw shadows (TinyRenderer's shadow map leaves streaks on a large floor; off by default).
    """

    yaw_deg: float = 40.0
    pitch_deg: float = -24.0
    distance: float = 3.3
    target_height: float = 0.45
    target_forward: float = 0.0
    fov_deg: float = 40.0
    light_direction: tuple[float, float, float] = (0.6, -0.8, 2.0)
    shadow: bool = False


class Renderer:
    """Renders slots of a world.

    Attributes:
        world: the PyBullet world.
        camera: camera placement (shared by all slots, scaled by each robot's reach).
    """

    def __init__(self, world: PyBulletWorld, camera: Camera | None = None):
        self.world = world
        self.camera = camera or Camera()

    def matrices(self, slot: int, width: int, height: int) -> tuple[list[float], list[float]]:
        """PyBullet view and projection matrices for `slot` at the given image size."""
        cam = self.camera
        reach = self.world.reach(slot)
        base = np.asarray(self.world.robot(slot).base_position)
        target = base + np.array([cam.target_forward * reach, 0.0, cam.target_height * reach])
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=target.tolist(), distance=cam.distance * reach, yaw=cam.yaw_deg,
            pitch=cam.pitch_deg, roll=0.0, upAxisIndex=2, physicsClientId=self.world.client)
        proj = p.computeProjectionMatrixFOV(fov=cam.fov_deg, aspect=width / height, nearVal=0.02 * reach,
                                            farVal=20.0 * reach, physicsClientId=self.world.client)
        return view, proj

    def snapshot(self, slot: int, width: int = 640, height: int = 480) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 of `slot`, the other slots moved out of view."""
        check_image_size(width, height)
        view, proj = self.matrices(slot, width, height)
        cam = self.camera
        with self.world.isolate(slot):
            _, _, rgba, _, _ = p.getCameraImage(
                width, height, viewMatrix=view, projectionMatrix=proj, renderer=p.ER_TINY_RENDERER,
                lightDirection=list(cam.light_direction), shadow=int(cam.shadow),
                lightAmbientCoeff=0.55, lightDiffuseCoeff=0.45, lightSpecularCoeff=0.05,
                flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.world.client)
        img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        return np.ascontiguousarray(img[:, :, :3])


def snapshot(world: PyBulletWorld, slot: int, width: int = 640, height: int = 480,
             camera: Camera | None = None) -> np.ndarray:
    """One RGB image (height, width, 3) uint8 of `slot` (see `Renderer.snapshot`)."""
    return Renderer(world, camera).snapshot(slot, width, height)
