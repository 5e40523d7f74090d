"""MoveIt's SRDF (semantic robot description) for `taskspace add-robot --srdf FILE`.

`parse_srdf(path, model)` reads the parts of an SRDF that a robot pack uses and checks every
name against the URDF it describes:

- `<group name>` with `<chain base_link tip_link>` (or `<joint name>` children that form one
  serial path): the planning group's chain gives the default base and tip links;
- `<group_state name group>` with `<joint name value>`: a named configuration of a group; the
  first state of the planning group (or the one asked for) becomes the pack's home;
- `<disable_collisions link1 link2 reason>`: MoveIt's allowed-collision matrix for the robot's
  own links. `pack_allowed_pairs` maps it onto the pack's links (a pack link carries the
  geometry of the links fixed below it, see `pack_urdf`): a pair of pack links is allowed when
  the SRDF disables every pair of their parts that has collision geometry.

Other elements (end effectors, virtual and passive joints, sphere sets) are ignored. A file
that is not XML, has no `<robot>` root, or names a link, joint or group the URDF or SRDF does
not have is refused with one `PackError` line naming the file and the element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from tscli.errors import PackError
from tscli.kinematics.urdf import UrdfModel
from tscli.robots.pack import pair_key


@dataclass(frozen=True)
class SrdfGroup:
    """One planning group.

    Attributes:
        name: the group's name.
        chain: (base link, tip link) of its `<chain>`, or of the serial path its `<joint>`
            elements form when it has only those and one of them is movable (base: the first
            joint's parent, tip: the last joint's child); None otherwise (a group of links,
            subgroups or fixed joints, such as a rigid gripper).
    """

    name: str
    chain: tuple[str, str] | None


@dataclass(frozen=True)
class GroupState:
    """A `<group_state>`: joint name -> value (rad or m), in file order."""

    name: str
    group: str
    joints: dict[str, float]


@dataclass(frozen=True)
class Srdf:
    """The parts of an SRDF a pack uses (see the module docstring).

    Attributes:
        path: the SRDF file.
        robot_name: the `<robot name>` attribute ("" when absent).
        groups: group name -> group, file order.
        states: every `<group_state>`, file order.
        disabled: (link, link) sorted pair -> the `reason` attribute ("" when absent).
    """

    path: Path
    robot_name: str
    groups: dict[str, SrdfGroup] = field(default_factory=dict)
    states: tuple[GroupState, ...] = ()
    disabled: dict[tuple[str, str], str] = field(default_factory=dict)

    def planning_group(self, name: str | None = None) -> SrdfGroup:
        """The group `name`, else the only group with a chain.

        Raises PackError when `name` is unknown or has no chain, or when no group, or more than
        one, has a chain and no name is given.
        """
        if name is not None:
            if name not in self.groups:
                known = ", ".join(self.groups) or "none"
                raise PackError(f"{self.path}: --group {name!r}: no <group name={name!r}> (groups: {known})")
            group = self.groups[name]
            if group.chain is None:
                raise PackError(f"{self.path}: <group name={name!r}> has no <chain> and its <joint> elements do "
                                f"not form one serial path; pick another --group or pass --base-link/--tip-link")
            return group
        chained = [g for g in self.groups.values() if g.chain is not None]
        if not chained:
            raise PackError(f"{self.path}: no <group> has a <chain base_link tip_link> (or joints forming one "
                            f"path); add one or pass --base-link/--tip-link")
        if len(chained) > 1:
            names = ", ".join(g.name for g in chained)
            raise PackError(f"{self.path}: {len(chained)} groups have a chain ({names}); pick one with --group")
        return chained[0]

    def state(self, group: str, name: str | None = None) -> GroupState | None:
        """The first `<group_state>` of `group`, or the one named `name` (PackError if there is none)."""
        mine = [s for s in self.states if s.group == group]
        if name is None:
            return mine[0] if mine else None
        for state in mine:
            if state.name == name:
                return state
        known = ", ".join(s.name for s in mine) or "none"
        raise PackError(f"{self.path}: --home-state {name!r}: no <group_state name={name!r} group={group!r}> "
                        f"(states of {group!r}: {known})")


def _attr(path: Path, element: ET.Element, attr: str, where: str) -> str:
    value = element.get(attr)
    if not value:
        raise PackError(f"{path}: {where}: attribute {attr!r} is missing or empty")
    return value


def _link(path: Path, model: UrdfModel, name: str, where: str) -> str:
    if name not in model.links:
        raise PackError(f"{path}: {where}: link {name!r} is not a link of {model.path.name}")
    return name


def _read_root(path: Path) -> ET.Element:
    if not path.exists():
        raise PackError(f"{path}: SRDF file not found")
    if not path.is_file():
        raise PackError(f"{path}: is not a file; give the path of a .srdf file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise PackError(f"{path}: not valid XML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PackError(f"{path}: cannot be read: {exc}") from None
    if root.tag != "robot":
        raise PackError(f"{path}: root element is <{root.tag}>, expected <robot>; is this an SRDF?")
    return root


def _group(path: Path, model: UrdfModel, element: ET.Element, index: int) -> SrdfGroup:
    name = _attr(path, element, "name", f"<group> #{index + 1}")
    where = f"<group name={name!r}>"
    chains = element.findall("chain")
    if len(chains) > 1:
        raise PackError(f"{path}: {where}: {len(chains)} <chain> elements; a planning group for a pack has one")
    if chains:
        base = _link(path, model, _attr(path, chains[0], "base_link", f"{where} <chain>"), f"{where} <chain>")
        tip = _link(path, model, _attr(path, chains[0], "tip_link", f"{where} <chain>"), f"{where} <chain>")
        if model.path_joints(base, tip) is None:
            raise PackError(f"{path}: {where} <chain>: tip_link {tip!r} is not below base_link {base!r} in "
                            f"{model.path.name}")
        return SrdfGroup(name, (base, tip))
    joints = []
    for joint in element.findall("joint"):
        jname = _attr(path, joint, "name", f"{where} <joint>")
        if jname not in model.joints:
            raise PackError(f"{path}: {where} <joint name={jname!r}>: not a joint of {model.path.name}")
        joints.append(model.joints[jname])
    if element.find("link") is not None or element.find("group") is not None or \
            not any(j.movable for j in joints):
        return SrdfGroup(name, None)
    return SrdfGroup(name, _joint_path(model, joints))


def _joint_path(model: UrdfModel, joints: list) -> tuple[str, str] | None:
    """(base, tip) when the joints all lie on one path from the topmost's parent to the deepest's child."""
    if not joints:
        return None
    depth = {}
    for joint in joints:
        path = model.path_joints(model.root_link, joint.child) or []
        depth[joint.name] = len(path)
    ordered = sorted(joints, key=lambda j: depth[j.name])
    base, tip = ordered[0].parent, ordered[-1].child
    on_path = {j.name for j in model.path_joints(base, tip) or []}
    if not all(j.name in on_path for j in joints):
        return None
    return base, tip


def _state(path: Path, model: UrdfModel, element: ET.Element, index: int, groups: dict[str, SrdfGroup]) -> GroupState:
    name = _attr(path, element, "name", f"<group_state> #{index + 1}")
    where = f"<group_state name={name!r}>"
    group = _attr(path, element, "group", where)
    if group not in groups:
        raise PackError(f"{path}: {where}: group {group!r} is not a <group> of the SRDF")
    values: dict[str, float] = {}
    for joint in element.findall("joint"):
        jname = _attr(path, joint, "name", f"{where} <joint>")
        jwhere = f"{where} <joint name={jname!r}>"
        if jname not in model.joints:
            raise PackError(f"{path}: {jwhere}: not a joint of {model.path.name}")
        if jname in values:
            raise PackError(f"{path}: {jwhere}: given twice")
        text = _attr(path, joint, "value", jwhere)
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise PackError(f"{path}: {jwhere}: value={text!r} must be one finite number (rad, m for prismatic)")
        values[jname] = value
    return GroupState(name, group, values)


def parse_srdf(path: str | Path, model: UrdfModel) -> Srdf:
    """Read the SRDF at `path` and check it against `model` (see the module docstring).

    Raises PackError (one line, naming the file and element) when the file is missing, is not
    XML or has no `<robot>` root, or when a group, chain, group state or disabled pair names a
    link, joint or group that does not exist.
    """
    path = Path(path).expanduser().absolute()
    root = _read_root(path)
    groups: dict[str, SrdfGroup] = {}
    for i, element in enumerate(root.findall("group")):
        group = _group(path, model, element, i)
        if group.name in groups:
            raise PackError(f"{path}: <group name={group.name!r}> is defined twice")
        groups[group.name] = group
    states = tuple(_state(path, model, e, i, groups) for i, e in enumerate(root.findall("group_state")))
    disabled: dict[tuple[str, str], str] = {}
    for i, element in enumerate(root.findall("disable_collisions")):
        where = f"<disable_collisions> #{i + 1}"
        a = _attr(path, element, "link1", where)
        b = _attr(path, element, "link2", where)
        where = f"<disable_collisions link1={a!r} link2={b!r}>"
        _link(path, model, a, where)
        _link(path, model, b, where)
        if a != b:
            disabled.setdefault(pair_key(a, b), element.get("reason", ""))
    return Srdf(path=path, robot_name=root.get("name", ""), groups=groups, states=states, disabled=disabled)


def home_from_state(srdf: Srdf, state: GroupState, joint_names: tuple[str, ...],
                    lower: tuple[float, ...], upper: tuple[float, ...]) -> tuple[float, ...]:
    """The state's values in the order of `joint_names` (the pack's movable joints).

    Raises PackError when the state gives a value for a joint that is not one of them, misses
    one of them, or puts one outside its limits.
    """
    where = f"<group_state name={state.name!r} group={state.group!r}>"
    extra = [name for name in state.joints if name not in joint_names]
    missing = [name for name in joint_names if name not in state.joints]
    if extra or missing:
        detail = "; ".join(part for part in (
            f"missing {', '.join(missing)}" if missing else "",
            f"not movable joints of the chain: {', '.join(extra)}" if extra else "") if part)
        raise PackError(f"{srdf.path}: {where}: gives {len(state.joints)} joint values, the chain has "
                        f"{len(joint_names)} movable joints ({detail}); fix the state or pick another with "
                        f"--home-state")
    home = []
    for name, lo, hi in zip(joint_names, lower, upper):
        value = state.joints[name]
        if not lo <= value <= hi:
            raise PackError(f"{srdf.path}: {where} <joint name={name!r}>: value {value} is outside the joint's "
                            f"limits [{lo}, {hi}]")
        home.append(value)
    return tuple(home)


@dataclass(frozen=True)
class MappedPairs:
    """The SRDF's disabled pairs on the pack's links.

    Attributes:
        allowed: pack link pair -> comment (the SRDF reasons of its part pairs).
        partial: pack link pairs still checked although the SRDF disables some of their part
            pairs -> (disabled part pairs, part pairs with geometry).
    """

    allowed: dict[tuple[str, str], str]
    partial: dict[tuple[str, str], tuple[int, int]]


def pack_allowed_pairs(srdf: Srdf, members: dict[str, tuple[str, ...]]) -> MappedPairs:
    """Map the SRDF's disabled pairs onto pack links.

    Args:
        srdf: the parsed SRDF.
        members: pack link -> the URDF links whose collision geometry it carries (itself
            included when it has geometry of its own); links without collision geometry are
            left out.

    A pack pair (P, Q) is allowed when every pair (a, b), a of P's members, b of Q's, is
    disabled, as MoveIt would skip each of them. When only some are, the pair stays checked
    (its geometry is one rigid body; see `MappedPairs.partial`).
    """
    allowed: dict[tuple[str, str], str] = {}
    partial: dict[tuple[str, str], tuple[int, int]] = {}
    links = list(members)
    for i, p in enumerate(links):
        for q in links[i + 1:]:
            parts = [pair_key(a, b) for a in members[p] for b in members[q]]
            if not parts:
                continue
            reasons = [srdf.disabled[part] for part in parts if part in srdf.disabled]
            key = pair_key(p, q)
            if len(reasons) == len(parts):
                kinds = sorted({r or "no reason" for r in reasons})
                count = f", {len(parts)} part pairs" if len(parts) > 1 else ""
                allowed[key] = f"srdf: {', '.join(kinds)}{count}"
            elif reasons:
                partial[key] = (len(reasons), len(parts))
    return MappedPairs(allowed, partial)
