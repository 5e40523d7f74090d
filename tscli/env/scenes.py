"""Scene generators (the recipe's `[scenes]` terms): what the obstacles of an episode look like.

`draw_obstacles` is the one entry point. Without a `[scenes]` table every episode gets the
random primitives of `[env.obstacles]` (`sample_obstacles`). With one, each episode draws one
generator by weight:

    random_primitives   the random boxes / spheres / cylinders near the tool path
    table               a table top under the target and one under the start (pick and place);
                        with `on_fraction` / `under_fraction` the target's top lies just under
                        the tool, or just above it (a pick under a table)
    guard               a guard wall across the start → target line with an opening in it
    bin                 a bin around the target: a floor under it and side walls
    fixture             small blocks right next to the target
    shelf               a bookcase around the target: back, sides, top and several boards, the
                        target between two boards, the open front facing the robot
    open_box            a box around the target, open on top or on the side facing the robot
    cage                corner posts and two rings of bars around the target, gaps between them

All sizes are in units of the robot's reach (× reach, like `[env.obstacles]` with
`scale_by_reach`). A generator proposes candidate boxes per episode; a candidate closer than
`env.obstacles.clearance_m` to the body at the start or at the target configuration is
dropped (as for random primitives), and the first K = `env.obstacles.max_count` kept fill the
slots (a generator lists its most telling boxes first: the shelf's back, sides and the boards
next to the target before the others). "Facing the robot" is the horizontal direction from the
base (the origin) to the target, turned by up to ±20°. Every generator draws for every episode of a reset batch (the choice only selects), so
an episode's numbers do not depend on the other episodes' choices (`env.episode_seeds`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import torch

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Obstacles
from tscli.env.config import ObstacleConfig
from tscli.env.episode_random import SceneDraws
from tscli.env.robot_runtime import RobotRuntime
from tscli.env.target_pool import as_draws
from tscli.kinematics.rotations import quat_to_matrix

KIND_CODES = {"box": BOX, "sphere": SPHERE, "cylinder": CYLINDER}


@dataclass
class SceneWeight:
    """weight: relative probability of the generator per episode (> 0)."""

    weight: float = 1.0

    def problems(self) -> list[tuple[str, str, str]]:
        if not self.weight > 0:
            return [("weight", f"= {self.weight} must be > 0", "give a positive weight, or leave the term out")]
        return []


@dataclass
class RandomPrimitivesParams(SceneWeight):
    """max_count: most random primitives of an episode (≤ env.obstacles.max_count); the rest of
    `[env.obstacles]` (kinds, sizes, min_count) as written."""

    max_count: int = 3

    def problems(self) -> list[tuple[str, str, str]]:
        out = super().problems()
        if self.max_count < 0:
            out.append(("max_count", f"= {self.max_count} must be ≥ 0", "e.g. 3"))
        return out


@dataclass
class TableParams(SceneWeight):
    """on_fraction: the share of episodes whose target's table top lies 1–6 cm (× reach) under
    the tool itself (not under the body's lowest point: the top is dropped where it touches the
    arm). under_fraction: the share whose target's top lies over the tool, its underside 3–10 cm
    (× reach) above it, the arm reaching under it. The rest: under the body's lowest point.
    With both 0 (the default) nothing more is drawn, so older recipes keep their scenes."""

    on_fraction: float = 0.0
    under_fraction: float = 0.0

    def problems(self) -> list[tuple[str, str, str]]:
        out = super().problems()
        for key in ("on_fraction", "under_fraction"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                out.append((key, f"= {getattr(self, key)} must be in [0, 1]", "e.g. 0.3"))
        if self.on_fraction + self.under_fraction > 1.0:
            out.append(("under_fraction", f"+ on_fraction = {self.on_fraction + self.under_fraction} exceeds 1",
                        "make the two shares add up to at most 1"))
        return out


@dataclass
class EpisodeScene:
    """What the generators see of the episodes being reset (all leading dimension B).

    Attributes:
        robot: the robot. start_q, target_q: (B, n). start, target: (B, 4, 4) tool poses.
        clearance_m: candidates closer than this to the body at start or target are dropped.
        slots: K, obstacle slots to fill.
    """

    robot: RobotRuntime
    start_q: torch.Tensor
    target_q: torch.Tensor
    start: torch.Tensor
    target: torch.Tensor
    clearance_m: float
    slots: int


def _boxes(centre: torch.Tensor, half: torch.Tensor, yaw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Box poses (..., 4, 4) rotated by yaw about z, and their half extents (..., 3)."""
    pose = torch.zeros(centre.shape[:-1] + (4, 4))
    c, s = torch.cos(yaw), torch.sin(yaw)
    pose[..., 0, 0], pose[..., 0, 1], pose[..., 1, 0], pose[..., 1, 1] = c, -s, s, c
    pose[..., 2, 2] = 1.0
    pose[..., 3, 3] = 1.0
    pose[..., :3, 3] = centre
    return pose, half


