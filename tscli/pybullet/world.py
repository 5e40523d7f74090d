"""`PyBulletWorld`: one headless PyBullet client holding one robot per env slot.

Layout: slot i's robot has its base_link frame at world (i * spacing_m, 0, 0), identity
orientation, so robots of different slots never touch; every pose a caller gives or gets is in
that slot's base frame. One floor plane (world z = floor_z_m) serves all slots.

Per slot the world holds the robot (from its pack URDF, fixed base; contact queries use margin-0
"ghost" hulls of its link meshes, see `tscli.pybullet.robot_body`), up to K obstacle bodies (boxes, spheres, cylinders; unused ones parked far below), the tool capsules
(bodies that follow the tool link), and, when built with `visuals=True`, a target frame marker,
a workspace outline and a tool-path trace for rendering.

Kinematic mode: `set_configuration(s)` places the robot exactly; `contacts(slot)` answers from
explicit closest-point queries (`tscli.pybullet.contacts`). Dynamic mode: `step_position_control`
drives PyBullet's position motors with the pack's velocity limits and steps the simulation.
Calls loop over the given slots: PyBullet's API is per body.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from typing import TYPE_CHECKING, Iterator, Mapping, Sequence

import numpy as np
import pybullet as p
import torch
from PIL import Image

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Obstacles
from tscli.collision.tool import ToolGeometry
from tscli.robots.pack import RobotPack
from tscli.pybullet.contacts import CATEGORIES, Contact, min_distances, slot_contacts
from tscli.pybullet.errors import SimError
from tscli.pybullet.markers import PARK_Z, PathTrace, box_outline_parts, frame_parts, grid_texture
from tscli.pybullet.robot_body import RobotBody
from tscli.pybullet.shapes import CAPSULE, OBSTACLE_RGBA, TOOL_RGBA, ShapeFactory
from tscli.pybullet.slot import ObstacleBody, Slot, ToolBody

if TYPE_CHECKING:
    from tscli.collision.model import CollisionModel
from tscli.pybullet.transforms import as_numpy as _np
from tscli.pybullet.transforms import matrix_to_pose, segment_frame, translation

FLOOR_RGBA = (0.50, 0.53, 0.57, 1.0)
GRID_CELL = 0.25
"""Floor grid cell size (× the largest reach)."""
ISOLATE_SHIFT_M = 1000.0
"""How far `isolate` moves the other slots (along y) while one slot is rendered."""


def pack_reach(pack: RobotPack) -> float:
    """The reach (m) used to scale markers and spacing: measured if the pack has it, else the data sheet's."""
    return float(pack.datasheet.reach_measured_m or pack.datasheet.reach_m)


