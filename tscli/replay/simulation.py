"""OUT/replay.html of `taskspace simulate`: the whole run in one interactive 3-D file.

    html = simulation_replay(result, clearance_m=0.01)

The scene (cell frame, z up): the floor; the cell's obstacles (red, translucent; a mesh obstacle
as its mesh, with the enclosing boxes the checker uses in a hidden `checked_boxes` node); every
target as a small RGB frame with its name; and per robot × controller a node
`robots/ROBOT/CONTROLLER` holding the robot at its placement (the pack's visual meshes,
`tscli.replay.meshes`), its tool (orange), its name on the tool, and the TCP trace (a line in the
controller's colour, `CONTROLLER_RGB`). Every step the checker flagged is marked on the trace and
with a dot: red (`BLOCKED_RGB`) where the edge into it passes a blocked state (collision, floor,
joint limits), magenta (`NEAR_RGB`) where the clearance to the obstacles fell below `clearance_m`;
the robot itself turns that colour while it is at such a step.

Time is the simulation's: each run's rows play at their `times`, all runs side by side from 0,
a run that has ended holding its last pose; at most `MAX_FRAMES` frames (a frame every control
period, or coarser for long runs), then `HOLD_S` on the end. Each robot's first controller is
shown when the file opens, the others hidden: the viewer's scene tree shows and hides any node.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from tscli.replay.meshes import decimate, link_visuals, primitive_mesh
from tscli.replay.scene import Recording, rgb255

CLEARANCE_FLAG_M = 0.01
"""Default clearance (m) below which a step is flagged (magenta)."""
MAX_FRAMES = 600
HOLD_S = 1.0
CONTROLLER_RGB = {"policy": (31, 119, 180), "joint_path": (255, 127, 14), "planner": (44, 160, 44)}
"""Trace colours, as in the report's charts (matplotlib's C0, C1, C2)."""
OTHER_RGB = (148, 103, 189)
BLOCKED_RGB = (230, 0, 0)
NEAR_RGB = (220, 0, 220)
MAX_OBSTACLE_FACES = 20000
VIEW_YAW_DEG, VIEW_PITCH_DEG = 40.0, -24.0
"""The camera's direction (as the report's snapshots: from (sin yaw, -cos yaw), looking down)."""


def step_flags(blocked: np.ndarray, clearance: np.ndarray, clearance_m: float) -> np.ndarray:
    """(R,) int8 per row: 2 blocked, 1 clearance below `clearance_m` (not blocked), 0 neither."""
    blocked = np.asarray(blocked, dtype=bool)
    near = np.asarray(clearance, dtype=np.float64) < clearance_m
    return np.where(blocked, 2, np.where(near, 1, 0)).astype(np.int8)


def flag_rgb(flag: int):
    return BLOCKED_RGB if flag == 2 else NEAR_RGB if flag == 1 else None


def frame_times(end_s: float, period_s: float, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """(F,) frame times 0 .. end_s: one per `period_s`, fewer (evenly spaced) past `max_frames`."""
    if end_s <= 0:
        return np.zeros(1)
    dt = max(period_s, end_s / max(1, max_frames - 1))
    count = int(math.ceil(end_s / dt - 1e-9))
    return np.minimum(np.arange(count + 1) * dt, end_s)


def rows_at(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the row shown at each time t (F,): the last row whose time is ≤ t."""
    return np.clip(np.searchsorted(np.asarray(times), t, side="right") - 1, 0, len(times) - 1)


def trace_segments(points: np.ndarray, flags: np.ndarray, rgb) -> tuple[np.ndarray, np.ndarray]:
    """Line segments (R - 1, 2, 3) through TCP points (R, 3), each coloured (R - 1, 2, 3) by the
    flag of the row it ends at (else `rgb`)."""
    seg = np.stack([points[:-1], points[1:]], axis=1)
    colors = np.tile(np.array(rgb, dtype=np.uint8), (len(seg), 2, 1))
    for flag, c in ((1, NEAR_RGB), (2, BLOCKED_RGB)):
        colors[flags[1:] == flag] = c
    return seg, colors


