"""`mode = "dynamic"`: joints follow the IK solution under PyBullet position control.

Every env is a slot of one PyBullet world. Each step the IK solution becomes the position-control
target (speed capped at the pack's velocity limits) and the world is stepped `dynamic_substeps`
times of control_period_s / dynamic_substeps; the joints reached are what the feasibility
check, reward and observation then see. Much slower than the kinematic mode: PyBullet runs
every env every step.
"""

from __future__ import annotations

import torch

from tscli.collision.tool import ToolGeometry
from tscli.pybullet.world import PyBulletWorld


class PyBulletDynamics:
    """PyBullet twin of every env of a ReachEnv, driven by position control.

    Attributes:
        world: one slot per env, in env order.
        substeps: physics steps per env step.
    """

    def __init__(self, env):
        packs = [env.robots[int(i)].pack for i in env.robot_index]
        tool = ToolGeometry.default(env.cfg.tool.length_m, env.cfg.tool.radius_m)
        self.substeps = env.cfg.dynamic_substeps
        self.world = PyBulletWorld(packs, tool=tool, floor_z_m=env.cfg.workspace.floor_z_m,
                                   time_step_s=env.cfg.control_period_s / self.substeps, gravity=-9.81,
                                   models={r.pack.id: r.collision for r in env.robots})
        self.dofs = [env.robots[int(i)].kinematics.dof for i in env.robot_index]

    def place(self, env_ids: torch.Tensor, q: torch.Tensor) -> None:
        """Teleport envs (resets) to joints q (E, n_max)."""
        for i, row in zip(env_ids.tolist(), q):
            self.world.set_configuration(i, row[: self.dofs[i]].tolist())

    def track(self, q_target: torch.Tensor) -> torch.Tensor:
        """Step position control of every env toward q_target (B, n_max): the joints reached."""
        slots = list(range(len(self.dofs)))
        reached = self.world.step_position_control(slots, [q_target[i, :n] for i, n in enumerate(self.dofs)],
                                                   substeps=self.substeps)
        out = q_target.clone()
        for i, n in enumerate(self.dofs):
            out[i, :n] = torch.as_tensor(reached[i], dtype=out.dtype)
        return out

    def close(self) -> None:
        self.world.close()
