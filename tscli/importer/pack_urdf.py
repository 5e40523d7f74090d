"""Write the URDF of an imported pack and collect each chain link's collision geometry.

The pack's `robot.urdf` is rooted at the chosen base link and keeps:
- the chain links and joints (base -> tip), with `<limit>` rewritten so that every movable joint
  carries lower/upper (not for continuous), effort and the pack's velocity limit;
- links attached to a chain link through fixed joints only (frames such as `tool0`), and those
  fixed joints (their `<limit>` and `<mimic>` removed).
Everything else is left out: links above the base, and subtrees hanging off the chain through
a movable joint (gripper fingers, mimic joints). Their collision geometry is not lost: it is
baked, at the rest position (0 clamped to the limits; mimic joints follow their leader), into
the nearest chain link's mesh. Each chain link that has geometry gets `meshes/<link>.stl` as
both visual and collision mesh, so the pack's URDF shows exactly the collision model.
"""

from __future__ import annotations

import copy
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
import trimesh

from tscli.importer.chain import ChainChoice
from tscli.importer.meshes import link_collision_parts
from tscli.kinematics.urdf import UrdfJoint, UrdfModel, floats_attr

DEFAULT_RGBA = (0.75, 0.75, 0.78, 1.0)
KEPT_JOINT_CHILDREN = ("parent", "child", "origin", "axis", "limit", "dynamics", "safety_controller", "calibration")


@dataclass
class LinkGeometry:
    """Collision geometry gathered for one chain link, in that link's frame.

    Attributes:
        parts: one mesh per collision element (its own and the baked ones).
        rigid: links fixed below this one whose geometry was baked in.
        moving: links below a movable off-chain joint, baked in at the rest position.
    """

    parts: list[trimesh.Trimesh] = field(default_factory=list)
    rigid: list[str] = field(default_factory=list)
    moving: list[str] = field(default_factory=list)


def rest_position(model: UrdfModel, joint: UrdfJoint, depth: int = 0) -> float:
    """Position an off-chain joint is baked at: 0 (or its mimic formula), clamped to its limits."""
    q = 0.0
    if joint.mimic is not None and depth < 16:
        q = joint.mimic_multiplier * rest_position(model, model.joints[joint.mimic], depth + 1) + joint.mimic_offset
    if joint.kind in ("revolute", "prismatic") and joint.lower is not None and joint.upper is not None:
        q = min(max(q, joint.lower), joint.upper)
    return q


def baked_links(model: UrdfModel, chain: ChainChoice, link: str) -> Iterator[tuple[str, np.ndarray, bool]]:
    """The links below chain link `link` off the chain: (name, pose in `link`'s frame with every
    off-chain joint at its rest position, whether a movable joint lies above it)."""
    on_chain = {j.name for j in chain.joints}
    stack = [(j, np.eye(4), False) for j in model.child_joints[link] if j.name not in on_chain]
    while stack:
        joint, above, moved = stack.pop()
        pose = above @ joint.origin @ joint.motion(rest_position(model, joint))
        moved = moved or joint.movable
        yield joint.child, pose, moved
        stack += [(j, pose, moved) for j in model.child_joints[joint.child]]


def collect_geometry(model: UrdfModel, chain: ChainChoice) -> dict[str, LinkGeometry]:
    """Chain link -> its collision parts plus those of the off-chain subtrees below it.

    Raises PackError (from the mesh reader) for a missing or unreadable collision mesh.
    """
    out: dict[str, LinkGeometry] = {}
    for link in chain.links:
        geometry = LinkGeometry(parts=[p.mesh for p in link_collision_parts(model.links[link].element, model.path)])
        for child, pose, moved in baked_links(model, chain, link):
            (geometry.moving if moved else geometry.rigid).append(child)
            for part in link_collision_parts(model.links[child].element, model.path):
                geometry.parts.append(part.mesh.copy().apply_transform(pose))
        out[link] = geometry
    return out


