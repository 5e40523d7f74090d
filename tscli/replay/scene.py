"""A 3-D scene recorded over time into one self-contained HTML file (viser's embedded player).

    with Recording() as rec:
        rec.camera(position=(2, -2, 1.5), look_at=(0.3, 0, 0.3))
        rec.obstacle("cell/obstacles/table", BOX, pose, half_extents)
        robot = rec.robot("robots/crx10ia/policy", visuals, link_names, base_pose)
        for poses in frames:                  # (L, 4, 4) link poses in the base frame
            robot.move(poses)
            rec.sleep(dt)
        html = rec.html()

`Recording` starts a `viser.ViserServer` bound to 127.0.0.1 on a free port (nothing connects to
it; viser records the scene through it) with viser's console output swallowed, and stops it on
close. Every scene call becomes a message in the recording; `sleep(dt)` advances the recording's
clock. `html()` is viser's `as_html()`: the viewer (three.js, React, fonts) and the zstd-compressed
recording inlined as base64, so the file opens with no network. The viewer's playback bar has
play / pause, the time (type a time to jump there), a scrub slider and the speed (0.5x to 8x); its
scene tree button opens the node tree, where each node (a robot × controller, the obstacles,
the targets) can be shown or hidden.

Node names are paths; a node's pose is relative to its parent path. Names are sanitised to
letters, digits, `_`, `-` and `.` per path part.
"""

from __future__ import annotations

import contextlib
import io
import re
from dataclasses import dataclass

import numpy as np

from tscli.kinematics.rotations_np import matrix_to_quat
from tscli.replay.meshes import LinkVisual, capsule_mesh, primitive_mesh
from tscli.collision.obstacles import KIND_NAMES

OBSTACLE_RGB = (205, 80, 70)
OBSTACLE_OPACITY = 0.55
TOOL_RGB = (240, 150, 40)
FLOOR_RGB = (190, 190, 190)


def node_name(path: str) -> str:
    """'/'-joined path with each part sanitised (see the module docstring), absolute."""
    parts = [re.sub(r"[^A-Za-z0-9_.-]", "_", p) for p in path.strip("/").split("/") if p]
    return "/" + "/".join(parts)


