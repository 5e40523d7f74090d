"""The reach env as rsl-rl's `VecEnv`, for `OnPolicyRunner`.

    runner = OnPolicyRunner(RslRlVecEnv(env), train_cfg, log_dir, device)

rsl-rl's runner takes observations as a `TensorDict` of groups; the env gives a plain dict
({"policy": (B, D)}) so that the env, `eval` and `simulate` import neither rsl-rl nor tensordict
(which imports torch._dynamo). Everything
else is the env's own: attributes are read from it and `episode_length_buf` is written to it
(the runner's random episode-length start).
"""

from __future__ import annotations

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from tscli.env.reach_env import ReachEnv


class RslRlVecEnv(VecEnv):
    """A `ReachEnv` (or anything with its step interface) seen as an rsl-rl `VecEnv`.

    Attributes:
        env: the wrapped env.
    """

    def __init__(self, env: ReachEnv):
        self.__dict__["env"] = env

    def __getattr__(self, name: str):
        return getattr(self.__dict__["env"], name)

    def __setattr__(self, name: str, value) -> None:
        setattr(self.env, name, value)

    def _tensordict(self, obs: dict) -> TensorDict:
        return TensorDict(dict(obs), batch_size=[self.env.num_envs])

    def get_observations(self) -> TensorDict:
        """The env's observation groups as a TensorDict (B,)."""
        return self._tensordict(self.env.get_observations())

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """The env's step (actions (B, 6)), its observations as a TensorDict."""
        obs, reward, done, extras = self.env.step(actions)
        return self._tensordict(obs), reward, done, extras
