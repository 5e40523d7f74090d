"""Universal Robots' standard DH parameters, and the URDF joints and link segments they imply.

UR publishes its arms' nominal kinematics as standard Denavit-Hartenberg parameters: the
transform of joint i is Rz(theta_i) * Tz(d_i) * Tx(a_i) * Rx(alpha_i), and the tool flange is
DH frame 6. A URDF joint rotates its child about a fixed axis after a fixed origin, so we
regroup the product: URDF joint i has origin Tx(a_{i-1}) * Rx(alpha_{i-1}) * Tz(d_i) (with
a_0 = alpha_0 = 0) and axis z; Tz and Rz about the same axis commute, so the chain equals the
DH product up to the trailing Tx(a_6) * Rx(alpha_6), which becomes the fixed joint to `tool0`.
So `base_link` is DH frame 0 (the controller's base frame; ur_description's `base_link` is this
frame turned by pi about z) and `tool0` is DH frame 6 (z out of the flange, REP-199).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from tscli.errors import PackError
from tscli.robots.urdf_writer import JointSpec

JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
"""UR's joint names (as in ur_description and the UR ROS drivers), base to wrist."""

LINK_NAMES = (
    "base_link",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
"""Links of the chain: LINK_NAMES[i] is the parent and LINK_NAMES[i + 1] the child of joint i."""

FLANGE_RPY_IN_TOOL0 = (0.0, -math.pi / 2, -math.pi / 2)
"""`flange` in `tool0` (URDF rpy): flange x = tool0 z (out of the flange face), flange y = tool0 x.
The inverse of ur_description's tool0-in-flange rpy (pi/2, 0, pi/2)."""


@dataclass(frozen=True)
class URParams:
    """One arm's nominal kinematics and data sheet, as published by Universal Robots.

    Attributes:
        id: pack id (`ur5e`).
        model: product name.
        d, a: DH offsets along z_{i-1} and x_i (m), joints 1..6.
        alpha: DH twists about x_i (rad).
        lower_deg, upper_deg: position limits (deg), never wrapped.
        velocity_deg_s: velocity limits (deg/s).
        reach_m, payload_kg, repeatability_mm: data sheet (repeatability is the +- value).
    """

    id: str
    model: str
    d: tuple[float, ...]
    a: tuple[float, ...]
    alpha: tuple[float, ...]
    lower_deg: tuple[float, ...]
    upper_deg: tuple[float, ...]
    velocity_deg_s: tuple[float, ...]
    reach_m: float
    payload_kg: float
    repeatability_mm: float


def load_dh(path: Path) -> dict[str, URParams]:
    """Read a DH file (one table per arm, see universal_robots_dh.toml); PackError on a bad one."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise PackError(f"{path}: cannot read DH parameters: {exc}") from None
    arms = {}
    for robot_id, t in data.items():
        try:
            params = URParams(
                id=robot_id, model=t["model"],
                d=tuple(map(float, t["d"])), a=tuple(map(float, t["a"])), alpha=tuple(map(float, t["alpha"])),
                lower_deg=tuple(map(float, t["lower_deg"])), upper_deg=tuple(map(float, t["upper_deg"])),
                velocity_deg_s=tuple(map(float, t["max_velocity_deg_s"])),
                reach_m=t["reach_mm"] / 1000.0, payload_kg=float(t["payload_kg"]),
                repeatability_mm=float(t["repeatability_mm_plusminus"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise PackError(f"{path}: [{robot_id}]: missing or bad field: {exc}") from None
        lengths = {len(v) for v in (params.d, params.a, params.alpha, params.lower_deg,
                                    params.upper_deg, params.velocity_deg_s)}
        if lengths != {len(JOINT_NAMES)}:
            raise PackError(f"{path}: [{robot_id}]: every per-joint list needs {len(JOINT_NAMES)} values")
        arms[robot_id] = params
    return arms


def joint_origin(a_prev: float, alpha_prev: float, d: float) -> tuple[tuple[float, float, float],
                                                                        tuple[float, float, float]]:
    """URDF (xyz, rpy) of Tx(a_prev) * Rx(alpha_prev) * Tz(d)."""
    xyz = (a_prev, -math.sin(alpha_prev) * d, math.cos(alpha_prev) * d)
    return _clean(xyz), (alpha_prev, 0.0, 0.0)


def urdf_joints(p: URParams) -> list[JointSpec]:
    """The six revolute joints, the fixed joint to `tool0` and the one to `flange`."""
    joints = []
    for i, name in enumerate(JOINT_NAMES):
        a_prev = p.a[i - 1] if i else 0.0
        alpha_prev = p.alpha[i - 1] if i else 0.0
        xyz, rpy = joint_origin(a_prev, alpha_prev, p.d[i])
        joints.append(JointSpec(
            name=name, parent=LINK_NAMES[i], child=LINK_NAMES[i + 1], kind="revolute", xyz=xyz, rpy=rpy,
            axis=(0.0, 0.0, 1.0), lower=math.radians(p.lower_deg[i]), upper=math.radians(p.upper_deg[i]),
            velocity=math.radians(p.velocity_deg_s[i]),
        ))
    joints.append(JointSpec(name="wrist_3_link-tool0", parent=LINK_NAMES[-1], child="tool0", kind="fixed",
                            xyz=(p.a[-1], 0.0, 0.0), rpy=(p.alpha[-1], 0.0, 0.0)))
    joints.append(JointSpec(name="tool0-flange", parent="tool0", child="flange", kind="fixed",
                            rpy=FLANGE_RPY_IN_TOOL0))
    return joints


def link_segments(p: URParams) -> dict[str, list[tuple[tuple[float, float, float], tuple[float, float, float]]]]:
    """Per link, the segment (p0, p1) in its frame from its origin to the next joint's origin.

    The next origin of link i (1..5) is Tx(a_i) * Rx(alpha_i) * Tz(d_{i+1}) applied to the
    origin; the base's is Tz(d_1); the last link's is tool0, Tx(a_6). One straight segment per
    link (the forearm's runs diagonally across the d_4 offset), so one capsule fits it tightly.
    A zero-length segment is dropped: that link gets [] (the caller decides its volume).
    """
    out = {}
    for i, link in enumerate(LINK_NAMES):
        if i == 0:
            nxt = (0.0, 0.0, p.d[0])
        elif i < len(LINK_NAMES) - 1:
            nxt, _ = joint_origin(p.a[i - 1], p.alpha[i - 1], p.d[i])
        else:
            nxt = _clean((p.a[-1], 0.0, 0.0))
        origin = (0.0, 0.0, 0.0)
        out[link] = [(origin, nxt)] if math.dist(origin, nxt) > 1e-9 else []
    return out


def _clean(v: tuple[float, ...]) -> tuple[float, float, float]:
    """Round away float noise such as sin(pi/2) * d - d and cos(pi/2) * d (1e-17 m)."""
    return tuple(0.0 if abs(x) < 1e-12 else round(x, 12) for x in v)  # type: ignore[return-value]
