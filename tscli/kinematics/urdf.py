"""The one URDF parser: a URDF file (or its text) → a `UrdfModel` description.

`parse_urdf(path)` reads the file with `xml.etree`, removes the elements that break URDF parsers
(`<transmission>`, `<gazebo>`, `<ros2_control>` and anything else that is not a link, joint or
material at the top level; non-standard children of links and joints) and returns a `UrdfModel`:
links with their collision/visual mesh references, joints with their origins, axes, types,
limits, velocities and mimic relations, and the tree structure. The importer
(`tscli.importer`), the chain reader of the kinematics (`urdf_chain.read_chain`), the pack
loader and the collision model's joint tree all read URDFs through it. Every problem raises
`PackError` with a one-line message naming the file, the element and what is wrong.

Conventions (URDF): child = parent · Trans(xyz) · Rot(rpy) · Rot(axis, q), rpy fixed-axis
roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tscli.errors import PackError
from tscli.kinematics.rotations_np import axis_angle, rpy_matrix

MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
"""Joint types a serial chain may contain."""
UNSUPPORTED_TYPES = ("floating", "planar")
"""Joint types URDF allows but a task-space chain cannot use."""
JOINT_TYPES = MOVABLE_TYPES + UNSUPPORTED_TYPES + ("fixed",)

ROOT_CHILDREN = ("link", "joint", "material")
"""Top-level elements kept; the rest (transmission, gazebo, ros2_control, ...) are stripped."""
LINK_CHILDREN = ("inertial", "visual", "collision")
JOINT_CHILDREN = ("parent", "child", "origin", "axis", "limit", "dynamics", "safety_controller",
                  "calibration", "mimic")
XACRO_NAMESPACES = ("http://www.ros.org/wiki/xacro", "http://ros.org/wiki/xacro")


@dataclass(frozen=True)
class UrdfLink:
    """One link of the URDF.

    Attributes:
        name: the link's name.
        element: the cleaned `<link>` element (its `<inertial>`, `<visual>` and `<collision>`).
        collision_meshes, visual_meshes: per `<collision>` / `<visual>` element, file order, the
            `<mesh filename>` as written, or "" for a primitive shape or a missing `<geometry>`.
    """

    name: str
    element: ET.Element
    collision_meshes: tuple[str, ...] = ()
    visual_meshes: tuple[str, ...] = ()

    @property
    def has_geometry(self) -> bool:
        """True when the link has a visual or collision element."""
        return bool(self.collision_meshes or self.visual_meshes)


@dataclass(frozen=True)
class UrdfJoint:
    """One joint of the URDF.

    Attributes:
        name, kind, parent, child: as in the URDF (`kind` is the `type` attribute: revolute,
            continuous, prismatic, fixed, floating or planar).
        origin: (4, 4) transform parent link frame -> joint frame at q = 0.
        axis: (3,) unit axis in the joint frame (URDF default x).
        lower, upper: position limits (rad or m) or None when the URDF gives none.
        velocity: `<limit velocity>` or None when missing.
        effort: `<limit effort>` or None when missing.
        mimic: name of the joint this one follows (`<mimic joint>`), or None.
        mimic_multiplier, mimic_offset: q = multiplier * q_mimicked + offset.
    """

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None
    mimic: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0

    @property
    def movable(self) -> bool:
        """True for every type but fixed (floating and planar included)."""
        return self.kind != "fixed"

    def motion(self, q: float) -> np.ndarray:
        """(4, 4) motion of the child relative to the joint frame at position q (floating/planar: identity)."""
        out = np.eye(4)
        if self.kind in ("revolute", "continuous"):
            out[:3, :3] = axis_angle(self.axis, q)
        elif self.kind == "prismatic":
            out[:3, 3] = self.axis * q
        return out


@dataclass
class UrdfModel:
    """A parsed, cleaned URDF.

    Attributes:
        path: the URDF file (absolute).
        name: the robot's `name` attribute (may be empty).
        root: the cleaned XML tree's root element.
        links: link name -> UrdfLink, file order.
        joints: joint name -> UrdfJoint, file order.
        root_link: the one link that is no joint's child.
        parent_joint: child link name -> the joint above it.
        child_joints: link name -> joints below it, file order.
        stripped: names of the removed elements (e.g. "transmission", "joint/hardwareInterface").
    """

    path: Path
    name: str
    root: ET.Element
    links: dict[str, UrdfLink]
    joints: dict[str, UrdfJoint]
    root_link: str
    parent_joint: dict[str, UrdfJoint] = field(default_factory=dict)
    child_joints: dict[str, list[UrdfJoint]] = field(default_factory=dict)
    stripped: tuple[str, ...] = ()

    def path_joints(self, base: str, tip: str) -> list[UrdfJoint] | None:
        """Joints from `base` down to `tip` (base first), or None when tip is not below base."""
        out: list[UrdfJoint] = []
        link = tip
        while link != base:
            joint = self.parent_joint.get(link)
            if joint is None:
                return None
            out.append(joint)
            link = joint.parent
        return out[::-1]

    def mimic_group(self) -> set[str]:
        """Joints that follow another joint or are followed by one (typically gripper fingers)."""
        group = set()
        for joint in self.joints.values():
            if joint.mimic is not None:
                group.add(joint.name)
                group.add(joint.mimic)
        return group


def floats_attr(element: ET.Element | None, attr: str, n: int, default: tuple[float, ...], where: str,
                path: Path) -> tuple[float, ...]:
    """`n` whitespace-separated finite numbers from an attribute, or PackError naming `where`."""
    if element is None or element.get(attr) is None:
        return default
    text = element.get(attr, "")
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise PackError(f"{path}: {where}: {attr}={text!r} must be {n} numbers")
    return values


def origin_matrix(element: ET.Element | None, where: str, path: Path) -> np.ndarray:
    """(4, 4) transform of an `<origin xyz rpy>` element (identity when absent)."""
    xyz = floats_attr(element, "xyz", 3, (0.0, 0.0, 0.0), f"{where} <origin>", path)
    rpy = floats_attr(element, "rpy", 3, (0.0, 0.0, 0.0), f"{where} <origin>", path)
    out = np.eye(4)
    out[:3, :3] = rpy_matrix(*rpy)
    out[:3, 3] = xyz
    return out


def _number(element: ET.Element | None, attr: str, where: str, path: Path) -> float | None:
    if element is None or element.get(attr) is None:
        return None
    try:
        value = float(element.get(attr, ""))
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise PackError(f"{path}: {where}: {attr}={element.get(attr)!r} is not a finite number")
    return value


def _default(value: float | None, default: float) -> float:
    return default if value is None else value


def _read_xml(path: Path, text: str | None = None) -> ET.Element:
    """The XML root of the file at `path`, or of `text` when given (`path` then names it in errors)."""
    if text is None and not path.exists():
        raise PackError(f"{path}: URDF file not found")
    if text is None and not path.is_file():
        raise PackError(f"{path}: is not a file; give the path of a .urdf file")
    try:
        root = ET.parse(path).getroot() if text is None else ET.fromstring(text)
    except ET.ParseError as exc:
        raise PackError(f"{path}: not valid XML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PackError(f"{path}: cannot be read: {exc}") from None
    for element in root.iter():
        if isinstance(element.tag, str) and element.tag.startswith("{") and \
                element.tag[1:].split("}")[0] in XACRO_NAMESPACES:
            local = element.tag.split("}")[1]
            raise PackError(f"{path}: unexpanded xacro (found <xacro:{local}>); expand it first: "
                            f"xacro {path.name} > robot.urdf")
    if root.tag != "robot":
        raise PackError(f"{path}: root element is <{root.tag}>, expected <robot>; is this a URDF?")
    return root


def _strip(root: ET.Element) -> list[str]:
    """Remove elements outside the URDF kinematic/geometry subset; return their names."""
    stripped = []
    for child in list(root):
        if child.tag not in ROOT_CHILDREN:
            stripped.append(str(child.tag))
            root.remove(child)
    for kind, allowed in (("link", LINK_CHILDREN), ("joint", JOINT_CHILDREN)):
        for element in root.findall(kind):
            for child in list(element):
                if child.tag not in allowed:
                    stripped.append(f"{kind}/{child.tag}")
                    element.remove(child)
    return sorted(set(stripped))


def _mesh_references(element: ET.Element, tag: str) -> tuple[str, ...]:
    """The `<mesh filename>` of each `<tag>` child of a link ("" for other shapes)."""
    out = []
    for child in element.findall(tag):
        mesh = child.find("geometry/mesh")
        out.append((mesh.get("filename") or "") if mesh is not None else "")
    return tuple(out)


def _joint(element: ET.Element, links: dict[str, UrdfLink], path: Path) -> UrdfJoint:
    name = element.get("name") or ""
    if not name:
        raise PackError(f"{path}: a <joint> has no name attribute")
    where = f"joint {name!r}"
    kind = element.get("type") or ""
    if kind not in JOINT_TYPES:
        raise PackError(f"{path}: {where}: type {kind!r} is not a URDF joint type ({', '.join(JOINT_TYPES)})")
    ends = {}
    for tag in ("parent", "child"):
        node = element.find(tag)
        link = node.get("link") if node is not None else None
        if not link:
            raise PackError(f"{path}: {where}: missing <{tag} link=...>")
        if link not in links:
            raise PackError(f"{path}: {where}: {tag} link {link!r} is not defined")
        ends[tag] = link
    axis = np.array(floats_attr(element.find("axis"), "xyz", 3, (1.0, 0.0, 0.0), f"{where} <axis>", path))
    norm = float(np.linalg.norm(axis))
    if kind in MOVABLE_TYPES and norm < 1e-12:
        raise PackError(f"{path}: {where}: <axis xyz> is zero")
    limit = element.find("limit")
    mimic = element.find("mimic")
    mimic_name = None
    if mimic is not None and kind != "fixed":
        mimic_name = mimic.get("joint") or None
        if mimic_name is None:
            raise PackError(f"{path}: {where}: <mimic> has no joint attribute")
    return UrdfJoint(
        name=name, kind=kind, parent=ends["parent"], child=ends["child"],
        origin=origin_matrix(element.find("origin"), where, path),
        axis=axis / norm if norm > 0 else np.array([1.0, 0.0, 0.0]),
        lower=_number(limit, "lower", f"{where} <limit>", path),
        upper=_number(limit, "upper", f"{where} <limit>", path),
        velocity=_number(limit, "velocity", f"{where} <limit>", path),
        effort=_number(limit, "effort", f"{where} <limit>", path),
        mimic=mimic_name,
        mimic_multiplier=_default(_number(mimic, "multiplier", f"{where} <mimic>", path), 1.0),
        mimic_offset=_default(_number(mimic, "offset", f"{where} <mimic>", path), 0.0),
    )


def parse_urdf(path: str | Path, text: str | None = None) -> UrdfModel:
    """Parse, clean and index a URDF; PackError (one line, naming the file) on any problem.

    `text`: the URDF's text, parsed instead of reading `path` (which then only names it).
    """
    path = Path(path).expanduser().absolute()
    root = _read_xml(path, text)
    stripped = _strip(root)
    links: dict[str, UrdfLink] = {}
    for element in root.findall("link"):
        name = element.get("name") or ""
        if not name:
            raise PackError(f"{path}: a <link> has no name attribute")
        if name in links:
            raise PackError(f"{path}: link {name!r} is defined twice")
        links[name] = UrdfLink(name, element, _mesh_references(element, "collision"),
                               _mesh_references(element, "visual"))
    if not links:
        raise PackError(f"{path}: the <robot> has no <link>")
    joints: dict[str, UrdfJoint] = {}
    parent_joint: dict[str, UrdfJoint] = {}
    child_joints: dict[str, list[UrdfJoint]] = {name: [] for name in links}
    for element in root.findall("joint"):
        joint = _joint(element, links, path)
        if joint.name in joints:
            raise PackError(f"{path}: joint {joint.name!r} is defined twice")
        if joint.child in parent_joint:
            raise PackError(f"{path}: link {joint.child!r} is the child of two joints "
                            f"({parent_joint[joint.child].name!r}, {joint.name!r}); a URDF must be a tree")
        joints[joint.name] = joint
        parent_joint[joint.child] = joint
        child_joints[joint.parent].append(joint)
    for joint in joints.values():
        if joint.mimic is not None and joint.mimic not in joints:
            raise PackError(f"{path}: joint {joint.name!r}: <mimic joint={joint.mimic!r}> names no joint")
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        what = ", ".join(roots[:5]) if roots else "none (the joints form a loop)"
        raise PackError(f"{path}: expected one root link, found {len(roots)}: {what}; a URDF must be one tree")
    model = UrdfModel(path=path, name=root.get("name", ""), root=root, links=links, joints=joints,
                      root_link=roots[0], parent_joint=parent_joint, child_joints=child_joints,
                      stripped=tuple(stripped))
    _check_reachable(model)
    if not any(j.kind in MOVABLE_TYPES for j in joints.values()):
        raise PackError(f"{path}: no movable joint (revolute, continuous or prismatic); "
                        "there is nothing to control")
    return model


def _check_reachable(model: UrdfModel) -> None:
    seen = {model.root_link}
    stack = [model.root_link]
    while stack:
        for joint in model.child_joints[stack.pop()]:
            if joint.child not in seen:
                seen.add(joint.child)
                stack.append(joint.child)
    if len(seen) != len(model.links):
        loose = sorted(set(model.links) - seen)[:5]
        raise PackError(f"{model.path}: links {loose} are not connected to the root link "
                        f"{model.root_link!r} (the joints form a loop)")