def mesh_file_names(links: list[str]) -> dict[str, str]:
    """link -> `meshes/<safe name>.stl`, unique even when names differ only in odd characters."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for link in links:
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", link) or "link"
        name, i = stem, 1
        while name.lower() in used:
            i += 1
            name = f"{stem}_{i}"
        used.add(name.lower())
        out[link] = f"meshes/{name}.stl"
    return out


def _rgba(model: UrdfModel, link: str) -> tuple[float, ...]:
    """Colour of the link's first visual (inline or named top-level material), else a grey."""
    visual = model.links[link].element.find("visual")
    material = visual.find("material") if visual is not None else None
    if material is None:
        return DEFAULT_RGBA
    color = material.find("color")
    if color is None and material.get("name"):
        for top in model.root.findall("material"):
            if top.get("name") == material.get("name"):
                color = top.find("color")
    try:
        rgba = floats_attr(color, "rgba", 4, DEFAULT_RGBA, f"link {link!r} <color>", model.path)
    except Exception:
        return DEFAULT_RGBA
    return rgba if all(0 <= c <= 1 for c in rgba) else DEFAULT_RGBA


def fixed_frames(model: UrdfModel, chain: ChainChoice) -> list[UrdfJoint]:
    """Fixed joints (and so links) attached below chain links through fixed joints only."""
    on_chain = {j.name for j in chain.joints}
    out = []
    stack = [j for link in chain.links for j in model.child_joints[link] if j.name not in on_chain]
    while stack:
        joint = stack.pop(0)
        if joint.kind != "fixed":
            continue
        out.append(joint)
        stack += model.child_joints[joint.child]
    return out


def _number(x: float) -> str:
    return repr(float(x))


def _link_element(model: UrdfModel, link: str, mesh: str | None) -> ET.Element:
    element = ET.Element("link", {"name": link})
    inertial = model.links[link].element.find("inertial")
    if inertial is not None:
        element.append(copy.deepcopy(inertial))
    elif mesh is not None:
        # PyBullet treats a link without <inertial> as massless; nominal values as in urdf_writer.
        nominal = ET.SubElement(element, "inertial")
        ET.SubElement(nominal, "mass", {"value": "1.0"})
        ET.SubElement(nominal, "inertia", {"ixx": "0.01", "ixy": "0", "ixz": "0", "iyy": "0.01",
                                           "iyz": "0", "izz": "0.01"})
    if mesh is not None:
        visual = ET.SubElement(element, "visual")
        ET.SubElement(ET.SubElement(visual, "geometry"), "mesh", {"filename": mesh})
        material = ET.SubElement(visual, "material", {"name": f"{link}_color"})
        ET.SubElement(material, "color", {"rgba": " ".join(_number(c) for c in _rgba(model, link))})
        collision = ET.SubElement(element, "collision")
        ET.SubElement(ET.SubElement(collision, "geometry"), "mesh", {"filename": mesh})
    return element


def _joint_element(model: UrdfModel, joint: UrdfJoint, velocity: float | None) -> ET.Element:
    original = next(e for e in model.root.findall("joint") if e.get("name") == joint.name)
    element = ET.Element("joint", {"name": joint.name, "type": joint.kind})
    for child in original:
        if child.tag in KEPT_JOINT_CHILDREN and child.tag != "limit":
            element.append(copy.deepcopy(child))
    if joint.kind != "fixed":
        limit = {"effort": _number(joint.effort or 0.0), "velocity": _number(velocity or 0.0)}
        if joint.kind != "continuous":
            limit = {"lower": _number(joint.lower), "upper": _number(joint.upper), **limit}
        ET.SubElement(element, "limit", limit)
    return element


def pack_urdf(model: UrdfModel, chain: ChainChoice, mesh_paths: dict[str, str],
              velocity: dict[str, float]) -> str:
    """The pack's URDF text (see module docstring); `velocity`: movable chain joint -> limit."""
    frames = fixed_frames(model, chain)
    robot = ET.Element("robot", {"name": model.name or chain.base})
    links = list(chain.links) + [j.child for j in frames]
    for link in links:
        robot.append(_link_element(model, link, mesh_paths.get(link)))
    for joint in list(chain.joints) + frames:
        robot.append(_joint_element(model, joint, velocity.get(joint.name)))
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def continuous_limits() -> tuple[float, float]:
    """Position limits given to continuous joints (rad): one full turn each way."""
    return (-2 * math.pi, 2 * math.pi)
