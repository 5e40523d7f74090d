"""Read a serial chain out of a URDF, in float64, without pytorch-kinematics.

`read_chain(urdf, base_link, tip_link)` returns a `ChainSpec`: the joints on the path
base_link → tip_link (fixed ones included) with their origins as float64 4x4 matrices, and the
list of link frames whose pose the chain determines: every link on the path plus every link
hung off a path link through fixed joints only (e.g. a `base` frame below `base_link`, a
`tool0` frame next to the flange). `pk_urdf_text(urdf)` strips the tags pytorch-kinematics'
parser cannot read (`<transmission>`, `<gazebo>`) for the reference chain.

Conventions (URDF): child = parent · Trans(xyz) · Rot(rpy) · Rot(axis, q), rpy fixed-axis
roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tscli.errors import TaskspaceError

MOVABLE = ("revolute", "continuous", "prismatic")


class KinematicsError(TaskspaceError):
    """A URDF chain cannot be built (unknown link, no path, bad number)."""


@dataclass(frozen=True)
class JointSpec:
    """One URDF joint on the chain.

    Attributes:
        name: URDF joint name.
        type: 'revolute', 'continuous', 'prismatic' or 'fixed'.
        parent, child: link names.
        origin: (4, 4) float64 transform parent → joint frame (before the joint motion).
        axis: (3,) unit axis in the joint frame.
        lower, upper: position limits (rad or m); ±inf for continuous joints.
        velocity: velocity limit (rad/s or m/s), inf if the URDF gives none.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    velocity: float

    @property
    def movable(self) -> bool:
        return self.type in MOVABLE


@dataclass(frozen=True)
class ChainSpec:
    """A serial chain base_link → tip_link and the link frames it determines.

    Attributes:
        base_link, tip_link: end frames of the chain.
        joints: joints on the path, root first (fixed ones included).
        link_names: every link frame the chain determines, chain order (path links, each
            followed by the links fixed to it off the path).
        link_parent: for every name in link_names, the name of the path link it is fixed to
            (itself for path links).
        link_offset: for every name in link_names, (4, 4) float64 transform from that path link.
    """

    base_link: str
    tip_link: str
    joints: tuple[JointSpec, ...]
    link_names: tuple[str, ...]
    link_parent: tuple[str, ...]
    link_offset: tuple[np.ndarray, ...]

    @property
    def movable_joints(self) -> tuple[JointSpec, ...]:
        return tuple(j for j in self.joints if j.movable)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(3, 3) rotation Rz(yaw) Ry(pitch) Rx(roll), float64."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, n: int, default: tuple[float, ...], where: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=np.float64)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise KinematicsError(f"{where}: expected {n} numbers, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise KinematicsError(f"{where}: expected {n} finite numbers, got {text!r}")
    return np.array(values, dtype=np.float64)


def _limit(elem: ET.Element | None, key: str, default: float, where: str) -> float:
    if elem is None or elem.get(key) is None:
        return default
    try:
        return float(elem.get(key))
    except ValueError:
        raise KinematicsError(f"{where}: <limit {key}> is not a number: {elem.get(key)!r}") from None


def _parse_joint(elem: ET.Element, urdf: str) -> JointSpec:
    name = elem.get("name", "")
    where = f"{urdf}: joint {name!r}"
    jtype = elem.get("type", "")
    if jtype not in MOVABLE + ("fixed",):
        raise KinematicsError(f"{where}: type {jtype!r} is not supported (revolute, continuous, prismatic, fixed)")
    parent, child = elem.find("parent"), elem.find("child")
    if parent is None or child is None:
        raise KinematicsError(f"{where}: needs <parent link=...> and <child link=...>")
    origin = elem.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3, (0.0, 0.0, 0.0), f"{where} origin xyz")
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3, (0.0, 0.0, 0.0), f"{where} origin rpy")
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(*rpy)
    T[:3, 3] = xyz
    axis_elem = elem.find("axis")
    axis = _floats(axis_elem.get("xyz") if axis_elem is not None else None, 3, (1.0, 0.0, 0.0), f"{where} axis")
    if jtype != "fixed":
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise KinematicsError(f"{where}: axis is zero; give a unit vector")
        axis = axis / norm
    limit = elem.find("limit")
    if jtype == "continuous":
        lower, upper = -math.inf, math.inf
    elif jtype == "fixed":
        lower = upper = 0.0
    else:
        lower = _limit(limit, "lower", 0.0, where)
        upper = _limit(limit, "upper", 0.0, where)
    velocity = _limit(limit, "velocity", math.inf, where)
    if velocity <= 0:
        velocity = math.inf
    return JointSpec(name, jtype, parent.get("link", ""), child.get("link", ""), T, axis, lower, upper, velocity)


def parse_urdf(urdf: str | Path) -> tuple[set[str], list[JointSpec]]:
    """All link names and joints of a URDF file (KinematicsError on I/O or syntax problems)."""
    path = Path(urdf)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise KinematicsError(f"{path}: URDF not found") from None
    except ET.ParseError as exc:
        raise KinematicsError(f"{path}: not valid XML: {exc}") from None
    links = {e.get("name", "") for e in root.findall("link")}
    joints = [_parse_joint(e, str(path)) for e in root.findall("joint")]
    return links, joints


def read_chain(urdf: str | Path, base_link: str, tip_link: str) -> ChainSpec:
    """The chain base_link → tip_link of a URDF, in float64 (see module docstring)."""
    links, joints = parse_urdf(urdf)
    for role, name in (("base link", base_link), ("link", tip_link)):
        if name not in links:
            raise KinematicsError(f"{urdf}: {role} {name!r} is not a link of the URDF; links: {', '.join(sorted(links))}")
    by_child = {j.child: j for j in joints}
    path: list[JointSpec] = []
    link = tip_link
    while link != base_link:
        if link not in by_child:
            raise KinematicsError(f"{urdf}: link {tip_link!r} is not below {base_link!r}; pick a base link above it")
        path.append(by_child[link])
        link = by_child[link].parent
    path.reverse()
    path_links = [base_link] + [j.child for j in path]

    children: dict[str, list[JointSpec]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    on_path = set(path_links)
    names, parents, offsets = [], [], []

    def hang(link_name: str, anchor: str, offset: np.ndarray) -> None:
        for j in children.get(link_name, []):
            if j.type == "fixed" and j.child not in on_path:
                T = offset @ j.origin
                names.append(j.child)
                parents.append(anchor)
                offsets.append(T)
                hang(j.child, anchor, T)

    for name in path_links:
        names.append(name)
        parents.append(name)
        offsets.append(np.eye(4))
        hang(name, name, np.eye(4))
    return ChainSpec(base_link, tip_link, tuple(path), tuple(names), tuple(parents), tuple(offsets))


def pk_urdf_text(urdf: str | Path) -> str:
    """URDF text without the `<transmission>` and `<gazebo>` tags pytorch-kinematics cannot parse."""
    root = ET.parse(Path(urdf)).getroot()
    for tag in ("transmission", "gazebo"):
        for elem in root.findall(tag):
            root.remove(elem)
    return ET.tostring(root, encoding="unicode")
