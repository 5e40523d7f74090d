"""PyBullet pictures of one robot's runs in its cell, for the `taskspace simulate` report.

    names = snapshot_robot(result, "crx10ia", figures, gif=True)
    # ["crx10ia-cell.png", "crx10ia-policy.gif"]: files in `figures`

`ID-cell.png`: a grid of renders, one row per controller, one column per moment: the start, the
end of every k-th target's segment (at most `MOMENT_TARGETS` of them; the same targets in every
row) and the end of the run. Each tile shows the robot at that row's actual joints with the
cell's obstacles (red), every target as a small frame (RGB = x, y, z axes), the tool (orange)
and the controller's whole TCP path (purple line), captioned with the time and the target's
outcome. `ID-CONTROLLER.gif` (with `gif`): the policy controller's run (else the first
controller's), one frame every few control steps (at most `GIF_MAX_FRAMES`), each frame the
row's actual joints, played at about the run's real speed.

The scene is rendered in the robot's base frame (`RobotSetup.obstacles`, targets' `tcp_base`),
one headless PyBullet client (DIRECT, TinyRenderer, PyBullet's prints silenced) per call. The
camera's yaw candidates (`YAW_CANDIDATES`) are fixed in the cell frame (the base's yaw is taken
out); it takes the one that hides the fewest key points (PyBullet ray tests: link origins hidden
by obstacles; targets and TCP path points hidden by obstacles or the robot in the poses shown;
ties: nearest `PREFERRED_YAW_DEG`), then centres and fits the links, path, targets and the
obstacles within `FRAME_REACH` reaches of the base in the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pybullet as p
from PIL import Image, ImageDraw

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE
from tscli.pybullet.replay import FramedRenderer, caption, floor_texture
from tscli.pybullet.markers import PARK_Z, PATH_RGBA, frame_parts
from tscli.pybullet.quiet import quiet_fds
from tscli.pybullet.render import Camera, save_png
from tscli.pybullet.transforms import segment_frame
from tscli.pybullet.world import PyBulletWorld

if TYPE_CHECKING:
    from tscli.simulate.runner import ControllerResult, SimulationResult
    from tscli.simulate.setup import RobotSetup

TILE_WIDTH, TILE_HEIGHT = 320, 240
"""Size (pixels) of one tile of ID-cell.png."""
TITLE_HEIGHT = 34
"""Height (pixels) of the legend band above the tiles."""
MOMENT_TARGETS = 3
"""Most target moments between the start and end columns."""
GIF_MAX_FRAMES = 120
"""Most frames of a GIF (its frames have the tiles' size)."""
GIF_MIN_FRAME_MS = 20
GIF_HOLD_MS = 1500
"""How long a GIF rests on its last frame."""
PREFERRED_YAW_DEG = 40.0
"""View yaw in the cell frame (PyBullet convention: the camera stands at (sin yaw, -cos yaw))."""
YAW_CANDIDATES = tuple(PREFERRED_YAW_DEG + 45.0 * k for k in range(8))
PITCH_DEG = -24.0
FRAME_REACH = 1.3
"""Obstacle extents farther than this many reaches from the base (xy) do not widen the view."""
FRAME_PAD = 0.12
"""Key points count as cubes of this many reaches (the links' thickness around their origins)."""
FRAME_MARGIN = 1.1
MARKER_AXIS = 0.09
"""Length of a target marker's axes (× reach)."""
PATH_SEGMENTS = 90
"""Most line segments drawn for one TCP path."""
LEGEND = "red: obstacles; RGB axes: targets (x, y, z); purple: TCP path; orange: tool"


@dataclass
class Moment:
    """One column of the grid: the row index into a controller's rows and its caption."""

    row: int
    title: str
    status: str


def segment_end_rows(setup: RobotSetup, c: ControllerResult) -> list[int]:
    """(T,) index of each segment's last row in `c.rows` (its dwell row included); a segment
    with no steps ends on the previous segment's row. The layout is `evaluate_runs`': the start
    row, then per segment its steps and, when reached with a dwell, one dwell row."""
    ends, row = [], 0
    for target, seg in zip(setup.targets, c.summary["segments"]):
        row += int(seg["steps"]) + (1 if seg["reached"] and target.dwell_s > 0 else 0)
        ends.append(min(row, len(c.rows) - 1))
    return ends


def moment_targets(count: int) -> list[int]:
    """Target indices shown between the start and end columns: every k-th of the first
    count - 1 targets (the end column shows the last), at most `MOMENT_TARGETS`."""
    if count <= 1:
        return []
    k = math.ceil((count - 1) / MOMENT_TARGETS)
    return list(range(k - 1, count - 1, k))


def moments(setup: RobotSetup, c: ControllerResult, shown: list[int]) -> list[Moment]:
    """The start, the ends of the segments `shown` and the end of one controller's run."""
    segs = c.summary["segments"]
    ends = segment_end_rows(setup, c)
    last = len(c.rows) - 1
    out = [Moment(0, "start", "")]
    for j in shown:
        out.append(Moment(ends[j], f"after {segs[j]['target']}", segs[j]["reason"] or "reached"))
    out.append(Moment(last, "end", f"{c.summary['targets_reached']}/{c.summary['targets']} reached"))
    return out


CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)


