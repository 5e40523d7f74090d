"""Exact reference for the feasibility check: python-fcl on the pack's collision meshes.

The same categories as `FeasibilityReport`, decided on the exact geometry: link meshes as FCL
BVH models (loaded with trimesh), the tool's capsules, obstacles as FCL primitives and the floor
as a large box whose top face is the floor plane. One Python loop over configurations: this is
the yardstick for the batched torch check and its benchmark baseline, not a fast path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import fcl
import numpy as np
import trimesh

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Obstacles
from tscli.errors import PackError
from tscli.kinematics.rotations_np import rotation_z_to
from tscli.robots.pack import RobotPack

if TYPE_CHECKING:
    from tscli.collision.model import CollisionModel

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


def _transform(pose: np.ndarray) -> fcl.Transform:
    return fcl.Transform(pose[:3, :3], pose[:3, 3])


def winding_number(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Generalised winding number (N,) of points (N, 3) w.r.t. a closed mesh's triangles (F, 3, 3).

    About 1 inside, 0 outside (Van Oosterom–Strackee solid angles summed over the faces).
    """
    rel = triangles[None, :, :, :] - points[:, None, None, :]  # (N, F, 3, 3)
    a, b, c = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    num = np.einsum("nfi,nfi->nf", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("nfi,nfi->nf", a, b) * lc + np.einsum("nfi,nfi->nf", b, c) * la
    den += np.einsum("nfi,nfi->nf", c, a) * lb
    return np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)


class Body:
    """A solid for the reference: an FCL object plus an exact point-in-solid test.

    FCL's mesh tests only find intersecting surfaces, so a body wholly inside another is not
    reported by `fcl.collide`; `touches` adds the containment case (one point of either body
    inside the other), which makes the reference decide on volumes, like the capsule check.

    Attributes:
        obj: the FCL collision object (its transform is the body's pose).
        kind: "mesh", "box", "sphere", "cylinder" or "capsule".
        params: shape data in the body frame (triangles for meshes, sizes for primitives).
        lo, hi: bounding box in the body frame, a cheap pre-test for containment.
        anchor: a point of the body, body frame.
    """

    def __init__(self, geom, kind: str, params, lo: np.ndarray, hi: np.ndarray, anchor: np.ndarray):
        self.obj = fcl.CollisionObject(geom, fcl.Transform())
        self.kind, self.params, self.lo, self.hi, self.anchor = kind, params, lo, hi, anchor
        self.pose = np.eye(4)

    def set_pose(self, pose: np.ndarray) -> None:
        self.pose = pose
        self.obj.setTransform(_transform(pose))

    def point(self) -> np.ndarray:
        """A point of the body in the world frame."""
        return self.pose[:3, :3] @ self.anchor + self.pose[:3, 3]

    def contains(self, world: np.ndarray) -> bool:
        """Exact: is the world point inside (or on) the body?"""
        p = self.pose[:3, :3].T @ (world - self.pose[:3, 3])
        if (p < self.lo).any() or (p > self.hi).any():
            return False
        if self.kind == "mesh":
            return bool(abs(winding_number(p[None], self.params)[0]) > 0.5)
        if self.kind == "box":
            return bool((np.abs(p) <= self.params).all())
        if self.kind == "sphere":
            return bool(np.linalg.norm(p) <= self.params)
        if self.kind == "cylinder":
            r, half = self.params
            return bool(np.hypot(p[0], p[1]) <= r and abs(p[2]) <= half)
        r, half = self.params  # capsule along z, centred
        return bool(np.linalg.norm([p[0], p[1], max(abs(p[2]) - half, 0.0)]) <= r)


DEGENERATE_AREA = 1e-12
"""Faces with less area than this times the squared bounding-box diagonal count as degenerate."""


