"""Pick the serial chain of an imported URDF: base link, tip (tool) link and the joints between.

Rules (documented in docs/robot-packs.md, "Importing a URDF"):
- base: `--base-link`, else the root link, descending through fixed joints while the link has
  no geometry and exactly one child joint (so `world -> base_link` gives `base_link`).
- tip: `--tip-link`, else the end of the unique longest chain of movable joints below the base.
  Joints in a mimic group (a joint that follows another, or one that is followed: gripper
  fingers) end the automatic search, so a gripper does not become part of the arm. Chains
  are told apart by their last movable joint. A longest chain that ends in gripper-like joints
  (prismatic, or a joint or child link named with finger, gripper or jaw) is stopped before
  them, unless every joint looks like one; longest chains that still end at different joints
  are refused with the candidates listed. From the child of the last movable joint the tip
  goes on to `tool0` when it is fixed below it, else down the fixed joints while there is
  exactly one.
- the chain may contain fixed, revolute, continuous and prismatic joints; floating, planar and
  mimic joints on it are refused.
- flange: a link named `flange` on the chain, else the tip.

`root_pose` gives the base's fixed pose in the URDF's root link (the pack keeps it, so a scene
in the URDF's frame places the robot right).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tscli.errors import PackError
from tscli.kinematics.urdf import MOVABLE_TYPES, UrdfJoint, UrdfModel

GRIPPER_WORDS = ("finger", "gripper", "jaw")
"""Joint or link names with these (lower case) mark a gripper's joint."""


@dataclass(frozen=True)
class ChainChoice:
    """The chosen chain.

    Attributes:
        base, tip, flange: link names (tip is the pack's tool link).
        joints: every joint from base to tip, base first (fixed ones included).
        movable: the movable joints of `joints` (the pack's joint_names, in order).
        links: base, then the child link of each joint in `joints`.
        auto: True when the tip was chosen automatically.
        gripper_joints: movable joints at the end of the longest chain that the automatic
            choice left out because they look like a gripper's (see `is_gripper_joint`).
        gripper_tips: the tips that would include them (one per longest chain).
    """

    base: str
    tip: str
    flange: str
    joints: tuple[UrdfJoint, ...]
    movable: tuple[UrdfJoint, ...]
    links: tuple[str, ...]
    auto: bool
    gripper_joints: tuple[str, ...] = ()
    gripper_tips: tuple[str, ...] = ()


def has_geometry(model: UrdfModel, link: str) -> bool:
    """True when the link has a visual or collision element."""
    return model.links[link].has_geometry


def default_base(model: UrdfModel) -> str:
    """The root, or below it while the link is a bare frame with one fixed child joint."""
    link = model.root_link
    while True:
        children = model.child_joints[link]
        if has_geometry(model, link) or len(children) != 1 or children[0].kind != "fixed":
            return link
        link = children[0].child


def is_gripper_joint(joint: UrdfJoint) -> bool:
    """A movable joint that looks like a gripper's: prismatic, or a joint or child link name
    containing one of GRIPPER_WORDS."""
    names = f"{joint.name} {joint.child}".lower()
    return joint.kind == "prismatic" or any(word in names for word in GRIPPER_WORDS)


def _without_gripper(model: UrdfModel, base: str, end: str) -> tuple[str, tuple[str, ...]]:
    """The chain ending in joint `end`, stopped before its trailing gripper joints: (last joint
    kept, gripper joints left out); nothing is left out when every movable joint looks like one."""
    movable = [j for j in model.path_joints(base, model.joints[end].child) or [] if j.movable]
    keep = len(movable)
    while keep > 0 and is_gripper_joint(movable[keep - 1]):
        keep -= 1
    if keep == 0:
        return end, ()
    return movable[keep - 1].name, tuple(j.name for j in movable[keep:])


def _tip_below(model: UrdfModel, joint: str) -> str:
    """From the child of `joint`: tool0 when it is fixed below it, else down the fixed joints
    while there is exactly one."""
    tip = model.joints[joint].child
    if "tool0" in _fixed_descendants(model, tip):
        return "tool0"
    while True:
        fixed = [j for j in model.child_joints[tip] if j.kind == "fixed"]
        if len(fixed) != 1:
            return tip
        tip = fixed[0].child


