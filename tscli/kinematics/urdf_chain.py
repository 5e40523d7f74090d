"""The serial chain of a URDF, in float64, read through the one URDF parser (`tscli.kinematics.urdf`).

`read_chain(urdf, base_link, tip_link)` returns a `ChainSpec`: the joints (`UrdfJoint`) on the
path base_link → tip_link (fixed ones included) with their origins as float64 4x4 matrices, and
the list of link frames whose pose the chain determines: every link on the path plus every link
hung off a path link through fixed joints only (e.g. a `base` frame below `base_link`, a
`tool0` frame next to the flange). `joint_limits(joint)` gives the position and velocity limits
the kinematics uses. `pk_urdf_text(urdf)` is the cleaned URDF text (`UrdfModel.root`) for the
pytorch-kinematics reference chain, whose parser cannot read `<transmission>` or `<gazebo>`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tscli.errors import TaskspaceError
from tscli.kinematics.urdf import MOVABLE_TYPES, UrdfJoint, parse_urdf


class KinematicsError(TaskspaceError):
    """A URDF chain cannot be built (unknown link, no path, unsupported joint)."""


@dataclass(frozen=True)
class ChainSpec:
    """A serial chain base_link → tip_link and the link frames it determines.

    Attributes:
        base_link, tip_link: end frames of the chain.
        joints: joints on the path, root first (fixed ones included; revolute, continuous,
            prismatic or fixed).
        link_names: every link frame the chain determines, chain order (path links, each
            followed by the links fixed to it off the path).
        link_parent: for every name in link_names, the name of the path link it is fixed to
            (itself for path links).
        link_offset: for every name in link_names, (4, 4) float64 transform from that path link.
    """

    base_link: str
    tip_link: str
    joints: tuple[UrdfJoint, ...]
    link_names: tuple[str, ...]
    link_parent: tuple[str, ...]
    link_offset: tuple[np.ndarray, ...]

    @property
    def movable_joints(self) -> tuple[UrdfJoint, ...]:
        return tuple(j for j in self.joints if j.movable)


def joint_limits(joint: UrdfJoint) -> tuple[float, float, float]:
    """(lower, upper, velocity) of a chain joint: ±inf for continuous joints, 0 for missing
    position limits, inf for a missing or non-positive velocity limit."""
    if joint.kind == "continuous":
        lower, upper = -math.inf, math.inf
    elif joint.kind == "fixed":
        lower = upper = 0.0
    else:
        lower = 0.0 if joint.lower is None else joint.lower
        upper = 0.0 if joint.upper is None else joint.upper
    velocity = math.inf if joint.velocity is None or joint.velocity <= 0 else joint.velocity
    return lower, upper, velocity


def read_chain(urdf: str | Path, base_link: str, tip_link: str, text: str | None = None) -> ChainSpec:
    """The chain base_link → tip_link of a URDF, in float64 (see module docstring).

    `text`: the URDF's text, parsed instead of reading `urdf` (which then only names it).

    Raises PackError (from the parser) for a URDF that does not parse, KinematicsError for an
    unknown link, a tip not below the base or a floating/planar joint on the chain.
    """
    model = parse_urdf(urdf, text)
    links = model.links
    for role, name in (("base link", base_link), ("link", tip_link)):
        if name not in links:
            raise KinematicsError(f"{urdf}: {role} {name!r} is not a link of the URDF; links: {', '.join(sorted(links))}")
    path = model.path_joints(base_link, tip_link)
    if path is None:
        raise KinematicsError(f"{urdf}: link {tip_link!r} is not below {base_link!r}; pick a base link above it")
    for joint in path:
        if joint.kind not in MOVABLE_TYPES + ("fixed",):
            raise KinematicsError(f"{urdf}: joint {joint.name!r}: type {joint.kind!r} is not supported "
                                  f"(revolute, continuous, prismatic, fixed)")
    path_links = [base_link] + [j.child for j in path]

    on_path = set(path_links)
    names, parents, offsets = [], [], []

    def hang(link_name: str, anchor: str, offset: np.ndarray) -> None:
        for j in model.child_joints.get(link_name, []):
            if j.kind == "fixed" and j.child not in on_path:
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
    """The cleaned URDF text (only links, joints and materials) for pytorch-kinematics' parser."""
    return ET.tostring(parse_urdf(urdf).root, encoding="unicode")