def _uniform(draws: SceneDraws, rows: torch.Tensor, lo: float, hi: float, *shape: int) -> torch.Tensor:
    return lo + (hi - lo) * draws.rand(rows, *shape)


def lowest_points(scene: EpisodeScene) -> torch.Tensor:
    """(B, 2) the height of the body's lowest point (links that can move, and the tool) at the
    target and at the start configuration."""
    B = scene.start_q.shape[0]
    report, _ = scene.robot.check(torch.cat([scene.target_q, scene.start_q]), None)
    floor = scene.robot.collision.config.floor_z or 0.0
    return (floor + report.min_floor_distance).reshape(2, B).T


def hand_heights(scene: EpisodeScene, near: float = 0.2) -> torch.Tensor:
    """(B, 2) the lowest and highest point of the hand at the target configuration: the capsule
    ends (± radius) of the tool and of the links within `near` × reach of the tool frame."""
    m = scene.robot.collision
    poses = scene.robot.kinematics.link_poses(scene.target_q)  # (B, L, 4, 4)
    frame = poses[:, m.capsule_link]  # (B, C, 4, 4)
    ends = torch.stack([m.capsule_p0, m.capsule_p1], 1).to(frame.dtype)  # (C, 2, 3)
    points = (frame[:, :, None, :3, :3] @ ends[None, ..., None])[..., 0] + frame[:, :, None, :3, 3]  # (B, C, 2, 3)
    tool = scene.target[:, None, None, :3, 3]
    hand = (points - tool).norm(dim=-1) <= near * scene.robot.reach
    hand[:, m.num_robot_capsules:] = True
    r = m.capsule_radius.to(frame.dtype)[None, :, None]
    z = points[..., 2]
    lo = torch.where(hand, z - r, torch.full_like(z, float("inf"))).flatten(1).amin(1)
    hi = torch.where(hand, z + r, torch.full_like(z, -float("inf"))).flatten(1).amax(1)
    tz = scene.target[:, 2, 3]
    return torch.stack([torch.minimum(lo, tz), torch.maximum(hi, tz)], -1)


def table(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor, params: TableParams | None = None
          ) -> tuple[torch.Tensor, torch.Tensor]:
    """Two table tops: one under the body at the target and one under it at the start, their tops
    1–6 cm (× reach) below the body's lowest point there, 20–60 cm wide, 4–30 cm thick, shifted up
    to 15 cm from the tool, any yaw. With `params.on_fraction` / `under_fraction` the target's top
    lies instead 1–6 cm under the tool, or its underside 3–10 cm above the tool (see
    `TableParams`). (B, 2) poses and halves."""
    s = scene.robot.reach
    tool = torch.stack([scene.target[:, :3, 3], scene.start[:, :3, 3]], dim=1)  # (B, 2, 3)
    gap = _uniform(draws, rows, 0.01, 0.06, 2) * s
    half = torch.cat([_uniform(draws, rows, 0.10, 0.30, 2, 2) * s, _uniform(draws, rows, 0.02, 0.15, 2, 1) * s], -1)
    shift = _uniform(draws, rows, -0.15, 0.15, 2, 2) * s
    top = lowest_points(scene) - gap
    centre = torch.cat([tool[..., :2] + shift, top[..., None] - half[..., 2:]], -1)
    if params is not None and params.on_fraction + params.under_fraction > 0:
        # drawn only then: the scenes of recipes without these shares stay those of their seed
        mode = draws.rand(rows, 1)[:, 0]
        on = mode < params.on_fraction
        under = (mode >= params.on_fraction) & (mode < params.on_fraction + params.under_fraction)
        above_gap = _uniform(draws, rows, 0.03, 0.10, 1)[:, 0] * s
        z_tool = tool[:, 0, 2]
        centre[on, 0, 2] = (z_tool - gap[:, 0] - half[:, 0, 2])[on]
        centre[under, 0, 2] = (z_tool + above_gap + half[:, 0, 2])[under]
    return _boxes(centre, half, _uniform(draws, rows, 0.0, math.pi, 2))