def _longest_tip(model: UrdfModel, base: str) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """The tip of the unique longest movable chain below `base` (see module docstring), the
    gripper joints left out at its end, and the tips that would include them."""
    group = model.mimic_group()
    # (link, movable count, last movable joint) for every link reachable outside mimic groups.
    best: dict[str | None, int] = {}
    stack: list[tuple[str, int, str | None]] = [(base, 0, None)]
    while stack:
        link, count, last = stack.pop()
        best[last] = max(best.get(last, 0), count)
        for joint in model.child_joints[link]:
            if joint.name in group:
                continue
            if joint.movable:
                stack.append((joint.child, count + 1, joint.name))
            else:
                stack.append((joint.child, count, last))
    longest = max(best.values())
    if longest == 0:
        raise PackError(f"{model.path}: no movable joint below base link {base!r} "
                        f"(mimic-group joints are not counted); choose --base-link or --tip-link")
    ends = sorted(name for name, count in best.items() if count == longest and name is not None)
    trimmed = {end: _without_gripper(model, base, end) for end in ends}
    kept = sorted({last for last, _ in trimmed.values()})
    if len(kept) > 1:
        tips = ", ".join(model.joints[name].child for name in ends)
        raise PackError(f"{model.path}: {len(ends)} chains of {longest} movable joints start at {base!r}, "
                        f"ending at links {tips}; pick one with --tip-link")
    left_out = tuple(sorted({name for _, names in trimmed.values() for name in names}))
    full_tips = tuple(_tip_below(model, end) for end in ends) if left_out else ()
    return _tip_below(model, kept[0]), left_out, full_tips


def _fixed_descendants(model: UrdfModel, link: str) -> set[str]:
    out: set[str] = set()
    stack = [link]
    while stack:
        for joint in model.child_joints[stack.pop()]:
            if joint.kind == "fixed":
                out.add(joint.child)
                stack.append(joint.child)
    return out


def choose_chain(model: UrdfModel, base_link: str | None = None, tip_link: str | None = None) -> ChainChoice:
    """Base, tip and joints of the chain to import (PackError, one line, when there is none)."""
    for option, name in (("--base-link", base_link), ("--tip-link", tip_link)):
        if name is not None and name not in model.links:
            known = ", ".join(list(model.links)[:12])
            raise PackError(f"{model.path}: {option} {name!r} is not a link of the URDF (links: {known})")
    base = base_link or default_base(model)
    left_out: tuple[str, ...] = ()
    full_tips: tuple[str, ...] = ()
    if tip_link is None:
        tip, left_out, full_tips = _longest_tip(model, base)
    else:
        tip = tip_link
    joints = model.path_joints(base, tip)
    if joints is None:
        raise PackError(f"{model.path}: tip link {tip!r} is not below base link {base!r}")
    for joint in joints:
        if joint.kind not in MOVABLE_TYPES + ("fixed",):
            raise PackError(f"{model.path}: joint {joint.name!r} on the chain {base} -> {tip} is {joint.kind}; "
                            f"only revolute, continuous, prismatic and fixed joints are supported "
                            f"(choose a --base-link below it)")
        if joint.mimic is not None:
            raise PackError(f"{model.path}: joint {joint.name!r} on the chain {base} -> {tip} mimics "
                            f"{joint.mimic!r}; mimic joints on the chain are not supported "
                            f"(choose a --tip-link above it)")
    movable = tuple(j for j in joints if j.movable)
    if not movable:
        raise PackError(f"{model.path}: the chain {base} -> {tip} has no movable joint")
    links = (base,) + tuple(j.child for j in joints)
    flange = "flange" if "flange" in links else tip
    return ChainChoice(base=base, tip=tip, flange=flange, joints=tuple(joints), movable=movable,
                       links=links, auto=tip_link is None, gripper_joints=left_out, gripper_tips=full_tips)


@dataclass(frozen=True)
class RootPose:
    """Where the base link stands in the URDF's tree.

    Attributes:
        link: the root link, or the topmost link reached from the base through fixed joints
            when a movable (or floating) joint lies above the base.
        pose: (4, 4) float64 pose of the base in `link` (the product of the fixed joints' origins).
        joints: the fixed joints between them, root first.
        stopped_at: the movable joint above `link`, or None when `link` is the URDF's root.
    """

    link: str
    pose: np.ndarray
    joints: tuple[str, ...]
    stopped_at: str | None = None


def root_pose(model: UrdfModel, base: str) -> RootPose:
    """The base link's pose in the root link, going up through fixed joints (see RootPose)."""
    link, pose, joints = base, np.eye(4), []
    while link in model.parent_joint:
        joint = model.parent_joint[link]
        if joint.movable:
            return RootPose(link, pose, tuple(reversed(joints)), joint.name)
        pose = joint.origin @ pose
        joints.append(joint.name)
        link = joint.parent
    return RootPose(link, pose, tuple(reversed(joints)))
