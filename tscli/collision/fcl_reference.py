"""Exact reference for the feasibility check: python-fcl on the pack's collision meshes.

The same categories as `FeasibilityReport`, decided on the exact geometry: link meshes as FCL
BVH models (loaded with trimesh), the tool's capsules, obstacles as FCL primitives and the floor
as a large box whose top face is the floor plane. One Python loop over configurations: this is
the yardstick for the batched torch check and its benchmark baseline, not a fast path.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np
import trimesh

from tscli.collision.model import CollisionModel
from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Obstacles
from tscli.errors import PackError
from tscli.robots.pack import Capsule, RobotPack

FLOOR_SIZE = 100.0
"""Edge length (m) of the box that stands for the floor half-space."""


@dataclass
class FclResult:
    """Per-configuration booleans (B,) from the exact mesh checks (numpy)."""

    self_collision: np.ndarray
    obstacle_collision: np.ndarray
    tool_collision: np.ndarray
    floor_violation: np.ndarray
    workspace_violation: np.ndarray

    CATEGORIES = ("self_collision", "obstacle_collision", "tool_collision", "floor_violation", "workspace_violation")


def capsule_object(cap: Capsule) -> tuple[fcl.CollisionGeometry, np.ndarray]:
    """An FCL capsule (or sphere, for a zero-length segment) and its pose in the capsule's frame."""
    p0, p1 = np.asarray(cap.p0, dtype=float), np.asarray(cap.p1, dtype=float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    offset = np.eye(4)
    offset[:3, 3] = 0.5 * (p0 + p1)
    if length < 1e-12:
        return fcl.Sphere(cap.radius), offset
    offset[:3, :3] = rotation_z_to(axis / length)
    return fcl.Capsule(cap.radius, length), offset


def rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) that maps +z onto the unit vector `direction`."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, direction)
    c = float(z @ direction)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * (1.0 / (1.0 + c))


def mesh_object(path) -> fcl.BVHModel:
    """An FCL BVH model of a mesh file (link frame)."""
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise PackError(f"{path}: cannot load collision mesh: {exc}") from None
    bvh = fcl.BVHModel()
    bvh.beginModel(len(mesh.vertices), len(mesh.faces))
    bvh.addSubModel(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
    bvh.endModel()
    return bvh


def _transform(pose: np.ndarray) -> fcl.Transform:
    return fcl.Transform(pose[:3, :3], pose[:3, 3])


class FclReference:
    """Exact per-configuration checks of the categories of a `CollisionModel`.

    Attributes:
        model: the torch model whose pair lists, tool, floor and workspace settings it mirrors.
        links: link name → FCL collision object of its mesh.
        tool: (FCL object, offset in the tool link frame) per tool capsule.
    """

    def __init__(self, pack: RobotPack, model: CollisionModel):
        self.model = model
        self.links = {link.link: fcl.CollisionObject(mesh_object(link.mesh), fcl.Transform()) for link in pack.links}
        self.tool = []
        for cap in model.tool.capsules:
            geom, offset = capsule_object(cap)
            self.tool.append((fcl.CollisionObject(geom, fcl.Transform()), offset))
        self.index = {name: i for i, name in enumerate(model.link_names)}
        self.tool_index = model.tool_link_index
        cfg = model.config
        self.floor = None
        if cfg.floor_z is not None:
            self.floor = fcl.CollisionObject(
                fcl.Box(FLOOR_SIZE, FLOOR_SIZE, FLOOR_SIZE),
                fcl.Transform(np.eye(3), np.array([0.0, 0.0, cfg.floor_z - FLOOR_SIZE / 2])),
            )
        self.request = fcl.CollisionRequest(num_max_contacts=1)

    def _hit(self, a: fcl.CollisionObject, b: fcl.CollisionObject) -> bool:
        return fcl.collide(a, b, self.request, fcl.CollisionResult()) > 0

    def check(self, link_poses: np.ndarray, obstacles: Obstacles | None = None) -> FclResult:
        """Booleans per configuration for link poses (B, L, 4, 4) over `model.link_names`."""
        poses = np.asarray(link_poses, dtype=np.float64)
        batch = poses.shape[0]
        obs = _obstacle_objects(obstacles, batch)
        out = {name: np.zeros(batch, dtype=bool) for name in FclResult.CATEGORIES}
        m, cfg = self.model, self.model.config
        for b in range(batch):
            for name, obj in self.links.items():
                obj.setTransform(_transform(poses[b, self.index[name]]))
            tool_pose = poses[b, self.tool_index]
            for obj, offset in self.tool:
                obj.setTransform(_transform(tool_pose @ offset))
            tools = [obj for obj, _ in self.tool]
            out["self_collision"][b] = any(self._hit(self.links[x], self.links[y]) for x, y in m.self_link_pairs)
            out["obstacle_collision"][b] = any(self._hit(link, o) for link in self.links.values() for o in obs[b])
            targets = obs[b] + [self.links[name] for name in m.tool_links]
            out["tool_collision"][b] = any(self._hit(t, o) for t in tools for o in targets)
            if self.floor is not None:
                movers = [self.links[name] for name in m.floor_links] + tools
                out["floor_violation"][b] = any(self._hit(x, self.floor) for x in movers)
            if cfg.workspace_lo is not None and cfg.workspace_hi is not None:
                pos = tool_pose[:3, 3]
                out["workspace_violation"][b] = bool(
                    (pos < np.asarray(cfg.workspace_lo)).any() or (pos > np.asarray(cfg.workspace_hi)).any()
                )
        return FclResult(**out)


def _obstacle_objects(obstacles: Obstacles | None, batch: int) -> list[list[fcl.CollisionObject]]:
    """FCL objects of the valid obstacles of every env (a list per configuration)."""
    if obstacles is None or obstacles.count == 0:
        return [[] for _ in range(batch)]
    obstacles = obstacles.expand(batch)
    kind = obstacles.kind.cpu().numpy()
    pose = obstacles.pose.detach().cpu().double().numpy()
    size = obstacles.size.detach().cpu().double().numpy()
    valid = obstacles.valid.cpu().numpy()
    out = []
    for b in range(batch):
        objs = []
        for k in np.flatnonzero(valid[b]):
            s = size[b, k]
            if kind[b, k] == BOX:
                geom = fcl.Box(2 * s[0], 2 * s[1], 2 * s[2])
            elif kind[b, k] == SPHERE:
                geom = fcl.Sphere(s[0])
            elif kind[b, k] == CYLINDER:
                geom = fcl.Cylinder(s[0], 2 * s[1])
            else:
                continue
            objs.append(fcl.CollisionObject(geom, _transform(pose[b, k])))
        out.append(objs)
    return out
