"""User-facing IK: read target poses (command line or JSON file) and solve them for a pack.

Pose file format: a JSON list of objects `{"position": [x, y, z], "quat_xyzw": [qx, qy, qz, qw]}`
(metres, unit quaternion, in the robot's base frame). `read_pose_file` and `check_pose` raise
`PoseInputError` naming the file, entry and field, and the fix. `solve_poses` runs the global IK
in float64 and returns one `PoseSolution` per pose, in order. torch and the solver are imported
by `solve_poses` only, so reading and checking a pose file costs no torch import.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from tscli.errors import TaskspaceError
from tscli.kinematics.rotations_np import unit_quat_problem

FIELDS = ("position", "quat_xyzw")


class PoseInputError(TaskspaceError):
    """A target pose given by the user is malformed."""


@dataclass(frozen=True)
class PoseSolution:
    """The IK answer for one target pose.

    Attributes:
        converged: residuals within 1e-4 m and 1e-3 rad.
        joints: every pack joint (rad, URDF order); joints not on the chain to the link stay at home.
        position_error_m, angle_error_rad: residuals of the returned joints.
        limited_by_joint_limit, singular: flags of the solution (see `IKResult`).
    """

    converged: bool
    joints: tuple[float, ...]
    position_error_m: float
    angle_error_rad: float
    limited_by_joint_limit: bool
    singular: bool

    def to_json(self) -> dict[str, Any]:
        """The `taskspace ik --json` entry."""
        return {"converged": self.converged, "joints": list(self.joints),
                "position_error_m": self.position_error_m, "angle_error_rad": self.angle_error_rad}


def _numbers(value: Any, n: int, where: str, name: str) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise PoseInputError(f"{where}: field '{name}' must be a list of {n} numbers, got {json.dumps(value)}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise PoseInputError(f"{where}: field '{name}' must hold finite numbers, got {json.dumps(v)}")
        out.append(float(v))
    return out


def check_pose(position: Sequence[float], quat_xyzw: Sequence[float], where: str) -> tuple[list[float], list[float]]:
    """Validate one pose; the quaternion must be (nearly) unit: it is normalised, never guessed."""
    pos = _numbers(list(position), 3, where, "position")
    quat = _numbers(list(quat_xyzw), 4, where, "quat_xyzw")
    problem = unit_quat_problem(quat)
    if problem == "is zero":
        raise PoseInputError(f"{where}: field 'quat_xyzw' is zero; give a unit quaternion [qx, qy, qz, qw]")
    if problem is not None:
        raise PoseInputError(f"{where}: field 'quat_xyzw' {problem}; normalise it (order is x, y, z, w)")
    norm = math.sqrt(sum(v * v for v in quat))
    return pos, [v / norm for v in quat]


def read_pose_file(path: str | Path) -> tuple[list[list[float]], list[list[float]]]:
    """Positions (B, 3) and unit quaternions (B, 4) from a pose file (see the module docstring)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise PoseInputError(f"{path}: file not found; give a JSON list of poses") from None
    except OSError as exc:
        raise PoseInputError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PoseInputError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    if not isinstance(doc, list) or not doc:
        raise PoseInputError(f'{path}: expected a non-empty JSON list of {{"position": [x, y, z], "quat_xyzw": [...]}}')
    positions, quats = [], []
    for i, entry in enumerate(doc):
        where = f"{path}: entry {i}"
        if not isinstance(entry, dict):
            raise PoseInputError(f'{where}: expected an object {{"position": [...], "quat_xyzw": [...]}}')
        for key in entry:
            if key not in FIELDS:
                raise PoseInputError(f"{where}: unknown field '{key}'; the fields are 'position' and 'quat_xyzw'")
        for key in FIELDS:
            if key not in entry:
                raise PoseInputError(f"{where}: field '{key}' is missing")
        pos, quat = check_pose(entry["position"], entry["quat_xyzw"], where)
        positions.append(pos)
        quats.append(quat)
    return positions, quats


def solve_poses(
    pack,
    positions: Sequence[Sequence[float]],
    quats_xyzw: Sequence[Sequence[float]],
    link: str | None = None,
    seed: int = 0,
) -> list[PoseSolution]:
    """Global IK (float64) for poses of `link` (default: the pack's tool link) in the base frame.

    Raises a `TaskspaceError` naming the link and the valid ones when `link` is not below the
    base link.
    """
    import torch

    from tscli.ik.global_ik import GlobalIK
    from tscli.kinematics.kinematics import Kinematics

    kin = Kinematics.from_pack(pack, tool_link=link, dtype=torch.float64)
    home = torch.tensor(pack.home, dtype=torch.float64)
    on_chain = [pack.joint_names.index(name) for name in kin.joint_names]
    generator = torch.Generator().manual_seed(seed)
    res = GlobalIK(kin).solve(
        position=torch.tensor(positions, dtype=torch.float64),
        quat_xyzw=torch.tensor(quats_xyzw, dtype=torch.float64),
        q_seed=home[on_chain],
        generator=generator,
    )
    out = []
    for b in range(len(res)):
        joints = home.clone()
        joints[on_chain] = res.joints[b]
        out.append(
            PoseSolution(
                converged=bool(res.converged[b]),
                joints=tuple(float(v) for v in joints),
                position_error_m=float(res.position_error[b]),
                angle_error_rad=float(res.angle_error[b]),
                limited_by_joint_limit=bool(res.limited_by_joint_limit[b]),
                singular=bool(res.singular[b]),
            )
        )
    return out