def cube_corners(points: np.ndarray, half: float) -> np.ndarray:
    """(8 P, 3) corners of the cubes of half-size `half` around points (P, 3)."""
    return (points[:, None, :] + half * CORNERS[None]).reshape(-1, 3)


def _obstacle_points(setup: RobotSetup, reach: float) -> np.ndarray:
    """(P, 3) corners of the obstacles' bounding boxes (base frame), clipped to `FRAME_REACH` reaches."""
    obs = setup.obstacles
    pts = []
    for kind, pose, size, valid in zip(obs.kind[0].tolist(), obs.pose[0].double().numpy(),
                                       obs.size[0].double().numpy(), obs.valid[0].tolist()):
        if not valid:
            continue
        half = {BOX: size, SPHERE: np.full(3, size[0]), CYLINDER: np.array([size[0], size[0], size[1]])}[kind]
        pts.append((CORNERS * half) @ pose[:3, :3].T + pose[:3, 3])
    if not pts:
        return np.zeros((0, 3))
    pts = np.concatenate(pts)
    lim = FRAME_REACH * reach
    pts[:, :2] = np.clip(pts[:, :2], -lim, lim)
    pts[:, 2] = np.clip(pts[:, 2], setup.robot.collision.config.floor_z, lim)
    return pts


def base_yaw_deg(base_pose: np.ndarray) -> float:
    """The base's rotation about the cell's z axis (degrees)."""
    return math.degrees(math.atan2(base_pose[1, 0], base_pose[0, 0]))


