"""The reach env holding one robot in a process cell: the policy controller steps it.

    env = CellEnv(recipe.env, setups)        # one env per setup: its cell's obstacles, floor and tool
    env.place(ids, target_poses, goal_qs)     # next segments: new episodes from the current joints
    runtime = PolicyRuntime(env, recipe.eval) # the policy's runtime layers, as in eval

Episodes never draw random scenes here: the joints carry over from one segment to the next and
the obstacles are the cell's. The recipe's terminations are off (a segment ends when the runner
says so: target reached, or the episode length spent); the observation, action scaling and
runtime layers are the policy's own.
"""

from __future__ import annotations

import copy
import dataclasses

import torch

from tscli.collision.obstacles import Obstacles
from tscli.env.actions import JointPathResidual
from tscli.env.config import EnvConfig
from tscli.env.reach_env import ReachEnv
from tscli.simulate.setup import RobotSetup


class CellEnv(ReachEnv):
    """A `ReachEnv` with one env per robot setup whose scenes are set by `place` (see the module
    docstring); the setups may be different robots, or one robot at different placements."""

    def __init__(self, env_cfg: EnvConfig, setups: list[RobotSetup], seed: int = 0):
        cfg = copy.deepcopy(env_cfg)
        cfg.robots = [s.pack.id for s in setups]
        cfg.robot_weights = []
        cfg.num_envs = len(setups)
        cfg.seed = seed
        cfg.terminations = {}
        cfg.scene_diagnostics = False
        cfg.exact_collision = True  # the steps' collision verdicts on the meshes, as the trajectory checker's
        cfg.verify_with_pybullet = 0
        cfg.targets.pool_size = min(cfg.targets.pool_size, 64)
        K = max(s.obstacles.count for s in setups)
        cfg.obstacles.max_count = K
        cfg.obstacles.min_count = 0
        for phase in cfg.phases:
            phase.success_margin = 0.0
        self._cells: list[RobotSetup] | None = None
        robots = [dataclasses.replace(s.robot, envs=slice(i, i + 1)) for i, s in enumerate(setups)]
        super().__init__(cfg, [s.pack for s in setups], robots=robots)
        self._cells = setups
        self.obstacles = Obstacles.cat([s.obstacles.to(dtype=torch.float32) for s in setups], K)
        for i, s in enumerate(setups):
            self.q[i, :s.dof] = s.start_q
            self.tool[i] = s.robot.kinematics.fk(s.start_q[None])[0]

    def _draw_scenes(self, mask: torch.Tensor) -> None:
        if self._cells is None:  # construction: ReachEnv starts with sampled scenes
            super()._draw_scenes(mask)

    def place(self, ids: torch.Tensor, target: torch.Tensor, goal_q: list[torch.Tensor | None]) -> None:
        """Start a segment in the envs ids (R,) from their current joints: target (R, 4, 4) tool-link
        poses in the base frames, goal_q per env the IK solution (n,) the joint-path base steers to
        (None: the action term's own, nearest the current joints)."""
        self.target[ids] = target
        self.commanded[ids] = self.tool[ids]
        self.action.reset(self, ids)
        if isinstance(self.action, JointPathResidual):
            for i, g in zip(ids.tolist(), goal_q):
                if g is not None:
                    self.action.goal_q[i, :g.numel()] = g
        mask = torch.zeros(self.num_envs, dtype=torch.bool)
        mask[ids] = True
        self._start_episodes(mask)
        self._obs = self._observe()