def wxyz_position(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(4,) wxyz quaternion and (3,) position of a (4, 4) pose."""
    x, y, z, w = matrix_to_quat(np.asarray(pose, dtype=np.float64)[:3, :3])
    return np.array([w, x, y, z]), np.asarray(pose, dtype=np.float64)[:3, 3].copy()


def rgb255(rgb) -> tuple[int, int, int]:
    """An RGB(A) colour in 0..1 or 0..255 as 0..255 ints."""
    c = [float(v) for v in list(rgb)[:3]]
    scale = 255.0 if max(c) <= 1.0 else 1.0
    return tuple(int(round(min(255.0, max(0.0, v * scale)))) for v in c)  # type: ignore[return-value]


@dataclass
class RobotNode:
    """One robot drawn in a recording: a frame per link under `root` (the base), meshes on them.

    Attributes:
        root: the node name of the base frame. links: link names, the L axis of `move`'s poses.
    """

    root: str
    links: tuple[str, ...]
    _frames: list
    _meshes: list
    _base_rgb: list
    _last: np.ndarray | None = None
    _tint: tuple[int, int, int] | None = None
    _root_handle: object = None

    def move(self, poses: np.ndarray, tolerance: float = 1e-6) -> None:
        """Put the links at poses (L, 4, 4) (base frame); only links that moved are recorded."""
        poses = np.asarray(poses, dtype=np.float64)
        for i, frame in enumerate(self._frames):
            if self._last is not None and np.abs(poses[i] - self._last[i]).max() <= tolerance:
                continue
            frame.wxyz, frame.position = wxyz_position(poses[i])
        self._last = poses.copy()

    def tint(self, rgb: tuple[int, int, int] | None) -> None:
        """Colour every link mesh `rgb` (0..255), or back to its own colour with None."""
        if rgb == self._tint:
            return
        for mesh, own in zip(self._meshes, self._base_rgb):
            mesh.color = own if rgb is None else rgb
        self._tint = rgb

    @property
    def visible(self) -> bool:
        return bool(self._root_handle.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self._root_handle.visible = bool(value)


class Recording:
    """A viser scene and its recording (see the module docstring). Use as a context manager."""

    def __init__(self):
        import viser

        with _quiet():
            self._server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        self.scene = self._server.scene
        self._serializer = self._server.get_scene_serializer()
        self.scene.set_up_direction("+z")
        self.time_s = 0.0

    def close(self) -> None:
        if self._server is not None:
            with _quiet():
                self._server.stop()
            self._server = None

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ the scene
    def camera(self, position, look_at) -> None:
        """The view the file opens with (cell frame)."""
        self._server.initial_camera.position = tuple(float(v) for v in position)
        self._server.initial_camera.look_at = tuple(float(v) for v in look_at)
        self._server.initial_camera.up = (0.0, 0.0, 1.0)

    def group(self, path: str, pose: np.ndarray | None = None, visible: bool = True):
        """An axis-less frame node (a folder of the scene tree), at pose (4, 4) in its parent."""
        wxyz, pos = wxyz_position(np.eye(4) if pose is None else pose)
        return self.scene.add_frame(node_name(path), show_axes=False, wxyz=wxyz, position=pos, visible=visible)

    def floor(self, z: float, centre, size_m: float) -> None:
        """A grid on the floor plane z, `size_m` wide around centre (x, y)."""
        self.scene.add_grid("/floor", width=size_m, height=size_m, cell_size=0.1, section_size=0.5,
                            position=(float(centre[0]), float(centre[1]), float(z)), cell_color=FLOOR_RGB,
                            plane_color=(245, 245, 245), plane_opacity=0.6)

    def mesh(self, path: str, vertices: np.ndarray, faces: np.ndarray, pose: np.ndarray | None = None,
             rgb=(200, 200, 200), opacity: float | None = None, visible: bool = True):
        wxyz, pos = wxyz_position(np.eye(4) if pose is None else pose)
        return self.scene.add_mesh_simple(node_name(path), np.asarray(vertices, dtype=np.float32),
                                          np.asarray(faces, dtype=np.int32), color=rgb255(rgb), opacity=opacity,
                                          wxyz=wxyz, position=pos, visible=visible, flat_shading=False)

    def obstacle(self, path: str, kind: int, pose: np.ndarray, size: np.ndarray, visible: bool = True):
        """A box / sphere / cylinder (`tscli.collision.obstacles` kind and size convention) at pose."""
        vertices, faces = primitive_mesh(KIND_NAMES[int(kind)], size)
        return self.mesh(path, vertices, faces, pose, OBSTACLE_RGB, OBSTACLE_OPACITY, visible)

    def target(self, path: str, name: str, pose: np.ndarray, axis_m: float = 0.06, visible: bool = True):
        """A small RGB frame (x, y, z axes) at pose with its name as a label."""
        wxyz, pos = wxyz_position(pose)
        handle = self.scene.add_frame(node_name(path), axes_length=axis_m, axes_radius=axis_m / 15.0,
                                      origin_radius=axis_m / 10.0, wxyz=wxyz, position=pos, visible=visible)
        self.scene.add_label(node_name(path) + "/label", name, position=(0.0, 0.0, axis_m * 0.6),
                             font_screen_scale=0.8)
        return handle

    def label(self, path: str, text: str, position) -> None:
        self.scene.add_label(node_name(path), text, position=tuple(float(v) for v in position), font_screen_scale=0.8)

    def lines(self, path: str, points: np.ndarray, colors: np.ndarray, thickness_px: float = 3.0,
              visible: bool = True):
        """Line segments points (N, 2, 3) coloured colors (N, 2, 3) 0..255 (thickness in screen pixels)."""
        return self.scene.add_line_segments(node_name(path), np.asarray(points, dtype=np.float32),
                                            np.asarray(colors, dtype=np.uint8), thickness=thickness_px,
                                            thickness_units="screen", visible=visible)

    def points(self, path: str, points: np.ndarray, colors: np.ndarray, size_m: float = 0.012,
               visible: bool = True):
        """Round points (N, 3) coloured colors (N, 3) 0..255."""
        return self.scene.add_point_cloud(node_name(path), np.asarray(points, dtype=np.float32),
                                          np.asarray(colors, dtype=np.uint8), point_size=size_m,
                                          point_shape="circle", precision="float32", visible=visible)

    def robot(self, path: str, visuals: tuple[LinkVisual, ...], links: tuple[str, ...], base_pose: np.ndarray,
              rgb=None, tool: tuple[str, list] | None = None, visible: bool = True) -> RobotNode:
        """A robot at base_pose (4, 4): a frame per link of `links` (the order of `move`'s poses),
        each with its visual mesh (coloured `rgb` 0..255, else the mesh's own colour).

        Args:
            tool: (link, capsules): the tool's capsules (p0, p1, radius) in that link's frame, drawn orange.
        """
        root = node_name(path)
        root_handle = self.group(root, base_pose, visible)
        by_link = {v.link: v for v in visuals}
        frames, meshes, base_rgb = [], [], []
        for name in links:
            frames.append(self.scene.add_frame(f"{root}/{node_name(name)[1:]}", show_axes=False))
            v = by_link.get(name)
            if v is not None:
                own = rgb255(rgb if rgb is not None else v.rgba)
                meshes.append(self.mesh(f"{root}/{name}/mesh", v.vertices, v.faces, rgb=own))
                base_rgb.append(own)
        if tool is not None and tool[0] in links:
            for k, (p0, p1, radius) in enumerate(tool[1]):
                vertices, faces = capsule_mesh(p0, p1, radius)
                self.mesh(f"{root}/{tool[0]}/tool{k}", vertices, faces, rgb=TOOL_RGB)
        return RobotNode(root, tuple(links), frames, meshes, base_rgb, _root_handle=root_handle)

    # ------------------------------------------------------------------ time
    def sleep(self, dt: float) -> None:
        """Advance the recording's clock by dt seconds."""
        if dt > 0:
            self._serializer.insert_sleep(float(dt))
            self.time_s += float(dt)

    def html(self) -> str:
        """The self-contained HTML of everything recorded (ends the recording)."""
        return self._serializer.as_html()


@contextlib.contextmanager
def _quiet():
    """viser prints a banner and 'Server stopped' to stdout whatever `verbose` says."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        yield