def degenerate_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: faces of (near) zero area (collinear or repeated corners).

    They add nothing to the surface nor to a winding number, but FCL's primitive-vs-triangle
    tests report contacts with them that are not there (a sphere 57 mm from such a mesh
    "touching" it), so `mesh_body` leaves them out of the BVH.
    """
    if len(faces) == 0:
        return np.zeros(0, dtype=bool)
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    diag = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    return area <= DEGENERATE_AREA * diag * diag


def mesh_body(path) -> Body:
    """A body of a closed mesh file (link frame), without its degenerate faces."""
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise PackError(f"{path}: cannot load collision mesh: {exc}") from None
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    f = f[~degenerate_faces(v, f)]
    bvh = fcl.BVHModel()
    bvh.beginModel(len(v), len(f))
    bvh.addSubModel(v, f.astype(np.int32))
    bvh.endModel()
    return Body(bvh, "mesh", v[f], v.min(axis=0), v.max(axis=0), v[0])


def primitive_body(kind: int | str, size: np.ndarray) -> Body:
    """A body of an obstacle primitive (sizes as in `tscli.collision.obstacles`) or a capsule."""
    if kind == BOX:
        h = np.asarray(size[:3], dtype=float)
        return Body(fcl.Box(*(2 * h)), "box", h, -h, h, np.zeros(3))
    if kind == SPHERE:
        r = float(size[0])
        return Body(fcl.Sphere(r), "sphere", r, -np.full(3, r), np.full(3, r), np.zeros(3))
    if kind == CYLINDER:
        r, half = float(size[0]), float(size[1])
        ext = np.array([r, r, half])
        return Body(fcl.Cylinder(r, 2 * half), "cylinder", (r, half), -ext, ext, np.zeros(3))
    if kind == "capsule":
        r, half = float(size[0]), float(size[1])
        ext = np.array([r, r, half + r])
        return Body(fcl.Capsule(r, 2 * half), "capsule", (r, half), -ext, ext, np.zeros(3))
    raise ValueError(f"unknown primitive kind {kind!r}")


def tool_bodies(capsules) -> list[tuple[Body, np.ndarray]]:
    """(body, offset (4, 4) in the tool link frame) per tool capsule (a sphere where its ends meet)."""
    out = []
    for cap in capsules:
        p0, p1 = np.asarray(cap.p0, dtype=float), np.asarray(cap.p1, dtype=float)
        half = 0.5 * float(np.linalg.norm(p1 - p0))
        offset = np.eye(4)
        offset[:3, 3] = 0.5 * (p0 + p1)
        if half > 1e-12:
            offset[:3, :3] = rotation_z_to((p1 - p0) / (2 * half))
            body = primitive_body("capsule", np.array([cap.radius, half]))
        else:
            body = primitive_body(SPHERE, np.array([cap.radius]))
        out.append((body, offset))
    return out


def touches(a: Body, b: Body, request: fcl.CollisionRequest) -> bool:
    """Exact solid-vs-solid overlap: surfaces intersect, or one body lies inside the other."""
    if fcl.collide(a.obj, b.obj, request, fcl.CollisionResult()) > 0:
        return True
    return b.contains(a.point()) or a.contains(b.point())


class FclReference:
    """Exact per-configuration checks of the categories of a `CollisionModel`.

    Attributes:
        model: the torch model whose pair lists, tool, floor and workspace settings it mirrors.
        links: link name → body of its mesh.
        tool: (body, offset in the tool link frame) per tool capsule.
        floor: a box below the floor plane (None without a floor check).
    """

    def __init__(self, pack: RobotPack, model: CollisionModel):
        self.model = model
        self.links = {link.link: mesh_body(link.mesh) for link in pack.links}
        self.tool = tool_bodies(model.tool.capsules)
        self.index = {name: i for i, name in enumerate(model.link_names)}
        self.tool_index = model.tool_link_index
        cfg = model.config
        self.floor = None
        if cfg.floor_z is not None:
            self.floor = primitive_body(BOX, np.full(3, FLOOR_SIZE / 2))
            pose = np.eye(4)
            pose[2, 3] = cfg.floor_z - FLOOR_SIZE / 2
            self.floor.set_pose(pose)
        self.request = fcl.CollisionRequest(num_max_contacts=1)

    def check(self, link_poses: np.ndarray, obstacles: Obstacles | None = None) -> FclResult:
        """Booleans per configuration for link poses (B, L, 4, 4) over `model.link_names`."""
        poses = np.asarray(link_poses, dtype=np.float64)
        batch = poses.shape[0]
        obs = _obstacle_bodies(obstacles, batch)
        out = {name: np.zeros(batch, dtype=bool) for name in FclResult.CATEGORIES}
        m, cfg, req = self.model, self.model.config, self.request
        for b in range(batch):
            for name, body in self.links.items():
                body.set_pose(poses[b, self.index[name]])
            tool_pose = poses[b, self.tool_index]
            for body, offset in self.tool:
                body.set_pose(tool_pose @ offset)
            tools = [body for body, _ in self.tool]
            links = self.links
            out["self_collision"][b] = any(touches(links[x], links[y], req) for x, y in m.self_link_pairs)
            out["obstacle_collision"][b] = any(touches(link, o, req) for link in links.values() for o in obs[b])
            targets = obs[b] + [links[name] for name in m.tool_links]
            out["tool_collision"][b] = any(touches(t, o, req) for t in tools for o in targets)
            if self.floor is not None:
                movers = [links[name] for name in m.floor_links] + tools
                out["floor_violation"][b] = any(touches(x, self.floor, req) for x in movers)
            if cfg.workspace_lo is not None and cfg.workspace_hi is not None:
                pos = tool_pose[:3, 3]
                out["workspace_violation"][b] = bool(
                    (pos < np.asarray(cfg.workspace_lo)).any() or (pos > np.asarray(cfg.workspace_hi)).any()
                )
        return FclResult(**out)


def _obstacle_bodies(obstacles: Obstacles | None, batch: int) -> list[list[Body]]:
    """Bodies of the valid obstacles of every env (a list per configuration)."""
    if obstacles is None or obstacles.count == 0:
        return [[] for _ in range(batch)]
    obstacles = obstacles.expand(batch)
    kind = obstacles.kind.cpu().numpy()
    pose = obstacles.pose.detach().cpu().double().numpy()
    size = obstacles.size.detach().cpu().double().numpy()
    valid = obstacles.valid.cpu().numpy()
    out = []
    for b in range(batch):
        bodies = []
        for k in np.flatnonzero(valid[b]):
            body = primitive_body(int(kind[b, k]), size[b, k])
            body.set_pose(pose[b, k])
            bodies.append(body)
        out.append(bodies)
    return out
