"""One robot pack loaded into a PyBullet client, with link names mapped to PyBullet indices.

PyBullet numbers links by their parent joint (0 .. numJoints-1) and the URDF root link is -1.
`RobotBody` maps URDF link names to those indices, places the pack's `base_link` frame at a
given world position (identity orientation), sets joints by the pack's `joint_names`, and
reads link frames (the URDF link frames, not the inertial frames PyBullet uses internally).

Contact geometry: PyBullet pads convex mesh shapes with a 1 mm collision margin, and
`changeDynamics(collisionMargin=0)` removes it only on the root link of a URDF body (child links
keep 1 mm). The contact queries therefore use "ghost" bodies:
one static body per collision link of the pack, a convex hull of the link's reference mesh
(`pack.links[i].mesh`, the mesh the capsules enclose) with margin 0, moved to the link frame
whenever the joints change. Ghosts take no part in simulated contacts (collision filter group 0)
and have no visual shape (docs/benchmarks.md has how close their distances are to exact
point-to-hull distances).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pybullet as p

from tscli.robots.pack import RobotPack
from tscli.pybullet.errors import SimError
from tscli.pybullet.quiet import quiet_fds
from tscli.pybullet.transforms import matrix_to_pose, pose_to_matrix, translation

ROOT = -1
"""PyBullet's link index of the URDF root link."""


