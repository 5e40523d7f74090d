"""Write a serial-chain URDF from plain joint and link descriptions.

Used by the built-in pack generator (`robot_packs/generate.py`) and the UR plugin's generator:
both state kinematics as numbers and need the same well-formed URDF out.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class JointSpec:
    """One URDF joint: child = parent * Trans(xyz) * Rot(rpy) * Rot(axis, q).

    Attributes:
        name, parent, child: URDF names.
        kind: "revolute", "continuous", "prismatic" or "fixed".
        xyz, rpy: joint origin (m, rad, fixed-axis roll-pitch-yaw).
        axis: unit joint axis in the child frame (ignored for fixed joints).
        lower, upper: position limits (rad or m).
        velocity: velocity limit (rad/s or m/s).
        effort: effort limit (N m or N); informative only.
    """

    name: str
    parent: str
    child: str
    kind: str = "revolute"
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 1.0
    effort: float = 0.0


@dataclass(frozen=True)
class LinkSpec:
    """One URDF link; `mesh` (relative path) is used for both visual and collision geometry."""

    name: str
    mesh: str | None = None
    mass: float = 1.0
    rgba: tuple[float, float, float, float] = (0.9, 0.75, 0.1, 1.0)


def _v(values: Vec3) -> str:
    return " ".join(repr(float(v)) for v in values)


def _link_xml(link: LinkSpec) -> str:
    if link.mesh is None:
        return f"  <link name={quoteattr(link.name)}/>"
    mesh = f"<mesh filename={quoteattr(link.mesh)}/>"
    rgba = _v(link.rgba[:3]) + f" {float(link.rgba[3])!r}"
    # PyBullet needs an inertial block to treat the link as a body; values are nominal.
    return "\n".join(
        [
            f"  <link name={quoteattr(link.name)}>",
            f'    <inertial><mass value="{link.mass!r}"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>',
            f"    <visual><geometry>{mesh}</geometry>"
            f'<material name="{link.name}_color"><color rgba="{rgba}"/></material></visual>',
            f"    <collision><geometry>{mesh}</geometry></collision>",
            "  </link>",
        ]
    )


def _joint_xml(joint: JointSpec) -> str:
    lines = [
        f"  <joint name={quoteattr(joint.name)} type={quoteattr(joint.kind)}>",
        f"    <parent link={quoteattr(joint.parent)}/>",
        f"    <child link={quoteattr(joint.child)}/>",
        f'    <origin xyz="{_v(joint.xyz)}" rpy="{_v(joint.rpy)}"/>',
    ]
    if joint.kind != "fixed":
        lines.append(f'    <axis xyz="{_v(joint.axis)}"/>')
        limit = f'effort="{joint.effort!r}" velocity="{joint.velocity!r}"'
        if joint.kind != "continuous":
            limit = f'lower="{joint.lower!r}" upper="{joint.upper!r}" ' + limit
        lines.append(f"    <limit {limit}/>")
    lines.append("  </joint>")
    return "\n".join(lines)


def write_urdf(robot_name: str, links: list[LinkSpec], joints: list[JointSpec]) -> str:
    """URDF text for the given links and joints (no validation beyond XML quoting)."""
    parts = ['<?xml version="1.0"?>', f"<robot name={quoteattr(robot_name)}>"]
    parts += [_link_xml(link) for link in links]
    parts += [_joint_xml(joint) for joint in joints]
    parts.append("</robot>")
    return "\n".join(parts) + "\n"