class CellView:
    """One robot setup in a headless PyBullet world (base frame = world frame, slot 0).

    Attributes:
        setup: the robot in its cell. world: the PyBullet world (visuals on, no contact ghosts).
        renderer: its camera (aimed by `aim`). width, height: image size (pixels).
    """

    def __init__(self, setup: RobotSetup, width: int, height: int, obstacles: bool = True):
        self.setup = setup
        self.width, self.height = width, height
        floor = float(setup.robot.collision.config.floor_z)
        with quiet_fds():
            self.world = PyBulletWorld([setup.pack], tool=setup.robot.collision.tool, floor_z_m=floor, visuals=True,
                                       contact_queries=False, models={setup.pack.id: setup.robot.collision})
            c = self.world.client
            p.changeVisualShape(self.world.floor, -1, textureUniqueId=floor_texture(c), physicsClientId=c)
        try:
            if obstacles and setup.obstacles.count:
                self.world.set_obstacles_from(0, setup.obstacles)
            self.reach = self.world.reach(0)
            parts = frame_parts(MARKER_AXIS * self.reach, 0.012 * self.reach)
            self.targets = [self.world.shapes.compound_visual(parts, t.tcp_base.double().numpy())
                            for t in setup.targets]
        except BaseException:
            self.world.close()
            raise
        self.renderer = FramedRenderer(self.world, Camera(pitch_deg=PITCH_DEG))
        self._paths: dict[str, int] = {}

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> "CellView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def link_points(self, q: np.ndarray) -> np.ndarray:
        """(L, 3) origins of the robot's links at joints q (n,) (base frame)."""
        w = self.world
        w.set_configuration(0, q)
        return np.stack([w.link_pose(0, name)[:3, 3] for name in w.robot(0).link_index])

    def obstacle_bodies(self) -> set[int]:
        return {ob.body for ob in self.world.slots[0].obstacles if ob.body >= 0 and ob.active}

    def hidden(self, eye: np.ndarray, points: np.ndarray, by_robot: bool) -> int:
        """How many of points (P, 3) are hidden from `eye` (3,): the first hit of a ray stopped
        just short of the point is an obstacle (or, with by_robot, the robot at its current joints)."""
        bodies = self.obstacle_bodies() | ({self.world.robot(0).body} if by_robot else set())
        if not bodies or not len(points):
            return 0
        ends = eye + 0.98 * (points - eye)
        c, count = self.world.client, 0
        for k in range(0, len(points), 1000):  # PyBullet caps the rays of one batch
            hits = p.rayTestBatch(np.repeat(eye[None], len(ends[k:k + 1000]), 0).tolist(), ends[k:k + 1000].tolist(),
                                  physicsClientId=c)
            count += sum(h[0] in bodies for h in hits)
        return count

    def aim(self, frame: "Framing") -> float:
        """Frame the camera on the framing's points and the obstacles near the robot, from the
        candidate yaw that hides the fewest of them: link origins hidden by obstacles, targets and
        TCP path points hidden by obstacles or the robot at each of the framing's poses (ties:
        nearest the preferred yaw). Returns the camera yaw (base frame, degrees)."""
        pad, axis = FRAME_PAD * self.reach, MARKER_AXIS * self.reach
        extent = np.concatenate([cube_corners(frame.links, pad), cube_corners(frame.marks, axis),
                                 _obstacle_points(self.setup, self.reach), np.zeros((1, 3))])
        r = self.renderer
        r.frame_points(extent, margin=FRAME_MARGIN)
        offset = base_yaw_deg(self.setup.base_pose)
        pitch = math.radians(PITCH_DEG)
        eyes = []
        for cell_yaw in YAW_CANDIDATES:
            y = math.radians(cell_yaw - offset)
            eyes.append(r.look_at + r.distance_m * np.array([math.cos(pitch) * math.sin(y),
                                                             -math.cos(pitch) * math.cos(y), -math.sin(pitch)]))
        scores = [self.hidden(eye, frame.links, by_robot=False) for eye in eyes]
        for q in frame.poses:
            self.world.set_configuration(0, q)
            scores = [s + self.hidden(eye, frame.marks, by_robot=True) for s, eye in zip(scores, eyes)]
        n = len(YAW_CANDIDATES)
        best = min(range(n), key=lambda k: (scores[k], min(k, n - k)))
        r.camera.yaw_deg = YAW_CANDIDATES[best] - offset
        self._fit(extent)
        return r.camera.yaw_deg

    def _fit(self, points: np.ndarray, fill: float = 0.92, rounds: int = 3) -> None:
        """Centre points (P, 3) in the image and move the camera along its view line until they
        span `fill` of the image in its tighter direction (a few projection rounds: perspective
        is not linear)."""
        r = self.renderer
        homog = np.concatenate([points, np.ones((len(points), 1))], axis=1)
        half_h = math.tan(math.radians(0.5 * r.camera.fov_deg))
        aspect = self.width / self.height
        for _ in range(rounds):
            view, proj = r.matrices(0, self.width, self.height)
            v = np.asarray(view).reshape(4, 4).T
            clip = homog @ (np.asarray(proj).reshape(4, 4).T @ v).T
            if (clip[:, 3] <= 1e-6).any():
                return
            ndc = clip[:, :2] / clip[:, 3:]
            lo, hi = ndc.min(0), ndc.max(0)
            centre, span = 0.5 * (lo + hi), 0.5 * (hi - lo)
            d = r.distance_m
            r.look_at = r.look_at + v[0, :3] * centre[0] * half_h * aspect * d + v[1, :3] * centre[1] * half_h * d
            r.distance_m = d * max(float(span.max()) / fill, 0.05)

    def show_path(self, name: str | None, tcp_base: np.ndarray | None = None) -> None:
        """Show controller `name`'s TCP path (positions (R, 3), base frame; built on first use)
        as a line and park every other path; None shows none."""
        if name is not None and name not in self._paths:
            self._paths[name] = self._path_body(tcp_base)
        for other, body in self._paths.items():
            if body < 0:
                continue
            z = 0.0 if other == name else PARK_Z
            p.resetBasePositionAndOrientation(body, (0.0, 0.0, z), (0, 0, 0, 1), physicsClientId=self.world.client)

    def _path_body(self, points: np.ndarray) -> int:
        """A visual-only chain of thin boxes through points (R, 3), thinned to `PATH_SEGMENTS`."""
        pts = [points[0]]
        step = max(1, math.ceil((len(points) - 1) / PATH_SEGMENTS))
        for q in list(points[step::step]) + [points[-1]]:
            if np.linalg.norm(q - pts[-1]) > 2e-3:
                pts.append(q)
        t = 0.007 * self.reach
        parts = []
        for a, b in zip(pts[:-1], pts[1:]):
            frame, length = segment_frame(a, b)
            parts.append((BOX, (t, t, 0.5 * length + t), PATH_RGBA, frame))
        if not parts:
            return -1
        return self.world.shapes.compound_visual(parts, np.eye(4))

    def render(self, q: np.ndarray, lines: list[str]) -> np.ndarray:
        """(height, width, 3) uint8 image of the robot at joints q (n,), captioned with lines."""
        self.world.set_configuration(0, q)
        return caption(self.renderer.snapshot(0, self.width, self.height), lines)