def _facing_frame(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(B,) yaw of a furniture frame whose x axis points from the base to the target (turned by
    up to ±20°): its −x face is the one facing the robot. And (B, 2) that x axis and (B, 2) its y axis."""
    t = scene.target[:, :2, 3]
    yaw = torch.atan2(t[:, 1], t[:, 0]) + _uniform(draws, rows, -math.radians(20), math.radians(20), 1)[:, 0]
    return yaw, torch.stack([torch.cos(yaw), torch.sin(yaw)], -1), torch.stack([-torch.sin(yaw), torch.cos(yaw)], -1)


def _place(origin: torch.Tensor, ex: torch.Tensor, ey: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """World centres (B, C, 3) of local offsets (B, C, 3) in the frame at origin (B, 3) with horizontal
    axes ex, ey (B, 2) and z up."""
    xy = origin[:, None, :2] + local[..., :1] * ex[:, None] + local[..., 1:2] * ey[:, None]
    return torch.cat([xy, origin[:, None, 2:3] + local[..., 2:3]], -1)


def shelf(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor
          ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A bookcase standing on the floor with its open front facing the robot: depth 24–50 cm,
    width 50–100 cm, panels 1–2 cm thick (all × reach). The target lies inside it, between two
    boards: the board under it 0–8 cm (× reach) below the hand's lowest point plus the clearance,
    the one over it 2–12 cm above the hand's highest point plus the clearance (`hand_heights`);
    further boards at that pitch, two below and one above (the top), those under the floor left out.
    Back and sides reach from the floor to the top. The target sits 20–80 % of the depth in and
    within the middle 70 % of the width. Candidates in order: back, two sides, the board under
    the target, the one over it, the top, the two lower boards. (B, 8) poses, halves and whether
    each box exists."""
    s = scene.robot.reach
    floor = scene.robot.collision.config.floor_z or 0.0
    tool = scene.target[:, :3, 3]
    yaw, ex, ey = _facing_frame(scene, draws, rows)
    depth = _uniform(draws, rows, 0.12, 0.25, 1)[:, 0] * s  # half depth
    width = _uniform(draws, rows, 0.25, 0.50, 1)[:, 0] * s  # half width
    t = _uniform(draws, rows, 0.005, 0.01, 1)[:, 0] * s  # half thickness
    inward = _uniform(draws, rows, 0.2, 0.8, 1)[:, 0] * 2 * depth  # target's depth behind the front
    across = _uniform(draws, rows, -0.7, 0.7, 1)[:, 0] * width
    hand = hand_heights(scene)
    below = tool[:, 2] - hand[:, 0] + scene.clearance_m + _uniform(draws, rows, 0.0, 0.08, 1)[:, 0] * s
    above = hand[:, 1] - tool[:, 2] + scene.clearance_m + _uniform(draws, rows, 0.02, 0.12, 1)[:, 0] * s
    pitch = below + above + 2 * t
    # shelf frame: origin on the floor under the shelf's centre
    origin = torch.stack([tool[:, 0], tool[:, 1], torch.full_like(depth, floor)], -1)
    origin[:, :2] += (depth - inward)[:, None] * ex - across[:, None] * ey
    z_under, z_over = tool[:, 2] - floor - below - t, tool[:, 2] - floor + above + t
    z_top = z_over + pitch
    boards = torch.stack([z_under, z_over, z_top, z_under - pitch, z_under - 2 * pitch], 1)  # (B, 5)
    height = z_top + t  # back and sides: floor to the top's upper face
    zero = torch.zeros_like(depth)
    local = torch.stack([torch.stack([depth + t, zero, height / 2], -1),
                         torch.stack([zero, width + t, height / 2], -1),
                         torch.stack([zero, -(width + t), height / 2], -1)], 1)
    local = torch.cat([local, torch.stack([zero[:, None].expand(-1, 5), zero[:, None].expand(-1, 5), boards], -1)], 1)
    half = torch.cat([torch.stack([t, width + 2 * t, height / 2], -1)[:, None],
                      torch.stack([depth, t, height / 2], -1)[:, None].expand(-1, 2, -1),
                      torch.stack([depth, width, t], -1)[:, None].expand(-1, 5, -1)], 1)
    exists = torch.cat([(height > 0)[:, None].expand(-1, 3), boards - t[:, None] > 0], 1)  # boards above the floor
    pose, half = _boxes(_place(origin, ex, ey, local), half, yaw[:, None].expand(-1, 8))
    return pose, half, exists


def open_box(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A box around the target, walls 1–2 cm thick (× reach), open on top (half the episodes) or
    on the side facing the robot. Its floor lies 0–8 cm below the hand's lowest point plus the
    clearance (`hand_heights`); an open-top box's walls rise 0–20 cm above the tool, a side-open
    box's lid lies 2–12 cm above the hand's highest point plus the clearance. Inner half size
    12–30 cm along both horizontal axes, the tool within the middle 60 %. Candidates in order:
    floor, back, two sides, the front (absent when open), the lid (absent when open). (B, 6)
    poses, halves and whether each box exists."""
    s = scene.robot.reach
    tool = scene.target[:, :3, 3]
    yaw, ex, ey = _facing_frame(scene, draws, rows)
    inner_xy = _uniform(draws, rows, 0.12, 0.30, 2) * s
    t = _uniform(draws, rows, 0.005, 0.01, 1)[:, 0] * s
    open_top = draws.rand(rows, 1)[:, 0] < 0.5
    offset = _uniform(draws, rows, -0.6, 0.6, 2) * inner_xy
    hand = hand_heights(scene)
    bottom = hand[:, 0] - scene.clearance_m - _uniform(draws, rows, 0.0, 0.08, 1)[:, 0] * s
    lid = hand[:, 1] + scene.clearance_m + _uniform(draws, rows, 0.02, 0.12, 1)[:, 0] * s
    rim = tool[:, 2] + _uniform(draws, rows, 0.0, 0.20, 1)[:, 0] * s
    top = torch.where(open_top, rim, lid)
    c = (top - bottom) / 2  # inner half height
    origin = torch.cat([tool[:, :2] - offset[:, :1] * ex - offset[:, 1:2] * ey, ((top + bottom) / 2)[:, None]], -1)
    a, b = inner_xy.unbind(-1)
    zero = torch.zeros_like(a)
    local = torch.stack([torch.stack([zero, zero, -(c + t)], -1), torch.stack([a + t, zero, zero], -1),
                         torch.stack([zero, b + t, zero], -1), torch.stack([zero, -(b + t), zero], -1),
                         torch.stack([-(a + t), zero, zero], -1), torch.stack([zero, zero, c + t], -1)], 1)
    half = torch.stack([torch.stack([a + 2 * t, b + 2 * t, t], -1), torch.stack([t, b + 2 * t, c], -1),
                        torch.stack([a + 2 * t, t, c], -1), torch.stack([a + 2 * t, t, c], -1),
                        torch.stack([t, b + 2 * t, c], -1), torch.stack([a + 2 * t, b + 2 * t, t], -1)], 1)
    exists = torch.ones(len(rows), 6, dtype=torch.bool)
    exists[:, 4] = open_top
    exists[:, 5] = ~open_top
    pose, half = _boxes(_place(origin, ex, ey, local), half, yaw[:, None].expand(-1, 6))
    return pose, half, exists


def cage(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A cage around the target: four corner posts (half thickness 1–2.5 cm × reach) on a
    rectangle of half size 15–35 cm, from 10–30 cm below the tool to 10–30 cm above it, a ring
    of four bars joining their tops and a second ring 0–40 % of the way up, any yaw; the gaps
    between posts and bars are the ways in. The tool lies within the middle 60 % of the
    rectangle. Candidates in order: posts, top bars, middle bars. (B, 12) poses and halves."""
    s = scene.robot.reach
    tool = scene.target[:, :3, 3]
    yaw = _uniform(draws, rows, 0.0, math.pi, 1)[:, 0]
    ex, ey = torch.stack([torch.cos(yaw), torch.sin(yaw)], -1), torch.stack([-torch.sin(yaw), torch.cos(yaw)], -1)
    size = _uniform(draws, rows, 0.15, 0.35, 2) * s
    t = _uniform(draws, rows, 0.01, 0.025, 1)[:, 0] * s
    low, high = _uniform(draws, rows, 0.10, 0.30, 1)[:, 0] * s, _uniform(draws, rows, 0.10, 0.30, 1)[:, 0] * s
    middle = _uniform(draws, rows, 0.0, 0.4, 1)[:, 0]
    offset = _uniform(draws, rows, -0.6, 0.6, 2) * size
    origin = torch.cat([tool[:, :2] - offset[:, :1] * ex - offset[:, 1:2] * ey, (tool[:, 2] - low)[:, None]], -1)
    a, b = size.unbind(-1)
    h = low + high
    sx, sy = torch.tensor([1.0, -1.0, -1.0, 1.0]), torch.tensor([1.0, 1.0, -1.0, -1.0])
    posts = torch.stack([a[:, None] * sx, b[:, None] * sy, (h / 2)[:, None].expand(-1, 4)], -1)
    post_half = torch.stack([t, t, h / 2], -1)[:, None].expand(-1, 4, -1)
    zero = torch.zeros_like(a)

    def ring(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        centres = torch.stack([torch.stack([a, zero, z], -1), torch.stack([zero, b, z], -1),
                               torch.stack([-a, zero, z], -1), torch.stack([zero, -b, z], -1)], 1)
        halves = torch.stack([torch.stack([t, b, t], -1), torch.stack([a, t, t], -1),
                              torch.stack([t, b, t], -1), torch.stack([a, t, t], -1)], 1)
        return centres, halves

    top, top_half = ring(h - t)
    mid, mid_half = ring(t + middle * (h - 2 * t))
    local = torch.cat([posts, top, mid], 1)
    return _boxes(_place(origin, ex, ey, local), torch.cat([post_half, top_half, mid_half], 1), yaw[:, None].expand(-1, 12))


def guard(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A guard wall 2–5 cm thick across the start → target line at 35–65 % of the way, normal to
    the line's horizontal direction, with a rectangular opening (half size 8–20 cm) near the line
    (offset up to 8 cm): four panels (left, right, below, above the opening), each reaching
    10–35 cm past it. (B, 4) poses and halves."""
    s = scene.robot.reach
    a, b = scene.start[:, :3, 3], scene.target[:, :3, 3]
    u = _uniform(draws, rows, 0.35, 0.65, 1)
    point = a + u * (b - a) + _uniform(draws, rows, -0.08, 0.08, 3) * s
    d = (b - a)[:, :2]
    yaw = torch.atan2(d[:, 1], d[:, 0]) + math.pi / 2  # wall's x axis along the wall, y across the line
    open_w, open_h = _uniform(draws, rows, 0.08, 0.20, 1) * s, _uniform(draws, rows, 0.08, 0.20, 1) * s
    reach = _uniform(draws, rows, 0.10, 0.35, 4) * s
    thick = _uniform(draws, rows, 0.01, 0.025, 1) * s
    # panel centres in the wall frame (x along the wall, z up) and half extents
    side_half_x = reach[:, :2] / 2
    side_half_z = open_h + reach[:, 2:3]
    cx = torch.stack([-(open_w[:, 0] + side_half_x[:, 0]), open_w[:, 0] + side_half_x[:, 1],
                      torch.zeros_like(u[:, 0]), torch.zeros_like(u[:, 0])], 1)
    cz = torch.stack([torch.zeros_like(u[:, 0]), torch.zeros_like(u[:, 0]),
                      -(open_h[:, 0] + reach[:, 2] / 2), open_h[:, 0] + reach[:, 3] / 2], 1)
    hx = torch.stack([side_half_x[:, 0], side_half_x[:, 1], open_w[:, 0], open_w[:, 0]], 1)
    hz = torch.stack([side_half_z[:, 0], side_half_z[:, 0], reach[:, 2] / 2, reach[:, 3] / 2], 1)
    c, sn = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    centre = torch.stack([point[:, :1] + c * cx, point[:, 1:2] + sn * cx, point[:, 2:3] + cz], -1)
    half = torch.stack([hx, thick.expand(-1, 4), hz], -1)
    return _boxes(centre, half, yaw[:, None].expand(-1, 4))


def bin_walls(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A bin around the target: a floor 2–8 cm (× reach) below the tool, four walls 6–15 cm away
    (1.5 cm thick) rising 0–10 cm above the tool, any yaw. (B, 5) poses and halves."""
    s = scene.robot.reach
    tool = scene.target[:, :3, 3]
    gap = _uniform(draws, rows, 0.02, 0.08, 1) * s
    inner = _uniform(draws, rows, 0.06, 0.15, 2) * s  # half inner size along the bin's x, y
    rise = _uniform(draws, rows, 0.0, 0.10, 1) * s
    yaw = _uniform(draws, rows, 0.0, math.pi, 1)
    t = 0.0075 * s
    bottom = tool[:, 2:3] - gap
    top = tool[:, 2:3] + rise
    wall_half_z = (top - bottom) / 2
    zero = torch.zeros_like(gap)
    # local offsets (x, y) of floor and walls, and half extents
    lx = torch.cat([zero, inner[:, :1] + t, -(inner[:, :1] + t), zero, zero], 1)
    ly = torch.cat([zero, zero, zero, inner[:, 1:] + t, -(inner[:, 1:] + t)], 1)
    hz_floor = torch.full_like(gap, t)
    cz = torch.cat([bottom - t, ((bottom + top) / 2).expand(-1, 4)], 1)
    hx = torch.cat([inner[:, :1] + 2 * t, torch.full_like(gap, t).expand(-1, 2), (inner[:, :1] + 2 * t).expand(-1, 2)], 1)
    hy = torch.cat([inner[:, 1:] + 2 * t, (inner[:, 1:] + 2 * t).expand(-1, 2), torch.full_like(gap, t).expand(-1, 2)], 1)
    hz = torch.cat([hz_floor, wall_half_z.expand(-1, 4)], 1)
    c, sn = torch.cos(yaw), torch.sin(yaw)
    centre = torch.stack([tool[:, :1] + c * lx - sn * ly, tool[:, 1:2] + sn * lx + c * ly, cz], -1)
    return _boxes(centre, torch.stack([hx, hy, hz], -1), yaw.expand(-1, 5))


def fixture(scene: EpisodeScene, draws: SceneDraws, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Six candidate small blocks (half size 2–5 cm × reach) 6–20 cm from the target, any
    direction, any yaw (those touching the body at start or target are dropped). (B, 6) poses
    and halves."""
    s = scene.robot.reach
    direction = draws.randn(rows, 6, 3)
    direction = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    centre = scene.target[:, None, :3, 3] + direction * _uniform(draws, rows, 0.06, 0.20, 6, 1) * s
    return _boxes(centre, _uniform(draws, rows, 0.02, 0.05, 6, 3) * s, _uniform(draws, rows, 0.0, math.pi, 6))


def clear_candidates(scene: EpisodeScene, pose: torch.Tensor, half: torch.Tensor) -> torch.Tensor:
    """(B, C) bool: candidate boxes (B, C) at least `clearance_m` from the body at start and target."""
    B, C = pose.shape[:2]
    M = B * C
    candidates = Obstacles(kind=torch.full((M, 1), BOX), pose=pose.reshape(M, 1, 4, 4), size=half.reshape(M, 1, 3),
                           valid=torch.ones(M, 1, dtype=torch.bool))
    q = torch.cat([scene.start_q.repeat_interleave(C, 0), scene.target_q.repeat_interleave(C, 0)])
    report, _ = scene.robot.check(q, candidates.repeat(2), scene=True)
    ok = report.obstacle_clearance[:, 0] >= scene.clearance_m
    return (ok[:M] & ok[M:]).reshape(B, C)


def fill_slots(pose: torch.Tensor, half: torch.Tensor, keep: torch.Tensor, slots: int) -> Obstacles:
    """The first `slots` kept candidates (B, C) of each episode as Obstacles (B, K)."""
    B, C = keep.shape
    order = torch.argsort((~keep).to(torch.int8), dim=1, stable=True)[:, :slots]
    pad = slots - order.shape[1]
    take = lambda t: torch.gather(t, 1, order.view(B, -1, *([1] * (t.dim() - 2))).expand(-1, -1, *t.shape[2:]))
    pose_k, half_k, valid = take(pose), take(half), torch.gather(keep, 1, order)
    if pad > 0:
        pose_k = torch.cat([pose_k, torch.eye(4).expand(B, pad, 4, 4)], 1)
        half_k = torch.cat([half_k, torch.zeros(B, pad, 3)], 1)
        valid = torch.cat([valid, torch.zeros(B, pad, dtype=torch.bool)], 1)
    return Obstacles(kind=torch.full((B, slots), BOX), pose=pose_k, size=half_k, valid=valid)


def _random_rotations(gaussian: torch.Tensor) -> torch.Tensor:
    """Uniformly random rotation matrices (count, 3, 3) from Gaussian quaternions (count, 4), normalised."""
    return quat_to_matrix(gaussian)


def sample_obstacles(robot: RobotRuntime, start_q: torch.Tensor, target_q: torch.Tensor, start_tool: torch.Tensor,
                     target_tool: torch.Tensor, cfg: ObstacleConfig, generator: torch.Generator | SceneDraws,
                     slots: int | None = None, tries: int = 8) -> Obstacles:
    """Obstacles for `B` episodes: K slots, `min_count..max_count` used, clear of start and target.

    Candidates are placed near the straight tool path start → target (where they matter), with
    a random lateral offset; a candidate closer than `cfg.clearance_m` to the robot or tool at
    the start or target configuration is rejected; a slot with no valid candidate stays empty.

    Args:
        start_q, target_q: (B, n). start_tool, target_tool: (B, 3) tool positions.
        generator: a torch.Generator, or `SceneDraws` with one row per episode (see `draw_episodes`).
        slots: K of the returned batch (default cfg.max_count); slots beyond max_count stay empty.
    """
    B, K = start_q.shape[0], cfg.max_count if slots is None else slots
    if K == 0:
        return Obstacles.empty(B)
    draws, rows = as_draws(generator), torch.arange(B)
    scale = robot.reach if cfg.scale_by_reach else 1.0
    kinds = torch.tensor([KIND_CODES[k] for k in cfg.kinds])
    M = B * K * tries
    kind = kinds[draws.randint(0, len(kinds), rows, K * tries).reshape(M)]
    size = (cfg.size_min_m + (cfg.size_max_m - cfg.size_min_m) * draws.rand(rows, K * tries, 3).reshape(M, 3)) * scale
    size[kind == SPHERE, 1:] = 0.0
    size[kind == CYLINDER, 2] = 0.0
    u = draws.rand(rows, K * tries, 1).reshape(M, 1)
    a = start_tool.repeat_interleave(K * tries, 0)
    b = target_tool.repeat_interleave(K * tries, 0)
    centre = a + u * (b - a) + 0.25 * robot.reach * draws.randn(rows, K * tries, 3).reshape(M, 3)
    centre[:, 2] = centre[:, 2].clamp_min(robot.workspace_lo[2] + size[:, 0])
    pose = torch.eye(4).repeat(M, 1, 1)
    pose[:, :3, :3] = _random_rotations(draws.randn(rows, K * tries, 4).reshape(M, 4))
    pose[:, :3, 3] = centre
    candidates = Obstacles(kind=kind[:, None], pose=pose[:, None], size=size[:, None],
                           valid=torch.ones(M, 1, dtype=torch.bool))
    # start and target configurations in one call (per-call overhead dominates these batches)
    q = torch.cat([start_q.repeat_interleave(K * tries, 0), target_q.repeat_interleave(K * tries, 0)])
    report, _ = robot.check(q, candidates.repeat(2), scene=True)
    # distance from the whole body (links and tool) to the candidate; not min_tool_distance, which
    # also holds the tool's distance to its own arm (under 3 cm on every UR5e configuration)
    ok = report.obstacle_clearance[:, 0] >= cfg.clearance_m
    clear = (ok[:M] & ok[M:]).reshape(B, K, tries)
    first = torch.where(clear.any(-1), clear.float().argmax(-1), torch.zeros(B, K, dtype=torch.long))
    pick = (torch.arange(B * K) * tries + first.reshape(-1))
    most = min(cfg.max_count, K)
    count = draws.randint(min(cfg.min_count, most), most + 1, rows, 1)
    used = (torch.arange(K)[None] < count) & clear.any(-1)
    return Obstacles(kind=kind[pick].reshape(B, K), pose=pose[pick].reshape(B, K, 4, 4),
                     size=size[pick].reshape(B, K, 3), valid=used)


def random_primitives(scene: EpisodeScene, draws: SceneDraws, params: RandomPrimitivesParams,
                      obstacle_cfg: ObstacleConfig) -> Obstacles:
    """The `[env.obstacles]` primitives with at most `params.max_count` of them (B, K)."""
    cfg = dataclasses.replace(obstacle_cfg, max_count=min(params.max_count, scene.slots),
                              min_count=min(obstacle_cfg.min_count, params.max_count))
    return sample_obstacles(scene.robot, scene.start_q, scene.target_q, scene.start[:, :3, 3], scene.target[:, :3, 3],
                            cfg, draws, slots=scene.slots)


def candidate_boxes(generate: Callable[..., tuple[torch.Tensor, ...]], with_params: bool = False):
    """A generator of candidate boxes as a scene term: the first K candidates that keep their
    clearance. `generate(scene, draws, rows[, params])` returns poses and halves (B, C), and
    optionally (B, C) bool: whether each candidate exists in that episode."""

    def obstacles(scene: EpisodeScene, draws: SceneDraws, params: SceneWeight, obstacle_cfg: ObstacleConfig) -> Obstacles:
        rows = torch.arange(scene.start_q.shape[0])
        out = generate(scene, draws, rows, params) if with_params else generate(scene, draws, rows)
        pose, half = out[:2]
        keep = clear_candidates(scene, pose, half)
        if len(out) == 3:
            keep = keep & out[2]
        return fill_slots(pose, half, keep, scene.slots)

    obstacles.__name__ = generate.__name__
    return obstacles


@dataclass(frozen=True)
class SceneTerm:
    """A generator (scene, draws, params, [env.obstacles]) → the episodes' obstacles (B, K), and its
    parameter dataclass."""

    obstacles: Callable[..., Obstacles]
    params: type = SceneWeight


SCENE_TERMS: dict[str, SceneTerm] = {
    "random_primitives": SceneTerm(random_primitives, RandomPrimitivesParams),
    "table": SceneTerm(candidate_boxes(table, with_params=True), TableParams),
    "guard": SceneTerm(candidate_boxes(guard)),
    "bin": SceneTerm(candidate_boxes(bin_walls)),
    "fixture": SceneTerm(candidate_boxes(fixture)),
    "shelf": SceneTerm(candidate_boxes(shelf)),
    "open_box": SceneTerm(candidate_boxes(open_box)),
    "cage": SceneTerm(candidate_boxes(cage)),
}
"""Term name → generator, in the order the episode's choice is drawn over."""


def draw_obstacles(scene: EpisodeScene, terms: dict, obstacle_cfg: ObstacleConfig,
                   draws: torch.Generator | SceneDraws) -> Obstacles:
    """Obstacles (B, K) of the episodes: the `[env.obstacles]` primitives when `terms` is empty,
    else one generator per episode, drawn by weight (see the module docstring)."""
    if not terms:
        return sample_obstacles(scene.robot, scene.start_q, scene.target_q, scene.start[:, :3, 3],
                                scene.target[:, :3, 3], obstacle_cfg, draws, slots=scene.slots)
    draws = as_draws(draws)
    B = scene.start_q.shape[0]
    rows = torch.arange(B)
    names = [name for name in SCENE_TERMS if name in terms]
    weights = torch.tensor([terms[name].weight for name in names], dtype=torch.float64)
    edges = torch.cumsum(weights / weights.sum(), 0)
    choice = torch.searchsorted(edges, draws.rand(rows, 1).double()[:, 0].clamp(max=1 - 1e-12), right=True)
    out = Obstacles(torch.zeros(B, scene.slots, dtype=torch.long), torch.eye(4).repeat(B, scene.slots, 1, 1),
                    torch.zeros(B, scene.slots, 3), torch.zeros(B, scene.slots, dtype=torch.bool))
    for k, name in enumerate(names):
        got = SCENE_TERMS[name].obstacles(scene, draws, terms[name], obstacle_cfg)
        pick = choice == k
        for field in ("kind", "pose", "size", "valid"):
            getattr(out, field)[pick] = getattr(got, field)[pick].to(getattr(out, field).dtype)
    return out
