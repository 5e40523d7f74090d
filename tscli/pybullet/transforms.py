"""Small numpy helpers between 4x4 homogeneous transforms and PyBullet's (position, quaternion).

PyBullet quaternions are (x, y, z, w); the quaternion maths is `tscli.kinematics.rotations_np`.
Everything here is per pose (set-up and per-slot code, not a batched hot path).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from tscli.kinematics.rotations_np import matrix_to_quat, quat_to_matrix

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def pose_to_matrix(position: Sequence[float], quat: Sequence[float]) -> np.ndarray:
    """4x4 transform of a PyBullet (position, quaternion) pair."""
    out = np.eye(4)
    out[:3, :3] = quat_to_matrix(quat)
    out[:3, 3] = position
    return out


def matrix_to_pose(matrix: np.ndarray) -> tuple[Vec3, Quat]:
    """PyBullet (position, quaternion) of a 4x4 transform."""
    m = np.asarray(matrix, dtype=np.float64)
    p = m[:3, 3]
    return (float(p[0]), float(p[1]), float(p[2])), matrix_to_quat(m[:3, :3])


def translation(offset: Sequence[float]) -> np.ndarray:
    """4x4 pure translation."""
    out = np.eye(4)
    out[:3, 3] = offset
    return out


def segment_frame(p0: Sequence[float], p1: Sequence[float]) -> tuple[np.ndarray, float]:
    """Frame (4, 4) at the middle of segment p0–p1 with z along it, and the segment length.

    A zero-length segment gives the identity rotation (the shape is then a sphere).
    """
    a, b = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    d = b - a
    length = float(np.linalg.norm(d))
    out = np.eye(4)
    out[:3, 3] = 0.5 * (a + b)
    if length > 1e-12:
        z = d / length
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        out[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    return out, length


def as_numpy(x) -> np.ndarray:
    """A numpy array from a numpy array, a (nested) list or a torch tensor (moved to the CPU)."""
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)