def _tcp_base(setup: RobotSetup, c: ControllerResult) -> np.ndarray:
    """(R, 3) TCP positions of a controller's rows in the base frame."""
    inv = np.linalg.inv(setup.base_pose)
    return (np.einsum("ij,rjk->rik", inv, c.tcp_world))[:, :3, 3]


@dataclass
class Framing:
    """What the camera must show: marks (M, 3) targets and TCP path samples, links (L, 3) link
    origins at the poses shown, poses (S, n) those joints (all base frame; points farther than
    `FRAME_REACH` reaches from the base in xy are left out, so an unreachable far target does not
    shrink the robot to a dot)."""

    marks: np.ndarray
    links: np.ndarray
    poses: list[np.ndarray]


def framing(view: CellView, runs: dict[str, ControllerResult], rows: dict[str, list[int]]) -> Framing:
    """The `Framing` of the controllers' runs, showing rows[name] (row indices) of each."""
    setup = view.setup
    marks = [t.tcp_base[:3, 3].double().numpy()[None] for t in setup.targets]
    poses = []
    for name, c in runs.items():
        tcp = _tcp_base(setup, c)
        marks.append(tcp[:: max(1, len(tcp) // 40)])
        poses += [c.rows[i] for i in sorted(set(rows[name]))]
    if not poses:
        poses = [setup.start_q.double().numpy()]
    links = np.concatenate([np.zeros((1, 3))] + [view.link_points(q) for q in poses])
    lim = FRAME_REACH * view.reach

    def near(pts: np.ndarray) -> np.ndarray:
        return pts[np.linalg.norm(pts[:, :2], axis=1) <= lim]

    return Framing(near(np.concatenate(marks)) if marks else np.zeros((0, 3)), near(links), poses)


def compose_grid(tiles: list[list[np.ndarray]], title: str) -> np.ndarray:
    """(TITLE_HEIGHT + rows · h, cols · w, 3) uint8: the tiles (rows of equal-sized images) under a title band."""
    h, w = tiles[0][0].shape[:2]
    cols = max(len(r) for r in tiles)
    out = np.full((TITLE_HEIGHT + len(tiles) * h, cols * w, 3), 255, dtype=np.uint8)
    for i, row in enumerate(tiles):
        for j, img in enumerate(row):
            out[TITLE_HEIGHT + i * h:TITLE_HEIGHT + (i + 1) * h, j * w:(j + 1) * w] = img
    im = Image.fromarray(out)
    draw = ImageDraw.Draw(im)
    draw.text((6, 3), title, fill=(20, 20, 20))
    draw.text((6, 18), LEGEND, fill=(90, 90, 90))
    return np.asarray(im)


def render_cell_grid(view: CellView, runs: dict[str, ControllerResult], robot_id: str) -> np.ndarray:
    """The image of ID-cell.png (see the module docstring); with no controller runs, one tile of
    the start. Aims the view's camera first."""
    setup = view.setup
    shown = moment_targets(len(setup.targets))
    rows = {name: moments(setup, c, shown) for name, c in runs.items()}
    view.aim(framing(view, runs, {name: [m.row for m in ms] for name, ms in rows.items()}))
    tiles = []
    for name, c in runs.items():
        view.show_path(name, _tcp_base(setup, c))
        tiles.append([view.render(c.rows[m.row], [f"{name}: {m.title}", f"t = {c.times[m.row]:.2f} s"
                                                  + (f"  {m.status}" if m.status else "")]) for m in rows[name]])
    if not runs:
        view.show_path(None)
        tiles.append([view.render(setup.start_q.double().numpy(), ["start"])])
    return compose_grid(tiles, f"{robot_id} in the cell (robot base frame)")


def gif_rows(count: int) -> list[int]:
    """Row indices of a GIF of `count` rows: every k-th, the last always, at most `GIF_MAX_FRAMES`."""
    every = max(1, math.ceil((count - 1) / (GIF_MAX_FRAMES - 1))) if count > 1 else 1
    return sorted(set(range(0, count, every)) | {count - 1})


def frame_durations_ms(times: np.ndarray) -> list[int]:
    """Display time (ms) of each GIF frame at times (F,) seconds: until the next frame (at least
    `GIF_MIN_FRAME_MS`, where browsers keep to the timing), the last one `GIF_HOLD_MS`."""
    gaps = np.diff(np.asarray(times, dtype=np.float64)) * 1000.0
    return [int(max(GIF_MIN_FRAME_MS, round(g))) for g in gaps] + [GIF_HOLD_MS]


def write_gif_timed(frames: list[np.ndarray], durations_ms: list[int], path: Path) -> Path:
    """An animated GIF of frames (each (H, W, 3) uint8) with per-frame durations (ms) and one
    palette for all frames (taken from a sample of them: a cell's colours do not change)."""
    sample = np.concatenate(frames[:: max(1, len(frames) // 8)])
    palette = Image.fromarray(sample).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=durations_ms, loop=0)
    return path


def render_gif(view: CellView, name: str, c: ControllerResult, robot_id: str, path: Path) -> Path:
    """ID-CONTROLLER.gif: the controller's rows at `gif_rows`, each shown for the run's real time
    to the next one (see the module docstring), from the view's camera as aimed."""
    rows = gif_rows(len(c.rows))
    view.show_path(name, _tcp_base(view.setup, c))
    frames = [view.render(c.rows[i], [f"{robot_id} / {name}  t = {c.times[i]:.2f} s",
                                      f"step {i}/{len(c.rows) - 1} -> {c.row_targets[i]}"]) for i in rows]
    return write_gif_timed(frames, frame_durations_ms(c.times[rows]), path)


def gif_controller(runs: dict[str, ControllerResult]) -> str | None:
    """The controller a GIF shows: the policy, else the first one (None without runs)."""
    return "policy" if "policy" in runs else next(iter(runs), None)


def snapshot_robot(result: SimulationResult, robot_id: str, figures: Path, gif: bool = False) -> list[str]:
    """Render PNG(s) (and with gif a GIF) of one robot's runs in the cell into `figures`; return
    the file names (relative to figures) for the report to embed.

    Writes figures/ID-cell.png (controllers × moments, see the module docstring) and, with gif,
    figures/ID-CONTROLLER.gif of the policy controller's run (else the first controller's).
    """
    figures = Path(figures)
    robot = result.robots[robot_id]
    setup, runs = robot.setup, robot.controllers
    names = [f"{robot_id}-cell.png"]
    with CellView(setup, TILE_WIDTH, TILE_HEIGHT) as view:
        save_png(render_cell_grid(view, runs, robot_id), figures / names[0])
        name = gif_controller(runs) if gif else None
        if name is not None:
            names.append(f"{robot_id}-{name}.gif")
            render_gif(view, name, runs[name], robot_id, figures / names[-1])
    return names
