"""The reach env holding one robot in a process cell: the policy controller steps it.

    env = CellEnv(recipe.env, setup)         # one env, the cell's obstacles, floor and tool
    env.place(target_tool_pose, goal_q)       # the next segment: a new episode from the current joints
    runtime = PolicyRuntime(env, recipe.eval) # the policy's runtime layers, as in eval

Episodes never draw random scenes here: the joints carry over from one segment to the next and
the obstacles are the cell's. The recipe's terminations are off (a segment ends when the runner
says so: target reached, or the episode length spent); the observation, action scaling and
runtime layers are the policy's own.
"""

from __future__ import annotations

import copy

import torch

from tscli.env.actions import JointPathResidual
from tscli.env.config import EnvConfig
from tscli.env.reach_env import ReachEnv
from tscli.simulate.setup import RobotSetup


class CellEnv(ReachEnv):
    """A `ReachEnv` of one env whose scenes are set by `place` (see the module docstring)."""

    def __init__(self, env_cfg: EnvConfig, setup: RobotSetup, seed: int = 0):
        cfg = copy.deepcopy(env_cfg)
        cfg.robots = [setup.pack.id]
        cfg.robot_weights = []
        cfg.num_envs = 1
        cfg.seed = seed
        cfg.terminations = {}
        cfg.scene_diagnostics = False
        cfg.verify_with_pybullet = 0
        cfg.targets.pool_size = min(cfg.targets.pool_size, 64)
        cfg.obstacles.max_count = setup.obstacles.count
        cfg.obstacles.min_count = 0
        for phase in cfg.phases:
            phase.success_margin = 0.0
        self._cell: RobotSetup | None = None
        super().__init__(cfg, [setup.pack], robots=[setup.robot])
        self._cell = setup
        self.obstacles = setup.obstacles.to(dtype=torch.float32)
        n = setup.dof
        self.q[0, :n] = setup.start_q
        self.tool[0] = setup.robot.kinematics.fk(setup.start_q[None])[0]

    def _draw_scenes(self, mask: torch.Tensor) -> None:
        if self._cell is None:  # construction: ReachEnv starts with sampled scenes
            super()._draw_scenes(mask)

    def place(self, target: torch.Tensor, goal_q: torch.Tensor | None) -> None:
        """Start a segment from the current joints: target (4, 4) tool-link pose in the base frame,
        goal_q (n,) the IK solution the joint-path base steers to (None: the action term's own)."""
        self.target[0] = target
        self.commanded[0] = self.tool[0]
        everything = torch.ones(1, dtype=torch.bool)
        self.action.reset(self, torch.zeros(1, dtype=torch.long))
        if goal_q is not None and isinstance(self.action, JointPathResidual):
            self.action.goal_q[0, :goal_q.numel()] = goal_q
        self._start_episodes(everything)
        self._obs = self._observe()
