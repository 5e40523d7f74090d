"""`add-robot --collision-urdf FILE`: a second URDF of the same robot whose `<collision>` elements
(spheres, boxes, cylinders, capsules, meshes) are the fast model's geometry instead of capsules
fitted to the meshes (VAMP's spherized URDFs are such files).

Each chain link gets one capsule per collision element of its own and of the links fixed below it
in that URDF (placed there at rest, as the importer bakes meshes): a sphere is a capsule of zero
length, a cylinder or capsule the capsule around it, a box the capsule along its longest side that
holds it, a mesh the one capsule `fit_capsule` fits to its vertices. The two-level check needs the
fast model to enclose the pack's meshes (no contact is missed); the pack builder grows a link's
capsules until they do (`PackSpec.capsules_grow`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tscli.collision.capsule_fit import fit_capsule
from tscli.errors import PackError
from tscli.importer.chain import ChainChoice
from tscli.importer.meshes import geometry_mesh, primitive_size
from tscli.importer.pack_urdf import baked_links
from tscli.kinematics.urdf import UrdfModel, origin_matrix, parse_urdf
from tscli.robots.pack import Capsule


def _capsule(shape, pose: np.ndarray, urdf: Path, where: str, geometry) -> Capsule:
    """The capsule (in the chain link frame) holding one collision element placed at `pose`."""
    tag = shape.tag

    def point(v) -> tuple[float, float, float]:
        p = pose @ np.array([*v, 1.0])
        return (float(p[0]), float(p[1]), float(p[2]))

    if tag == "mesh":
        mesh, _ = geometry_mesh(geometry, urdf, where)
        cap = fit_capsule(np.asarray(mesh.vertices, dtype=np.float64), margin=0.0)
        return Capsule(point(cap.p0), point(cap.p1), cap.radius)
    size = primitive_size(shape, urdf, where)
    if tag == "sphere":
        return Capsule(point((0, 0, 0)), point((0, 0, 0)), float(size[0]))
    if tag in ("cylinder", "capsule"):
        radius, length = size
        return Capsule(point((0, 0, -length / 2)), point((0, 0, length / 2)), float(radius))
    axis = int(np.argmax(size))  # a box: the capsule along its longest side
    others = [s for i, s in enumerate(size) if i != axis]
    end = np.zeros(3)
    end[axis] = size[axis] / 2
    return Capsule(point(-end), point(end), 0.5 * math.hypot(*others))


def _link_capsules(model: UrdfModel, link: str, pose: np.ndarray) -> list[Capsule]:
    out = []
    for i, collision in enumerate(model.links[link].element.findall("collision")):
        where = f"link {link!r} <collision> #{i + 1}"
        geometry = collision.find("geometry")
        shape = next(iter(geometry), None) if geometry is not None else None
        if shape is None:
            raise PackError(f"{model.path}: {where}: has no geometry")
        out.append(_capsule(shape, pose @ origin_matrix(collision.find("origin"), where, model.path), model.path,
                            where, geometry))
    return out


def collision_urdf_capsules(path: Path, chain: ChainChoice) -> dict[str, tuple[Capsule, ...]]:
    """Chain link → the capsules of FILE's collision elements (see the module docstring).

    Raises PackError (one line naming FILE) when it is not a URDF, lacks a link or joint of the
    chain, or none of the chain's links has a collision element in it.
    """
    model = parse_urdf(path)
    for link in chain.links:
        if link not in model.links:
            raise PackError(f"{model.path}: --collision-urdf: no link {link!r} (a link of the chain "
                            f"{chain.base} -> {chain.tip}); fix: give a URDF of the same robot")
    for joint in chain.joints:
        if joint.name not in model.joints:
            raise PackError(f"{model.path}: --collision-urdf: no joint {joint.name!r} of the chain; fix: give a URDF "
                            f"of the same robot")
    out: dict[str, tuple[Capsule, ...]] = {}
    for link in chain.links:
        caps = _link_capsules(model, link, np.eye(4))
        for child, pose, _ in baked_links(model, chain, link):
            caps += _link_capsules(model, child, pose)
        if caps:
            out[link] = tuple(caps)
    if not out:
        raise PackError(f"{model.path}: --collision-urdf: no link of the chain {chain.base} -> {chain.tip} has a "
                        f"<collision> element; fix: give the URDF whose collision geometry the fast check should use")
    return out