def view(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and look-at point that show points (P, 3) from `VIEW_YAW_DEG`, `VIEW_PITCH_DEG`."""
    lo, hi = points.min(0), points.max(0)
    centre = 0.5 * (lo + hi)
    radius = max(0.3, 0.5 * float(np.linalg.norm(hi - lo)))
    yaw, pitch = math.radians(VIEW_YAW_DEG), math.radians(VIEW_PITCH_DEG)
    direction = np.array([math.cos(pitch) * math.sin(yaw), -math.cos(pitch) * math.cos(yaw), -math.sin(pitch)])
    return centre + 2.0 * radius * direction, centre


def _obstacles(rec: Recording, process) -> list[np.ndarray]:
    """Draw the process's obstacles; their corner points (cell frame) for the view."""
    from tscli.collision.obstacles import BOX, CYLINDER, SPHERE
    from tscli.simulate.cell import entry_primitives, pose_matrix

    kinds = {"box": BOX, "sphere": SPHERE, "cylinder": CYLINDER}
    corners = []
    for entry in process.obstacles:
        prims = entry_primitives(entry)
        path = f"cell/obstacles/{entry.name}"
        if entry.shape == "mesh":
            import trimesh

            mesh = decimate(trimesh.Trimesh(entry.mesh_vertices, entry.mesh_faces, process=False), MAX_OBSTACLE_FACES)
            pose = pose_matrix(entry.position_m, entry.quat_xyzw)
            rec.mesh(path, mesh.vertices, mesh.faces, pose, (205, 80, 70), 0.55)
            corners.append(np.asarray(mesh.vertices) @ pose[:3, :3].T + pose[:3, 3])
            rec.group(f"{path}/checked_boxes", np.linalg.inv(pose), visible=False)
            parent = f"{path}/checked_boxes/"
        else:
            parent = "cell/obstacles/"
        for p in prims:
            size = {"box": np.asarray(p.size_m or (0, 0, 0)) / 2.0, "sphere": np.array([p.radius_m, 0.0, 0.0]),
                    "cylinder": np.array([p.radius_m, p.length_m / 2.0, 0.0])}[p.kind]
            rec.obstacle(parent + (p.name.split("/")[-1] if entry.shape == "mesh" else p.name), kinds[p.kind],
                         p.pose, size)
            half = size if p.kind == "box" else np.array([size[0], size[0], size[1] if p.kind == "cylinder" else size[0]])
            cube = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
            corners.append(cube @ p.pose[:3, :3].T + p.pose[:3, 3])
    return corners


def heat_tiles(rec: Recording, heat, floor_z: float) -> None:
    """`--place`'s reachability map as tiles on the floor (node `cell/placement_map`), coloured by
    the targets with collision-free IK (viridis, 0 .. all targets), grey where the start collides."""
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    dx = float(heat.xs[1] - heat.xs[0]) if heat.xs.size > 1 else 0.1
    dy = float(heat.ys[1] - heat.ys[0]) if heat.ys.size > 1 else 0.1
    size = np.array([0.47 * dx, 0.47 * dy, 0.001])
    rec.group("cell/placement_map")
    for j, y in enumerate(heat.ys):
        for i, x in enumerate(heat.xs):
            score = int(heat.scores[j, i])
            rgb = (150, 150, 150) if score < 0 else rgb255(cmap(score / max(1, heat.targets))[:3])
            pose = np.eye(4)
            pose[:3, 3] = (float(x), float(y), floor_z + 0.0015)
            vertices, faces = primitive_mesh("box", size)
            rec.mesh(f"cell/placement_map/x{i}_y{j}", vertices, faces, pose, rgb, 0.85)


def simulation_replay(result, clearance_m: float = CLEARANCE_FLAG_M, max_frames: int = MAX_FRAMES,
                      heat=None) -> str:
    """The HTML text of the replay of a `SimulationResult` (see the module docstring).

    Args:
        heat: a `tscli.simulate.place.PlaceMap` drawn on the floor (`heat_tiles`), or None.
    """
    process = result.process
    robots = result.robots
    with Recording() as rec:
        keypoints = _obstacles(rec, process)
        if heat is not None:
            heat_tiles(rec, heat, float(process.floor_z_m))
        first = next(iter(robots.values()), None)
        if first is not None:
            for t in first.setup.targets:
                rec.target(f"cell/targets/{t.name}", t.name, t.tcp_world, axis_m=0.06)
                keypoints.append(t.tcp_world[None, :3, 3])
        runs = []
        for label, r in robots.items():
            setup = r.setup
            kin = setup.robot.kinematics
            links = tuple(kin.link_names)
            visuals = link_visuals(setup.pack, links)
            tool = setup.robot.collision.tool
            tool_link = tool.link or setup.pack.tool_link
            capsules = [(c.p0, c.p1, c.radius) for c in tool.capsules]
            keypoints.append(setup.base_pose[None, :3, 3])
            for k, (name, c) in enumerate(r.controllers.items()):
                group = f"robots/{label}/{name}"
                rec.group(group, visible=(k == 0))
                node = rec.robot(f"{group}/arm", visuals, links, setup.base_pose, tool=(tool_link, capsules))
                rec.label(f"{group}/arm/{tool_link}/name", f"{label} / {name}", (0.0, 0.0, 0.08))
                flags = step_flags(c.blocked, c.clearance, clearance_m)
                tcp = c.tcp_world[:, :3, 3]
                rgb = CONTROLLER_RGB.get(name, OTHER_RGB)
                if len(tcp) > 1:
                    seg, colors = trace_segments(tcp, flags, rgb)
                    rec.lines(f"{group}/trace", seg, colors)
                if (flags > 0).any():
                    marked = flags > 0
                    rec.points(f"{group}/flagged", tcp[marked],
                               np.array([flag_rgb(int(f)) for f in flags[marked]], dtype=np.uint8))
                with torch.no_grad():
                    poses = kin.link_poses(torch.as_tensor(c.rows, dtype=kin.dtype)).double().numpy()
                runs.append((node, c.times, poses, flags))
                keypoints.append(tcp)
        pos, look = view(np.concatenate(keypoints) if keypoints else np.zeros((1, 3)))
        rec.camera(pos, look)
        centre = look[:2]
        rec.floor(float(process.floor_z_m), centre, 4.0)
        end = max((float(times[-1]) for _, times, _, _ in runs), default=0.0)
        period = min((r.setup.control_period_s for r in robots.values()), default=0.05)
        ts = frame_times(end, period, max_frames)
        shown = [rows_at(times, ts) for _, times, _, _ in runs]
        for f in range(len(ts)):
            for (node, _, poses, flags), rows in zip(runs, shown):
                i = int(rows[f])
                node.move(poses[i])
                node.tint(flag_rgb(int(flags[i])))
            rec.sleep(ts[f + 1] - ts[f] if f + 1 < len(ts) else HOLD_S)
        return rec.html()


def replay_writer(clearance_m: float | None, heat=None):
    """The `write_outputs` replay callable (None without a replay): `simulation_replay` flagging
    clearances below `clearance_m`, with the `--place` heat map `heat`."""
    if clearance_m is None:
        return None
    return lambda result: simulation_replay(result, clearance_m, heat=heat)
