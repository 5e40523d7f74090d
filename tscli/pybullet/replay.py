"""Replay a recorded evaluation episode in a headless PyBullet world and render frames of it.

The world (`tscli.pybullet.world.PyBulletWorld`, visuals on) holds the robot with the env's tool
capsule, the episode's obstacles (red), the target frame (RGB = x, y, z axes) and the tool path
(purple spheres, grown step by step). Frames come from `tscli.pybullet.render.Renderer`
(TinyRenderer, CPU). A caption line (step, distance and angle to the target) is drawn on each frame.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
import pybullet as p
from PIL import Image, ImageDraw

from tscli.collision.tool import ToolGeometry
from tscli.robots.pack import RobotPack
from tscli.pybullet.render import Camera, Renderer
from tscli.pybullet.world import PyBulletWorld

if TYPE_CHECKING:
    from tscli.env.config import EnvConfig
    from tscli.eval.trajectory import EpisodeTrajectory

FLOOR_RGB = (236, 236, 228)
GRID_RGB = (200, 200, 192)
GRID_CELLS = 64
"""The floor gets a light texture with a faint grid (about 0.5 m cells on the world's floor) in
place of TinyRenderer's default dark checker, so that grey robot meshes stand out from it."""


def floor_texture(client: int) -> int:
    """A light grid texture loaded into the client (written to a temporary PNG, then deleted)."""
    size, cell = 1024, 1024 // GRID_CELLS
    img = np.empty((size, size, 3), dtype=np.uint8)
    img[:] = FLOOR_RGB
    img[::cell, :] = GRID_RGB
    img[:, ::cell] = GRID_RGB
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "floor.png"
        Image.fromarray(img).save(path)
        return p.loadTexture(str(path), physicsClientId=client)


class FramedRenderer(Renderer):
    """A Renderer whose look-at point and distance are set per episode (`frame_points`) so the
    robot, target, obstacles and path all fill the image; the view direction is the camera's."""

    look_at: np.ndarray | None = None
    distance_m: float | None = None

    def frame_points(self, points_world: np.ndarray, margin: float = 1.08) -> None:
        """Aim at the centre of the bounding sphere of points (P, 3) and back off until it fits."""
        lo, hi = points_world.min(axis=0), points_world.max(axis=0)
        self.look_at = 0.5 * (lo + hi)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
        half_fov = np.radians(0.5 * self.camera.fov_deg)
        self.distance_m = margin * radius / np.sin(half_fov)

    def matrices(self, slot: int, width: int, height: int) -> tuple[list[float], list[float]]:
        if self.look_at is None:
            return super().matrices(slot, width, height)
        cam, client = self.camera, self.world.client
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=self.look_at.tolist(), distance=self.distance_m, yaw=cam.yaw_deg,
            pitch=cam.pitch_deg, roll=0.0, upAxisIndex=2, physicsClientId=client)
        proj = p.computeProjectionMatrixFOV(fov=cam.fov_deg, aspect=width / height, nearVal=0.01,
                                            farVal=50.0 * self.distance_m, physicsClientId=client)
        return view, proj


def pose_errors(tool: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (T,) in m and angle (T,) in degrees of tool poses (T, 4, 4) to a target (4, 4)."""
    d = np.linalg.norm(tool[:, :3, 3] - target[None, :3, 3], axis=-1)
    rel = np.einsum("ij,tkj->tik", target[:3, :3], tool[:, :3, :3])  # R_target · R_toolᵀ
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return d, np.degrees(np.arccos(cos))


def caption(image: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """The image (H, W, 3) uint8 with text lines drawn at its top left on a light band."""
    im = Image.fromarray(image)
    draw = ImageDraw.Draw(im)
    y = 4
    for line in lines:
        box = draw.textbbox((6, y), line)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(255, 255, 255))
        draw.text((6, y), line, fill=(20, 20, 20))
        y = box[3] + 5
    return np.asarray(im)


class EpisodeReplay:
    """A PyBullet world for one robot that shows recorded episodes.

    Attributes:
        world: the PyBullet world (one slot).
        renderer: its TinyRenderer camera.
        width, height: frame size in pixels.
    """

    def __init__(self, pack: RobotPack, env_cfg: EnvConfig, width: int = 480, height: int = 360,
                 camera: Camera | None = None):
        tool = ToolGeometry.default(env_cfg.tool.length_m, env_cfg.tool.radius_m)
        self.world = PyBulletWorld([pack], tool=tool, floor_z_m=env_cfg.workspace.floor_z_m, visuals=True)
        c = self.world.client
        p.changeVisualShape(self.world.floor, -1, textureUniqueId=floor_texture(c), physicsClientId=c)
        self.renderer = FramedRenderer(self.world, camera or Camera())
        self.width, self.height = width, height

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> "EpisodeReplay":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _scene_points(self, traj: EpisodeTrajectory) -> np.ndarray:
        """World points that must be in view: link origins at start, middle and end, tool path,
        target, obstacle extents, base."""
        w = self.world
        base = np.asarray(w.robot(0).base_position)
        pts = [base[None], traj.tool[:, :3, 3] + base, traj.target[None, :3, 3] + base]
        for t in sorted({0, traj.steps // 2, traj.steps}):
            w.set_configuration(0, traj.q[t])
            pts.append(np.stack([w.link_pose(0, name)[:3, 3] for name in w.robot(0).link_index]) + base)
        for kind, pose, size, valid in zip(traj.obstacle_kind, traj.obstacle_pose, traj.obstacle_size,
                                           traj.obstacle_valid):
            if valid:
                r = float(np.max(size))
                pts.append(pose[None, :3, 3] + base + np.array([[-r, -r, -r], [r, r, r]]))
        return np.concatenate(pts)

    def frames(self, traj: EpisodeTrajectory, steps: Sequence[int] | None = None, label: str = "") -> list[np.ndarray]:
        """Images at the given step indices (0 = start, traj.steps = end; all when None), in order.

        The tool path shown in a frame is the path up to that step.
        """
        T = traj.steps
        wanted = sorted(set(range(T + 1) if steps is None else (min(max(int(s), 0), T) for s in steps)))
        w = self.world
        w.set_obstacles(0, traj.obstacle_kind, traj.obstacle_pose, traj.obstacle_size, traj.obstacle_valid)
        w.set_target(0, traj.target)
        w.clear_path(0)
        dist, angle = pose_errors(traj.tool, traj.target)
        self.renderer.frame_points(self._scene_points(traj))
        out = []
        for t in range(wanted[-1] + 1):
            w.add_path_point(0, traj.tool[t, :3, 3])
            if t in wanted:
                w.set_configuration(0, traj.q[t])
                img = self.renderer.snapshot(0, self.width, self.height)
                head = f"{label}step {t}/{T}" + ("  (end: success)" if t == T and traj.outcome.get("success")
                                                  else "  (end)" if t == T else "")
                out.append(caption(img, [head, f"distance {dist[t]:.3f} m, angle {angle[t]:.1f} deg"]))
        return out
