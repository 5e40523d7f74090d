"""Joint values as each controller counts them, from the pack's (URDF) joints and back.

- FANUC (`.LS` joint representation, degrees): J3 is measured with the J2/J3 interaction on
  most FANUC arms: J3_controller = J3_urdf - j23_factor * J2_urdf (the pack's `j23_factor`, the
  ROS-Industrial driver's `J23_factor`: 1 on the LR Mate 200iD and the CRX), the other joints as
  they are.
- ABB RAPID (jointtarget `robax`, degrees): the URDF angles (ROS-Industrial's ABB packs use the
  axis angles directly; arms with a parallel linkage would need their coupling, not handled).
- URScript (radians): the URDF angles (the UR packs are the DH model of the controller).
"""

from __future__ import annotations

import math

import numpy as np


def to_controller(fmt: str, q_rad: np.ndarray, j23_factor: int | None = None) -> np.ndarray:
    """(n,) controller joint values of pack joints q_rad (n,): degrees (fanuc, rapid), radians (urscript)."""
    q = np.asarray(q_rad, dtype=np.float64).copy()
    if fmt == "urscript":
        return q
    if fmt == "fanuc" and j23_factor and q.size >= 3:
        q[2] = q[2] - j23_factor * q[1]
    return np.degrees(q)


def from_controller(fmt: str, values: np.ndarray, j23_factor: int | None = None) -> np.ndarray:
    """The inverse of `to_controller`: pack joints (rad) of controller values."""
    v = np.asarray(values, dtype=np.float64)
    if fmt == "urscript":
        return v.copy()
    q = np.radians(v)
    if fmt == "fanuc" and j23_factor and q.size >= 3:
        q[2] = q[2] + j23_factor * q[1]
    return q


def quadrant(angle_rad: float) -> int:
    """RAPID confdata quadrant of an axis angle: floor(angle / 90°) (e.g. -1 for [-90°, 0°))."""
    return int(math.floor(math.degrees(angle_rad) / 90.0 + 1e-9))
