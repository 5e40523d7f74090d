"""`verify_with_pybullet`: cross-check the torch verdicts of a few envs in PyBullet every step.

The verified envs are spread over the robots (the first envs of each robot's slice). After
the torch feasibility check, each verified env's configuration and obstacles are placed in a
PyBullet world and its contacts queried; a contact PyBullet finds and torch missed is counted
as a miss (must stay zero: the torch capsules enclose the meshes PyBullet uses).
"""

from __future__ import annotations

import torch

from tscli.collision.tool import ToolGeometry
from tscli.pybullet.contacts import CATEGORIES
from tscli.pybullet.world import PyBulletWorld

# PyBullet category → column of the env's event tensor (EVENT_KINDS order)
EVENT_COLUMN = {"self_collision": 0, "obstacle_collision": 1, "tool_collision": 2, "floor_violation": 3}


class PyBulletCheck:
    """PyBullet twin of `count` envs of a ReachEnv.

    Attributes:
        env_ids: the verified env indices.
        world: the PyBullet world (one slot per verified env).
        checked: configurations compared so far.
        pybullet_contacts, misses, false_alarms: category → count.
    """

    def __init__(self, env, count: int):
        per_robot = max(1, -(-count // len(env.robots)))
        ids = []
        for robot in env.robots:
            ids += list(range(robot.envs.start, min(robot.envs.stop, robot.envs.start + per_robot)))
        self.env_ids = ids[:count]
        packs = [env.robots[int(env.robot_index[i])].pack for i in self.env_ids]
        tool = ToolGeometry.default(env.cfg.tool.length_m, env.cfg.tool.radius_m)
        self.world = PyBulletWorld(packs, tool=tool, floor_z_m=env.cfg.workspace.floor_z_m,
                                   models={r.pack.id: r.collision for r in env.robots})
        self.dofs = [env.robots[int(env.robot_index[i])].kinematics.dof for i in self.env_ids]
        self.checked = 0
        self.pybullet_contacts = {k: 0 for k in CATEGORIES}
        self.misses = {k: 0 for k in CATEGORIES}
        self.false_alarms = {k: 0 for k in CATEGORIES}

    def check(self, env, events: torch.Tensor, joints: torch.Tensor) -> None:
        """Compare PyBullet with the torch events (B, 6) of the configurations the IK proposed.

        Args:
            joints: (B, n_max) the IK configurations the events were computed for.
        """
        for slot, (i, n) in enumerate(zip(self.env_ids, self.dofs)):
            self.world.set_obstacles_from(slot, env.obstacles, i)
            self.world.set_configuration(slot, joints[i][:n].tolist())
            found = self.world.contacts(slot)
            self.checked += 1
            for kind, hit in found.items():
                torch_hit = bool(events[i, EVENT_COLUMN[kind]])
                self.pybullet_contacts[kind] += int(hit)
                self.misses[kind] += int(hit and not torch_hit)
                self.false_alarms[kind] += int(torch_hit and not hit and kind != "floor_violation")

    def summary(self) -> dict:
        return {"checked": self.checked, "pybullet_contacts": dict(self.pybullet_contacts),
                "misses": dict(self.misses), "false_alarms": dict(self.false_alarms)}

    def close(self) -> None:
        self.world.close()