@dataclass
class RobotBody:
    """A robot in a PyBullet client.

    Attributes:
        pack: the robot pack.
        client: PyBullet physics client id.
        body: PyBullet body id.
        base_position: world position of the pack's base_link frame (m); its orientation is identity.
        joint_indices: PyBullet joint index per pack joint, in `pack.joint_names` order.
        link_index: URDF link name → PyBullet link index (root: -1).
        link_names: PyBullet link index → URDF link name.
        movable_depth: link name → number of movable joints between the root and the link.
        movable_joints: PyBullet indices of all movable joints, ascending (the order of
            `calculateInverseKinematics` results and limit lists).
        collision_links: the pack's links with collision geometry (`pack.link_names`), as indices.
        ghosts: PyBullet link index → ghost body (margin-0 hull of the pack mesh) used by contact queries.
        ghosts_stale: the robot moved since the ghosts were last synced.
    """

    pack: RobotPack
    client: int
    body: int
    base_position: tuple[float, float, float]
    joint_indices: list[int]
    link_index: dict[str, int]
    link_names: dict[int, str]
    movable_depth: dict[str, int]
    movable_joints: list[int]
    collision_links: list[int] = field(default_factory=list)
    ghosts: dict[int, int] = field(default_factory=dict)
    ghosts_stale: bool = True

    @staticmethod
    def load(pack: RobotPack, client: int, base_position: Sequence[float] = (0.0, 0.0, 0.0),
             ghosts: bool = True) -> "RobotBody":
        """Load `pack.urdf` (fixed base) and place base_link at `base_position` (world, m).

        ghosts: create the contact ghost bodies (needed by the contact queries; every extra body
        costs broadphase time in `stepSimulation`).

        Raises SimError when the URDF does not load or names in the pack are not in it.
        """
        try:
            with quiet_fds():
                body = p.loadURDF(str(pack.urdf), useFixedBase=True, physicsClientId=client)
        except p.error as exc:
            raise SimError(f"{pack.urdf}: PyBullet cannot load it ({exc}); check the URDF and its mesh paths") from None
        root_name = p.getBodyInfo(body, physicsClientId=client)[0].decode()
        link_index = {root_name: ROOT}
        parent: dict[int, int] = {}
        movable: dict[int, bool] = {}
        joint_by_name: dict[str, tuple[int, int]] = {}
        for j in range(p.getNumJoints(body, physicsClientId=client)):
            info = p.getJointInfo(body, j, physicsClientId=client)
            link_index[info[12].decode()] = j
            joint_by_name[info[1].decode()] = (j, info[2])
            parent[j] = info[16]
            movable[j] = info[2] != p.JOINT_FIXED
        link_names = {i: n for n, i in link_index.items()}

        def depth(i: int) -> int:
            d = 0
            while i != ROOT:
                d += int(movable[i])
                i = parent[i]
            return d

        movable_depth = {name: depth(i) for name, i in link_index.items()}
        joints = []
        for name in pack.joint_names:
            if name not in joint_by_name or joint_by_name[name][1] not in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
                raise SimError(f"{pack.root / 'robot.toml'}: joint {name!r} is not a movable joint PyBullet loaded from {pack.urdf.name}")
            joints.append(joint_by_name[name][0])
        for name in [pack.base_link, pack.flange_link, pack.tool_link, *pack.link_names]:
            if name not in link_index:
                raise SimError(f"{pack.root / 'robot.toml'}: link {name!r} is not among the links PyBullet loaded from {pack.urdf.name}")
        robot = RobotBody(
            pack=pack,
            client=client,
            body=body,
            base_position=(0.0, 0.0, 0.0),
            joint_indices=joints,
            link_index=link_index,
            link_names=link_names,
            movable_depth=movable_depth,
            movable_joints=[j for j in sorted(movable) if movable[j]],
            collision_links=[link_index[n] for n in pack.link_names],
        )
        for link in pack.links if ghosts else ():
            robot.ghosts[link_index[link.link]] = _ghost(client, link.mesh)
        robot.set_q(pack.home)
        robot.place(base_position)
        return robot

    # ---------------------------------------------------------------- placement and joints
    def place(self, base_position: Sequence[float]) -> None:
        """Move the robot so that its base_link frame sits at `base_position` (world, m)."""
        root_pos, root_orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        root_now = pose_to_matrix(root_pos, root_orn)
        base_now = self.link_pose_world(self.pack.base_link)
        root_new = translation(base_position) @ np.linalg.inv(base_now) @ root_now
        pos, orn = matrix_to_pose(root_new)
        p.resetBasePositionAndOrientation(self.body, pos, orn, physicsClientId=self.client)
        self.base_position = tuple(float(v) for v in base_position)
        self.ghosts_stale = True

    def set_q(self, q: Sequence[float]) -> None:
        """Set the pack's joints (rad / m, `pack.joint_names` order) kinematically, zero velocity."""
        values = [[float(v)] for v in q]
        if len(values) != len(self.joint_indices):
            raise SimError(f"{self.pack.id}: expected {len(self.joint_indices)} joint values, got {len(values)}")
        p.resetJointStatesMultiDof(self.body, self.joint_indices, values, physicsClientId=self.client)
        self.ghosts_stale = True

    def park_ghosts(self) -> None:
        """Move the ghost bodies far below the floor (TinyRenderer would draw their collision
        hulls over the visual meshes); `sync_ghosts` brings them back."""
        for i, ghost in enumerate(self.ghosts.values()):
            p.resetBasePositionAndOrientation(ghost, (self.base_position[0], self.base_position[1], -100.0 - 2.0 * i),
                                              (0, 0, 0, 1), physicsClientId=self.client)
        self.ghosts_stale = True

    def mark_moved(self) -> None:
        """Note that the joints changed outside `set_q` (a simulation step): ghosts need a sync."""
        self.ghosts_stale = True

    def sync_ghosts(self) -> None:
        """Move the ghost bodies to their links' current frames if the robot moved since the last sync.

        Syncing is lazy (the contact queries call it), so placing robots and stepping the
        simulation do not pay for it.
        """
        if not self.ghosts_stale:
            return
        c = self.client
        links = [i for i in self.ghosts if i != ROOT]
        states = p.getLinkStates(self.body, links, computeForwardKinematics=True, physicsClientId=c) if links else []
        for link, state in zip(links, states):
            p.resetBasePositionAndOrientation(self.ghosts[link], state[4], state[5], physicsClientId=c)
        if ROOT in self.ghosts:
            pos, orn = matrix_to_pose(self.link_pose_world(self.link_names[ROOT]))
            p.resetBasePositionAndOrientation(self.ghosts[ROOT], pos, orn, physicsClientId=c)
        self.ghosts_stale = False

    def get_q(self) -> np.ndarray:
        """Current joint positions (n,) in `pack.joint_names` order."""
        states = p.getJointStates(self.body, self.joint_indices, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    # ---------------------------------------------------------------- frames
    def link_pose_world(self, name: str) -> np.ndarray:
        """World pose (4, 4) of a URDF link frame."""
        i = self.link_index[name]
        if i == ROOT:
            pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
            inertial = p.getDynamicsInfo(self.body, ROOT, physicsClientId=self.client)
            local = pose_to_matrix(inertial[3], inertial[4])
            return pose_to_matrix(pos, orn) @ np.linalg.inv(local)
        state = p.getLinkState(self.body, i, computeForwardKinematics=True, physicsClientId=self.client)
        return pose_to_matrix(state[4], state[5])

    def link_pose(self, name: str) -> np.ndarray:
        """Pose (4, 4) of a URDF link frame in the robot's base frame."""
        out = self.link_pose_world(name)
        out[:3, 3] -= self.base_position
        return out

    def to_world(self, pose: np.ndarray) -> np.ndarray:
        """A base-frame pose (4, 4) in world coordinates."""
        out = np.array(pose, dtype=np.float64)
        out[:3, 3] += self.base_position
        return out


def _ghost(client: int, mesh) -> int:
    """A static, margin-0, contact-free convex-hull body of `mesh` (link frame = body frame)."""
    with quiet_fds():
        shape = p.createCollisionShape(p.GEOM_MESH, fileName=str(mesh), physicsClientId=client)
    if shape < 0:
        raise SimError(f"{mesh}: PyBullet cannot read this collision mesh")
    body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, baseVisualShapeIndex=-1,
                             basePosition=(0.0, 0.0, -100.0), physicsClientId=client)
    p.changeDynamics(body, ROOT, collisionMargin=0.0, physicsClientId=client)
    p.setCollisionFilterGroupMask(body, ROOT, 0, 0, physicsClientId=client)
    return body
