"""One checker for every controller's trajectory, and the CSV it is written to.

A trajectory is a joint path sampled at control steps: (T + 1, n) rows, row 0 the start. Each
edge between consecutive rows is checked at states no further apart than `resolution_rad` in any
joint (one batched feasibility call for the whole path), so a motion that sweeps through an
obstacle between two control steps is found. Cycle time is the same formula for every
controller: each edge at the speed where its slowest joint runs at its velocity limit
(synchronous joint motion), plus the dwells — the `--timing velocity` figure; the default
retimes the path first (`tscli.simulate.timing`) and checks the retimed rows here.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from tscli.kinematics.rotations import matrix_to_quat
from tscli.simulate.setup import RobotSetup, blocked


@dataclass
class PathCheck:
    """The check of a trajectory of T edges.

    Attributes:
        collides: (T,) bool, the edge into row t + 1 passes a blocked state (collision, floor,
            joint limits).
        past_limits: (T,) bool, the edge passes a state outside the joint limits.
        contacts: (T,) bool, the edge passes a state in collision or below the floor.
        clearance: (T,) metres, the smallest distance of the body (links and tool) to the cell's
            obstacles along the edge (inf without obstacles).
        tcp: (T + 1, 4, 4) TCP poses of the rows in the base frame.
        edge_time: (T,) seconds of each edge.
    """

    collides: torch.Tensor
    clearance: torch.Tensor
    tcp: torch.Tensor
    edge_time: torch.Tensor
    past_limits: torch.Tensor | None = None
    contacts: torch.Tensor | None = None

    @property
    def path_length_m(self) -> float:
        """Length of the TCP path through the rows (m)."""
        p = self.tcp[:, :3, 3].double()
        return float((p[1:] - p[:-1]).norm(dim=-1).sum())


def edge_times(rows: torch.Tensor, velocity: torch.Tensor) -> torch.Tensor:
    """(T,) seconds per edge of rows (T + 1, n): the slowest joint at its velocity limit."""
    return ((rows[1:] - rows[:-1]).abs() / velocity[None]).amax(dim=1)


CHECK_RESOLUTION_RAD = 0.01
"""The checker's default: an edge's states at most this far apart in any joint."""


def check_path(setup: RobotSetup, rows: torch.Tensor, resolution_rad: float = CHECK_RESOLUTION_RAD,
               chunk: int = 4096) -> PathCheck:
    """Check the T edges of rows (T + 1, n) against the cell (see the module docstring)."""
    rows = rows.to(torch.float32)
    T = rows.shape[0] - 1
    tcp = setup.tcp_poses(rows)
    if T <= 0:
        empty = torch.zeros(0)
        return PathCheck(torch.zeros(0, dtype=torch.bool), empty, tcp, empty, torch.zeros(0, dtype=torch.bool),
                         torch.zeros(0, dtype=torch.bool))
    delta = rows[1:] - rows[:-1]
    parts = (delta.abs().amax(dim=1) / resolution_rad).ceil().clamp_min(1).long()  # (T,)
    edge = torch.repeat_interleave(torch.arange(T), parts)
    first = torch.cumsum(parts, 0) - parts
    s = ((torch.arange(edge.numel()) - first[edge] + 1).to(torch.float32) / parts[edge].to(torch.float32))
    states = rows[edge] + s[:, None] * delta[edge]  # each edge's states, its end row included
    bad, limit, contact, clear = [], [], [], []
    for a in range(0, states.shape[0], chunk):
        report = setup.check(states[a:a + chunk])
        bad.append(blocked(report))
        limit.append(report.joint_limit_violation)
        contact.append(report.self_collision | report.obstacle_collision | report.tool_collision
                       | report.floor_violation)
        c = report.obstacle_clearance
        clear.append(c.amin(dim=1) if c is not None and c.shape[1] else torch.full((report.collision.shape[0],),
                                                                                     math.inf))
    bad_t, clear_t = torch.cat(bad), torch.cat(clear)
    collides = torch.zeros(T).scatter_reduce(0, edge, bad_t.float(), "amax") > 0.5
    past_limits = torch.zeros(T).scatter_reduce(0, edge, torch.cat(limit).float(), "amax") > 0.5
    contacts = torch.zeros(T).scatter_reduce(0, edge, torch.cat(contact).float(), "amax") > 0.5
    clearance = torch.full((T,), math.inf).scatter_reduce(0, edge, clear_t.float(), "amin")
    return PathCheck(collides, clearance, tcp, edge_times(rows, setup.velocity), past_limits, contacts)


def sample_line(q_from: torch.Tensor, q_to: torch.Tensor, velocity: torch.Tensor, period_s: float) -> torch.Tensor:
    """(S, n) control-step rows of the joint line q_from → q_to (n,), q_from excluded, q_to last:
    as few steps as keep every joint within its velocity limit over one control period."""
    steps = max(1, math.ceil(float(((q_to - q_from).abs() / (velocity * period_s)).max()) - 1e-9))
    s = torch.arange(1, steps + 1, dtype=torch.float32)[:, None] / steps
    return q_from[None] + s * (q_to - q_from)[None]


def sample_waypoints(waypoints: torch.Tensor, velocity: torch.Tensor, period_s: float) -> torch.Tensor:
    """(S, n) control-step rows through waypoints (W, n), the first excluded, the last included."""
    parts = [sample_line(a, b, velocity, period_s) for a, b in zip(waypoints[:-1], waypoints[1:])]
    return torch.cat(parts) if parts else waypoints[:0]


CSV_POSE_COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw")
VELOCITY_SUFFIX = "_velocity_rad_s"
ACCELERATION_SUFFIX = "_acceleration_rad_s2"


def trajectory_csv(joint_names: tuple[str, ...], times: np.ndarray, targets: list[str], rows: np.ndarray,
                   tcp_world: np.ndarray, velocities: np.ndarray | None = None,
                   accelerations: np.ndarray | None = None) -> str:
    """The CSV text: one line per row: time_s, target, each joint (rad, the pack's joint names as
    headers), the TCP x y z qx qy qz qw in the cell frame, then (when given) each joint's velocity
    (`NAME_velocity_rad_s`) and acceleration (`NAME_acceleration_rad_s2`).

    Args:
        times: (R,) seconds. targets: (R,) the target each row moves to. rows: (R, n) joints.
        tcp_world: (R, 4, 4) TCP poses in the cell frame. velocities, accelerations: (R, n).
    """
    quat = matrix_to_quat(torch.as_tensor(tcp_world[:, :3, :3], dtype=torch.float64)).numpy()
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    extra = []
    if velocities is not None:
        extra += [f"{name}{VELOCITY_SUFFIX}" for name in joint_names]
    if accelerations is not None:
        extra += [f"{name}{ACCELERATION_SUFFIX}" for name in joint_names]
    writer.writerow(["time_s", "target", *joint_names, *CSV_POSE_COLUMNS, *extra])
    for i in range(rows.shape[0]):
        line = [f"{times[i]:.6f}", targets[i], *(f"{v:.9f}" for v in rows[i]),
                *(f"{v:.9f}" for v in tcp_world[i, :3, 3]), *(f"{v:.9f}" for v in quat[i])]
        if velocities is not None:
            line += [f"{v:.9f}" for v in velocities[i]]
        if accelerations is not None:
            line += [f"{v:.9f}" for v in accelerations[i]]
        writer.writerow(line)
    return out.getvalue()


def read_trajectory_csv(path: Path) -> tuple[list[str], np.ndarray, list[str], np.ndarray, np.ndarray]:
    """(joint names, times (R,), targets (R,), joints (R, n), TCP x y z qx qy qz qw (R, 7)) of a CSV."""
    names, times, targets, q, tcp, _, _ = read_trajectory_kinematics(path)
    return names, times, targets, q, tcp


def read_trajectory_kinematics(path: Path) -> tuple[list[str], np.ndarray, list[str], np.ndarray, np.ndarray,
                                                   np.ndarray | None, np.ndarray | None]:
    """`read_trajectory_csv` plus the joint velocities and accelerations (R, n) (None where the
    CSV has no such columns)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        lines = list(reader)
    n = header.index(CSV_POSE_COLUMNS[0]) - 2
    data = np.array([[float(v) for i, v in enumerate(line) if i != 1] for line in lines]).reshape(len(lines), -1)
    names = header[2:2 + n]
    rest = data[:, 1 + n + len(CSV_POSE_COLUMNS):]
    has_v = f"{names[0]}{VELOCITY_SUFFIX}" in header
    has_a = f"{names[0]}{ACCELERATION_SUFFIX}" in header
    velocities = rest[:, :n] if has_v else None
    accelerations = rest[:, n * has_v:n * has_v + n] if has_a else None
    return names, data[:, 0], [line[1] for line in lines], data[:, 1:1 + n], data[:, 1 + n:1 + n + 7], \
        velocities, accelerations


def joint_trajectory(joint_names: tuple[str, ...], times: np.ndarray, rows: np.ndarray, velocities: np.ndarray,
                     accelerations: np.ndarray) -> dict:
    """The rows as a ROS `trajectory_msgs/JointTrajectory` (JSON-ready): `joint_names` and
    `points[{positions, velocities, accelerations, time_from_start: {sec, nanosec}}]`; a row whose
    time is not after the previous point's (a zero-length edge) is left out, as the message needs
    strictly increasing times."""
    points, last = [], -math.inf
    for i in range(rows.shape[0]):
        t = float(times[i])
        if t <= last:
            continue
        last = t
        ns = round(t * 1e9)
        points.append({"positions": [float(v) for v in rows[i]], "velocities": [float(v) for v in velocities[i]],
                       "accelerations": [float(v) for v in accelerations[i]], "effort": [],
                       "time_from_start": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}})
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "joint_names": list(joint_names),
            "points": points}
