"""A policy's deployment runtime: the env's IK and feasibility pipeline with runtime layers on top.

    runtime = PolicyRuntime(env, recipe.eval)      # layers from the [eval] table
    obs = runtime.get_observations()
    obs, reward, done, extras = runtime.step(policy(obs["policy"]))

One step is the env's own `plan → solve → finish` (`ReachEnv.step`), with the layers in
between: the stall handover sets the policy's share of the step before it is planned, the
safety filter replaces an infeasible solved move before it is taken. Each layer's per-episode
flag is recorded with the episodes (`safety_filter`, `stall_handover` in the eval's episode
log). Without layers a step is exactly `ReachEnv.step`.
"""

from __future__ import annotations

import torch

from tscli.env.reach_env import ReachEnv
from tscli.runtime.config import EvalConfig
from tscli.runtime.safety_filter import SafetyFilter
from tscli.runtime.stall_handover import StallHandover


class PolicyRuntime:
    """Steps a `ReachEnv` with the runtime layers of an `EvalConfig`.

    Attributes:
        env: the env it drives. safety_filter, stall_handover: the layers, or None when off.
        policy_commanded: (B,) bool, the last step was the policy's own: not handed over, not
            replaced by the safety filter, not rejected as infeasible.
    """

    def __init__(self, env: ReachEnv, cfg: EvalConfig):
        self.env = env
        self.stall_handover = StallHandover(env, cfg) if cfg.stall_handover else None
        self.safety_filter = SafetyFilter(env) if cfg.safety_filter else None
        self.policy_commanded = torch.zeros(env.num_envs, dtype=torch.bool)

    @property
    def layers(self) -> list:
        return [layer for layer in (self.stall_handover, self.safety_filter) if layer is not None]

    def get_observations(self) -> dict[str, torch.Tensor]:
        return self.env.get_observations()

    def step(self, actions: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor, dict]:
        """One step of every env (B, 6 actions) through the layers; the env's step results."""
        env = self.env
        share = self.stall_handover.policy_share(env) if self.stall_handover is not None else None
        move = env.solve(env.plan(actions, policy_share=share))
        own = torch.ones(env.num_envs, dtype=torch.bool) if share is None else share > 0
        if self.safety_filter is not None:
            move = self.safety_filter.filter(env, move)
            own = own & ~self.safety_filter.replaced
        self.policy_commanded = own & ~move.events[:, :5].any(dim=1)
        result = env.finish(move, episode_flags={layer.name: layer.flags() for layer in self.layers})
        for layer in self.layers:
            layer.episodes_ended(env, result[2])
        return result
