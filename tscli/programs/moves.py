"""Speeds of a program's moves, read off the retimed trajectory between two of its points.

For the rows a+1 .. b of the trajectory (the move from point row a to point row b):
- joint speed: the highest share of a joint's velocity limit any row reaches (FANUC `k%`),
  and the leading joint's peak velocity and acceleration (URScript `movej` v, a), the latter
  at most the pack's largest acceleration limit;
- TCP: the peak linear speed and acceleration, and the peak reorientation speed, from the TCP
  poses and times of the rows (RAPID's speeddata, URScript `movel`); a linear move's speed is
  the target's `speed_mm_s` where the process gives one.
"""

from __future__ import annotations

import math

import numpy as np

from tscli.programs.model import ProgramMove

MIN_FRACTION = 0.01
"""The smallest joint speed share written (FANUC's 1 %)."""


def tcp_rates(tcp: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per edge of TCP poses tcp (R, 4, 4) at times (R,): linear speed (m/s), reorientation speed
    (rad/s) and the linear acceleration (m/s², from the speed change over the edge), each (R - 1,);
    0 on an edge of no time."""
    dt = np.diff(times)
    safe = np.where(dt > 0, dt, 1.0)
    dp = np.linalg.norm(np.diff(tcp[:, :3, 3], axis=0), axis=1)
    rel = np.einsum("kji,kjl->kil", tcp[:-1, :3, :3], tcp[1:, :3, :3])  # R_k^T R_{k+1}
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    speed = np.where(dt > 0, dp / safe, 0.0)
    turn = np.where(dt > 0, np.arccos(cos) / safe, 0.0)
    accel = np.where(dt > 0, np.abs(np.diff(np.concatenate([[0.0], speed]))) / safe, 0.0)
    return speed, turn, accel


def move_between(a: int, b: int, point: int, motion: str, velocities: np.ndarray, accelerations: np.ndarray,
                 times: np.ndarray, rates: tuple[np.ndarray, np.ndarray, np.ndarray], velocity_limit: np.ndarray,
                 acceleration_limit: np.ndarray, zone_m: float = 0.0, dwell_s: float = 0.0,
                 speed_mm_s: float | None = None) -> ProgramMove:
    """The move to `point` over trajectory rows a → b (module docstring).

    Args:
        velocities, accelerations: (R, n) of the trajectory. times: (R,).
        rates: `tcp_rates` of the trajectory. velocity_limit, acceleration_limit: (n,) the pack's.
    """
    v = np.abs(velocities[a + 1:b + 1])
    acc = np.abs(accelerations[a + 1:b + 1])
    fraction = float((v / velocity_limit[None]).max()) if v.size else 0.0
    speed, turn, accel = (r[a:b] for r in rates)
    tcp_speed = float(speed.max()) * 1000.0 if speed.size else 0.0
    if speed_mm_s is not None and motion == "linear":
        tcp_speed = float(speed_mm_s)
    return ProgramMove(point=point, motion=motion,
                       joint_speed_fraction=min(1.0, max(MIN_FRACTION, fraction)),
                       joint_velocity_rad_s=float(v.max()) if v.size else 0.0,
                       joint_acceleration_rad_s2=min(float(acc.max()) if acc.size else 0.0,
                                                     float(np.max(acceleration_limit))),
                       tcp_speed_mm_s=tcp_speed,
                       tcp_acceleration_mm_s2=float(accel.max()) * 1000.0 if accel.size else 0.0,
                       orientation_speed_deg_s=math.degrees(float(turn.max())) if turn.size else 0.0,
                       zone_m=zone_m, dwell_s=dwell_s, duration_s=float(times[b] - times[a]))