class PyBulletWorld:
    """A DIRECT (headless) PyBullet client with one robot per env slot.

    Attributes:
        client: PyBullet physics client id.
        packs: the robot pack of each slot.
        spacing_m: distance between neighbouring robot bases along world x (m).
        floor_z_m: floor height (m), the same in every base frame (bases stand at z = 0).
        tool: tool capsules attached to each slot's tool link (`ToolGeometry`).
        visuals: markers (target frame, workspace outline, path) and obstacle/tool colours exist.
        time_step_s: physics time step of `step_position_control`.
        contact_queries: robots carry contact ghosts and tool bodies, so `contacts` works
            (False: lighter world for pure simulation / baselines; `contacts` raises).
        models: the caller's collision models by pack id (an env's), whose tool pairs the tool
            bodies then test; a pack without one gets a model built here.
        slots: per-slot bodies (`tscli.pybullet.slot.Slot`).
        floor: floor body id.
    """

    def __init__(
        self,
        packs: Sequence[RobotPack],
        spacing_m: float | None = None,
        tool: ToolGeometry | None = None,
        floor_z_m: float = 0.0,
        visuals: bool = False,
        gui: bool = False,
        time_step_s: float = 1.0 / 240.0,
        gravity: float = -9.81,
        contact_queries: bool = True,
        models: Mapping[str, CollisionModel] | None = None,
    ):
        if not packs:
            raise SimError("PyBulletWorld needs at least one robot pack")
        self.packs = list(packs)
        reach = max(pack_reach(pk) for pk in self.packs)
        self.spacing_m = float(spacing_m) if spacing_m is not None else 3.0 * reach
        if self.spacing_m <= 2.0 * reach:
            raise SimError(f"spacing_m={self.spacing_m:.3f} m lets robots of reach {reach:.3f} m touch; use > {2 * reach:.3f}")
        self.floor_z_m = float(floor_z_m)
        self.tool = ToolGeometry.default() if tool is None else tool
        self.visuals = visuals
        self.time_step_s = float(time_step_s)
        self.contact_queries = contact_queries
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise SimError("PyBullet could not open a physics client")
        p.setGravity(0.0, 0.0, gravity, physicsClientId=self.client)
        p.setPhysicsEngineParameter(fixedTimeStep=self.time_step_s, physicsClientId=self.client)
        self.shapes = ShapeFactory(self.client)
        self._skip_cache: dict[str, set[str]] = {}
        self._models = dict(models or {})
        self.floor = self._make_floor(len(self.packs), reach)
        self.slots: list[Slot] = []
        for i, pack in enumerate(self.packs):
            self.slots.append(self._make_slot(i, pack))

    # ---------------------------------------------------------------- construction
    def _make_floor(self, count: int, reach: float) -> int:
        c = self.client
        col = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        vis = -1
        x_lo, x_hi = -8.0 * reach, (count - 1) * self.spacing_m + 8.0 * reach
        if self.visuals:
            half = (0.5 * (x_hi - x_lo), 8.0 * reach, 0.005)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=FLOOR_RGBA,
                                      visualFramePosition=(0.0, 0.0, -0.005), physicsClientId=c)
        pose = translation((0.5 * (x_lo + x_hi), 0.0, self.floor_z_m))
        body = self.shapes.body(col, vis, pose)
        if self.visuals:
            cell = GRID_CELL * reach
            texture = grid_texture(max(1, round((x_hi - x_lo) / cell)), max(1, round(16.0 * reach / cell)))
            with tempfile.TemporaryDirectory() as tmp:
                path = os.path.join(tmp, "floor_grid.png")
                Image.fromarray(texture).save(path)
                tex = p.loadTexture(path, physicsClientId=c)
            p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=(1, 1, 1, 1), physicsClientId=c)
        return body

    def _make_slot(self, index: int, pack: RobotPack) -> Slot:
        robot = RobotBody.load(pack, self.client, (index * self.spacing_m, 0.0, 0.0), ghosts=self.contact_queries)
        tool_link = self.tool.link or pack.tool_link
        if tool_link not in robot.link_index:
            raise SimError(f"tool link {tool_link!r} is not a link of {pack.id} ({pack.urdf.name})")
        unknown = set(self.tool.skip_links or ()) - set(pack.link_names)
        if unknown:
            raise SimError(f"tool.skip_links: {sorted(unknown)} are not collision links of {pack.id}")
        li = robot.link_index
        skip = self._tool_skip_links(pack) if self.contact_queries else set(pack.link_names)
        slot = Slot(
            index=index,
            robot=robot,
            tool_link=tool_link,
            tool_links=[li[n] for n in pack.link_names if n not in skip],
            self_pairs=[(li[a], li[b]) for a, b in pack.checked_pairs()],
            floor_links=[li[n] for n in pack.link_names if robot.movable_depth[n] > 0],
        )
        for cap in self.tool.capsules if self.contact_queries or self.visuals else ():
            offset, length = segment_frame(cap.p0, cap.p1)
            size = (cap.radius, length, 0.0)
            vis = self.shapes.visual(CAPSULE, size, TOOL_RGBA) if self.visuals else -1
            body = self.shapes.body(self.shapes.collision(CAPSULE, size), vis, np.eye(4))
            p.setCollisionFilterGroupMask(body, -1, 0, 0, physicsClientId=self.client)
            slot.tools.append(ToolBody(body=body, offset=offset))
        self._sync_tool(slot)
        return slot

    def _tool_skip_links(self, pack: RobotPack) -> set[str]:
        """Links never checked against the tool: `tool.skip_links`, else the torch model's rule
        (`CollisionModel.from_pack`), so that both sides test the same pairs."""
        if self.tool.skip_links is not None:
            return set(self.tool.skip_links)
        if not self.tool.capsules:
            return set()
        if pack.id not in self._skip_cache:
            model = self._models.get(pack.id)
            if model is None:
                from tscli.collision.model import CollisionModel
                from tscli.kinematics.kinematics import Kinematics

                kin = Kinematics.from_pack(pack, tool_link=self.tool.link, dtype=torch.float64)
                model = CollisionModel.from_pack(pack, kin.link_names, tool=self.tool)
            self._skip_cache[pack.id] = set(pack.link_names) - set(model.tool_links)
        return self._skip_cache[pack.id]

    # ---------------------------------------------------------------- access
    def __len__(self) -> int:
        return len(self.slots)

    def _slot(self, slot: int) -> Slot:
        if not 0 <= slot < len(self.slots):
            raise SimError(f"slot {slot} does not exist; the world has {len(self.slots)} slots")
        return self.slots[slot]

    def robot(self, slot: int) -> RobotBody:
        """The robot body of a slot."""
        return self._slot(slot).robot

    def reach(self, slot: int) -> float:
        """Reach (m) of the slot's robot."""
        return pack_reach(self._slot(slot).robot.pack)

    # ---------------------------------------------------------------- configurations
    def set_configuration(self, slot: int, q: Sequence[float]) -> None:
        """Place slot's robot at joints q (n,) (`pack.joint_names` order), kinematically."""
        s = self._slot(slot)
        s.robot.set_q(_np(q).astype(np.float64).reshape(-1))
        s.tool_stale = True

    def set_configurations(self, slots: Sequence[int], q_batch) -> None:
        """Place several robots: q_batch (S, n) (or a list of per-slot sequences) for `slots` (S,)."""
        rows = [_np(q).astype(np.float64).reshape(-1) for q in q_batch]
        if len(rows) != len(slots):
            raise SimError(f"set_configurations: {len(slots)} slots but {len(rows)} configurations")
        for slot, q in zip(slots, rows):
            self.set_configuration(slot, q)

    def configuration(self, slot: int) -> np.ndarray:
        """Current joints (n,) of slot's robot."""
        return self._slot(slot).robot.get_q()

    def link_pose(self, slot: int, link: str) -> np.ndarray:
        """Pose (4, 4) of a URDF link frame of slot's robot, in its base frame."""
        s = self._slot(slot)
        if link not in s.robot.link_index:
            raise SimError(f"{s.robot.pack.id}: no link {link!r}")
        return s.robot.link_pose(link)

    def tool_pose(self, slot: int) -> np.ndarray:
        """Pose (4, 4) of the tool link in the base frame."""
        s = self._slot(slot)
        return s.robot.link_pose(s.tool_link)

    def sync(self, slot: int) -> None:
        """Bring slot's contact ghosts and tool bodies to the robot's current link frames.

        Lazy: the contact queries and the renderer call it; placing and stepping only mark the
        slot as moved.
        """
        s = self._slot(slot)
        s.robot.sync_ghosts()
        if s.tool_stale:
            self._sync_tool(s)

    def _sync_tool(self, s: Slot) -> None:
        s.tool_stale = False
        if not s.tools:
            return
        world = s.robot.link_pose_world(s.tool_link)
        for tool in s.tools:
            pos, orn = matrix_to_pose(world @ tool.offset)
            p.resetBasePositionAndOrientation(tool.body, pos, orn, physicsClientId=self.client)

    # ---------------------------------------------------------------- dynamic mode
    def step_position_control(self, slots: Sequence[int], q_target, substeps: int = 4,
                              max_force: float = 500.0) -> np.ndarray:
        """Drive slots' joints toward q_target (S, n) with POSITION_CONTROL and step the world.

        Each joint's speed is capped at the pack's velocity limit (rad/s); `substeps` physics
        steps of `time_step_s` are taken (all slots of the world move, the others keep their last
        targets). Returns the reached joints (S, n).
        """
        rows = [_np(q).astype(np.float64).reshape(-1) for q in q_target]
        if len(rows) != len(slots):
            raise SimError(f"step_position_control: {len(slots)} slots but {len(rows)} targets")
        if substeps < 1:
            raise SimError(f"substeps must be >= 1, got {substeps}")
        c = self.client
        for slot, q in zip(slots, rows):
            robot = self._slot(slot).robot
            if len(q) != len(robot.joint_indices):
                raise SimError(f"{robot.pack.id}: expected {len(robot.joint_indices)} joint targets, got {len(q)}")
            for j, target, vmax in zip(robot.joint_indices, q, robot.pack.velocity):
                p.setJointMotorControl2(robot.body, j, p.POSITION_CONTROL, targetPosition=float(target),
                                        maxVelocity=float(vmax), force=max_force, physicsClientId=c)
        for _ in range(substeps):
            p.stepSimulation(physicsClientId=c)
        for s in self.slots:
            s.robot.mark_moved()
            s.tool_stale = True
        return np.stack([self._slot(slot).robot.get_q() for slot in slots])

    # ---------------------------------------------------------------- obstacles
    def set_obstacles(self, slot: int, kinds, poses, sizes, valid=None) -> None:
        """Set slot's obstacles: kinds (K,), poses (K, 4, 4) base frame, sizes (K, 3), valid (K,).

        Sizes follow `tscli.collision.obstacles` (box half-extents; sphere radius; cylinder
        radius, half-length along local z). Bodies whose kind and size are unchanged are only
        moved; others are re-created. Slots beyond K and invalid ones are parked and ignored.
        """
        s = self._slot(slot)
        kinds = _np(kinds).astype(np.int64).reshape(-1)
        k = len(kinds)
        poses = _np(poses).astype(np.float64).reshape(k, 4, 4)
        sizes = _np(sizes).astype(np.float64).reshape(k, 3)
        valid = np.ones(k, dtype=bool) if valid is None else _np(valid).astype(bool).reshape(k)
        for i in range(max(k, len(s.obstacles))):
            if i >= k or not valid[i]:
                if i < len(s.obstacles):
                    self._park_obstacle(s, i)
                continue
            kind = int(kinds[i])
            if kind not in (BOX, SPHERE, CYLINDER):
                raise SimError(f"slot {slot} obstacle {i}: kind {kind} is not 0 (box), 1 (sphere) or 2 (cylinder)")
            need = {BOX: 3, SPHERE: 1, CYLINDER: 2}[kind]
            size = tuple(float(v) if j < need else 0.0 for j, v in enumerate(sizes[i]))
            if not all(v > 0 for v in size[:need]) or not np.isfinite(poses[i]).all():
                raise SimError(f"slot {slot} obstacle {i}: sizes must be > 0 and the pose finite, got size {size[:need]}")
            self._place_obstacle(s, i, kind, size, s.robot.to_world(poses[i]))

    def set_obstacles_from(self, slot: int, obstacles: Obstacles, row: int = 0) -> None:
        """Set slot's obstacles from row `row` of an `Obstacles` batch (B, K)."""
        self.set_obstacles(slot, obstacles.kind[row], obstacles.pose[row], obstacles.size[row], obstacles.valid[row])

    def _place_obstacle(self, s: Slot, i: int, kind: int, size: tuple, pose_world: np.ndarray) -> None:
        c = self.client
        while len(s.obstacles) <= i:
            s.obstacles.append(ObstacleBody(body=-1, collision=-1, kind=-1, size=(0.0, 0.0, 0.0)))
        ob = s.obstacles[i]
        if ob.body >= 0 and (ob.kind != kind or not np.allclose(ob.size, size, rtol=0.0, atol=1e-12)):
            # PyBullet never frees a collision shape once a body used it ("it is used" even after
            # removeBody), so the old shape stays allocated (a few hundred bytes per re-sized obstacle).
            p.removeBody(ob.body, physicsClientId=c)
            ob.body = -1
        if ob.body < 0:
            ob.collision = self.shapes.collision(kind, size)
            vis = self.shapes.visual(kind, size, OBSTACLE_RGBA) if self.visuals else -1
            ob.body = self.shapes.body(ob.collision, vis, pose_world)
            ob.kind, ob.size = kind, size
        else:
            pos, orn = matrix_to_pose(pose_world)
            p.resetBasePositionAndOrientation(ob.body, pos, orn, physicsClientId=c)
        ob.active = True

    def _park_obstacle(self, s: Slot, i: int) -> None:
        ob = s.obstacles[i]
        if ob.body >= 0:
            park = (s.robot.base_position[0], s.robot.base_position[1], PARK_Z - 5.0 * i)
            p.resetBasePositionAndOrientation(ob.body, park, (0, 0, 0, 1), physicsClientId=self.client)
        ob.active = False

    # ---------------------------------------------------------------- markers
    def set_target(self, slot: int, pose) -> None:
        """Show the target frame marker (RGB = xyz axes) at pose (4, 4) base frame; None hides it.

        Needs a world built with `visuals=True`.
        """
        s = self._slot(slot)
        self._need_visuals("set_target")
        if pose is None:
            if s.target is not None:
                p.resetBasePositionAndOrientation(s.target, (0, 0, PARK_Z), (0, 0, 0, 1), physicsClientId=self.client)
            return
        world = s.robot.to_world(_np(pose).astype(np.float64).reshape(4, 4))
        if s.target is None:
            reach = self.reach(slot)
            s.target = self.shapes.compound_visual(frame_parts(0.22 * reach, 0.02 * reach), world)
        else:
            pos, orn = matrix_to_pose(world)
            p.resetBasePositionAndOrientation(s.target, pos, orn, physicsClientId=self.client)

    def set_workspace(self, slot: int, lo: Sequence[float], hi: Sequence[float]) -> None:
        """Show the workspace box lo–hi (3,) (base frame) as an outline; replaces any previous one."""
        s = self._slot(slot)
        self._need_visuals("set_workspace")
        lo_a, hi_a = _np(lo).astype(float), _np(hi).astype(float)
        if not (hi_a > lo_a).all():
            raise SimError(f"workspace box: hi {hi_a.tolist()} must exceed lo {lo_a.tolist()} on every axis")
        if s.outline is not None:
            p.removeBody(s.outline, physicsClientId=self.client)
        parts, centre = box_outline_parts(lo_a, hi_a, 0.006 * self.reach(slot))
        s.outline = self.shapes.compound_visual(parts, s.robot.to_world(translation(centre)))

    def add_path_point(self, slot: int, point=None) -> None:
        """Append a point (3,) base frame to slot's tool-path trace (default: the tool link origin)."""
        s = self._slot(slot)
        self._need_visuals("add_path_point")
        if s.path is None:
            s.path = PathTrace(self.shapes, 0.01 * self.reach(slot))
        xyz = self.tool_pose(slot)[:3, 3] if point is None else _np(point).astype(float).reshape(3)
        s.path.add(xyz + np.asarray(s.robot.base_position))

    def clear_path(self, slot: int) -> None:
        """Forget slot's tool path."""
        s = self._slot(slot)
        if s.path is not None:
            s.path.clear()

    def _need_visuals(self, what: str) -> None:
        if not self.visuals:
            raise SimError(f"{what} needs a world built with visuals=True")

    # ---------------------------------------------------------------- contacts
    def contact_list(self, slot: int, threshold: float = 0.0) -> list[Contact]:
        """Every checked pair of the slot closer than `threshold` (m), with its distance."""
        if not self.contact_queries:
            raise SimError("this PyBulletWorld was built with contact_queries=False; contacts need True")
        self.sync(slot)
        return slot_contacts(self._slot(slot), self.floor, threshold)

    def contacts(self, slot: int, margin: float = 0.0) -> dict[str, bool]:
        """Category → any pair closer than `margin` (m): self_collision, obstacle_collision,
        tool_collision, floor_violation (see `tscli.pybullet.contacts`)."""
        found = {k: False for k in CATEGORIES}
        for ct in self.contact_list(slot, margin):
            found[ct.kind] = True
        return found

    def min_distances(self, slot: int, cutoff: float) -> dict[str, float]:
        """Category → smallest distance (m) among pairs closer than `cutoff` (+inf where none)."""
        return min_distances(self.contact_list(slot, cutoff))

    # ---------------------------------------------------------------- rendering support
    @contextlib.contextmanager
    def isolate(self, slot: int) -> Iterator[None]:
        """For rendering one slot: inside the block every other slot's bodies are moved far away
        (y + 1000 m) and this slot's contact ghosts are parked (they have no visual shape, so
        TinyRenderer would draw their hulls)."""
        target = self._slot(slot)
        self.sync(slot)
        others = [s for s in self.slots if s.index != slot]
        for s in others:
            self._shift(s, ISOLATE_SHIFT_M)
        target.robot.park_ghosts()
        try:
            yield
        finally:
            target.robot.sync_ghosts()
            for s in others:
                self._shift(s, -ISOLATE_SHIFT_M)

    def _shift(self, s: Slot, dy: float) -> None:
        self.sync(s.index)
        base = s.robot.base_position
        s.robot.place((base[0], base[1] + dy, base[2]))
        s.robot.sync_ghosts()
        bodies = [ob.body for ob in s.obstacles if ob.body >= 0] + [t.body for t in s.tools]
        bodies += [b for b in (s.target, s.outline) if b is not None]
        bodies += s.path.bodies() if s.path is not None else []
        for body in bodies:
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
            p.resetBasePositionAndOrientation(body, (pos[0], pos[1] + dy, pos[2]), orn, physicsClientId=self.client)

    # ---------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Disconnect the client (the world is unusable afterwards)."""
        if self.client is not None and self.client >= 0:
            with contextlib.suppress(p.error):
                p.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> "PyBulletWorld":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
