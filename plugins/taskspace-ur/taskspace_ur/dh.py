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


Segment = tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class SideOffsets:
    """Where the real arm's tubes sit beside the DH line, along the parallel lift/elbow/wrist-1 axes (m).

    The DH model puts the upper arm and the forearm on one line through the shoulder; the real
    arm has them side by side: the upper arm tube `shoulder` along the shoulder-lift axis (z of
    `upper_arm_link`), the forearm tube `elbow` along the elbow axis (z of `forearm_link`), and
    the wrist-1 housing bridging from the forearm out to d_4. Both are ur_description's
    `offsets` (its collision meshes sit at exactly these z in the same DH-aligned link frames).
    """

    shoulder: float
    elbow: float


SIDE_OFFSETS_M = {
    # UniversalRobots/Universal_Robots_ROS2_Description, config/<id>/physical_parameters.yaml `offsets`
    # (identical in ros-industrial/universal_robot, ur_description/config/<id>/physical_parameters.yaml),
    # "measured from model". ur_description/urdf/ur_macro.xacro places the upper arm mesh at
    # z = shoulder_offset in upper_arm_link and the forearm mesh at z = elbow_offset in forearm_link,
    # so elbow_offset is the forearm's own offset (the older per-arm xacros gave the step between the
    # two tubes instead: shoulder - elbow = 0.131 m on the UR5e, 0.1369 m on the UR10e).
    "ur5e": SideOffsets(shoulder=0.138, elbow=0.007),
    "ur10e": SideOffsets(shoulder=0.1762, elbow=0.0393),
}
"""Per arm id: the tube offsets of `SideOffsets` (data, not kinematics: the joints do not move)."""


def side_offsets(p: URParams) -> SideOffsets:
    """The arm's `SIDE_OFFSETS_M` entry; PackError for an arm without one."""
    try:
        return SIDE_OFFSETS_M[p.id]
    except KeyError:
        raise PackError(f"no shoulder/elbow offsets for {p.id!r}; known: {', '.join(SIDE_OFFSETS_M)}") from None


def link_segments(p: URParams, offsets: SideOffsets | None = None) -> dict[str, list[Segment]]:
    """Per link, the segments (p0, p1) in its frame that its volume follows (capsules along them).

    The DH line of link i runs from its origin to the next joint's origin (Tx(a_i) * Rx(alpha_i)
    * Tz(d_{i+1}) applied to the origin). The base, the wrist 2 link and the last link follow it;
    the middle of the arm follows the real tubes instead, `offsets` (default `side_offsets(p)`)
    beside the DH line along the parallel shoulder-lift, elbow and wrist-1 axes:
      shoulder_link: the lift housing, along the lift axis from the pan axis to the upper arm tube;
      upper_arm_link: the tube at z = shoulder, then the elbow housing along the elbow axis down to
        the forearm tube at z = elbow;
      forearm_link: the tube at z = elbow, elbow to wrist-1 axis;
      wrist_1_link: the wrist-1 housing along its axis from the forearm tube (z = elbow - d_4) to
        its origin, then the DH line to wrist 2.
    A segment along a joint axis is the same volume in the parent and the child link; each is
    given to the link the real housing belongs to (ur_description's meshes). A zero-length DH
    segment is dropped: the last link gets [] (the caller decides its volume).
    """
    sides = offsets or side_offsets(p)
    s, e = sides.shoulder, sides.elbow
    if any(abs(x) > 1e-12 for x in (p.alpha[1], p.alpha[2], p.d[1], p.d[2], p.a[0])):
        raise PackError(f"{p.id}: not a UR-shaped chain (a_1 = d_2 = d_3 = 0, parallel joints 2-4 expected)")
    out: dict[str, list[Segment]] = {}
    for i, link in enumerate(LINK_NAMES):
        if i == 0:
            nxt = (0.0, 0.0, p.d[0])
        elif i < len(LINK_NAMES) - 1:
            nxt, _ = joint_origin(p.a[i - 1], p.alpha[i - 1], p.d[i])
        else:
            nxt = _clean((p.a[-1], 0.0, 0.0))
        origin = (0.0, 0.0, 0.0)
        out[link] = [(origin, nxt)] if math.dist(origin, nxt) > 1e-9 else []
    lift_axis = _clean((0.0, -math.sin(p.alpha[0]), math.cos(p.alpha[0])))  # z of upper_arm_link in shoulder_link
    out["shoulder_link"] = [((0.0, 0.0, 0.0), _clean(tuple(s * c for c in lift_axis)))]
    out["upper_arm_link"] = [((0.0, 0.0, s), (p.a[1], 0.0, s)), ((p.a[1], 0.0, s), (p.a[1], 0.0, e))]
    out["forearm_link"] = [((0.0, 0.0, e), (p.a[2], 0.0, e))]
    out["wrist_1_link"] = [((0.0, 0.0, round(e - p.d[3], 12)), (0.0, 0.0, 0.0))] + out["wrist_1_link"]
    return out


def _clean(v: tuple[float, ...]) -> tuple[float, float, float]:
    """Round away float noise such as sin(pi/2) * d - d and cos(pi/2) * d (1e-17 m)."""
    return tuple(0.0 if abs(x) < 1e-12 else round(x, 12) for x in v)  # type: ignore[return-value]
