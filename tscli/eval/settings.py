"""How an evaluation runs: episodes, seed, env batch, recipe overrides."""

from __future__ import annotations

from dataclasses import dataclass, field

MAX_EVAL_ENVS = 500
"""Most parallel envs of one robot's evaluation (`num_envs = min(episodes, MAX_EVAL_ENVS)`)."""

DEFAULT_SEED = 1000
"""Default evaluation seed: away from the small seeds recipes train with, so scenes are fresh."""

SEED_MAX = 2**32 - 1
"""Largest scene seed of `eval` / `report` / `render` / `ik --seed` (the range of `run.seed`: numpy's
legacy seeding takes 32-bit seeds); the CLI refuses others with the valid range."""


@dataclass
class EvalSettings:
    """Settings of one evaluation.

    Attributes:
        episodes: N, episodes kept per robot.
        seed: seeds the env (start pool, targets, obstacles); the policy is deterministic.
        max_envs: cap on parallel envs; E = min(N, max_envs), each env contributes its first
            ceil(N / E) episodes.
        overrides: `--set key=value` recipe overrides applied to the policy's recipe.
        record_episodes: first episodes of envs 0 .. this − 1 recorded step by step (for renders).
        torch_threads: `torch.set_num_threads` during the evaluation; 0 keeps the recipe's
            `run.torch_threads` (1 was fastest on a 2-core machine, see docs/eval-and-report.md).
    """

    episodes: int = 100
    seed: int = DEFAULT_SEED
    max_envs: int = MAX_EVAL_ENVS
    overrides: list[str] = field(default_factory=list)
    record_episodes: int = 3
    torch_threads: int = 0
