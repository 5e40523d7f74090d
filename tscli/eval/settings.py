"""How an evaluation runs: episodes, seed, env batch, recipe overrides."""

from __future__ import annotations

from dataclasses import dataclass, field

MAX_EVAL_ENVS = 125
"""Most parallel envs of one chunk of an evaluation (`num_envs = min(chunk episodes, MAX_EVAL_ENVS)`)."""

CHUNK_EPISODES = 500
"""Episodes per chunk: a robot's episodes 0 .. 499, 500 .. 999, ... each run on an env of their own
(`tscli.eval.runner`), in one process or spread over Ray workers; 125 envs × 4 episodes was
quicker than 500 × 1 or 250 × 2 on the 2-core machine (docs/eval-and-report.md)."""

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
        max_envs: cap on parallel envs of a chunk; E = min(C, max_envs), each env contributes its
            first ceil(C / E) episodes.
        chunk_episodes: C, episodes per chunk (the unit of work a worker runs; the results do not
            depend on how chunks are spread over workers).
        overrides: `--set key=value` recipe overrides applied to the policy's recipe.
        record_episodes: first episodes of envs 0 .. this − 1 recorded step by step (for renders).
        torch_threads: `torch.set_num_threads` during the evaluation; 0 keeps the recipe's
            `run.torch_threads` (1 was fastest on a 2-core machine, see docs/eval-and-report.md).
    """

    episodes: int = 100
    seed: int = DEFAULT_SEED
    max_envs: int = MAX_EVAL_ENVS
    chunk_episodes: int = CHUNK_EPISODES
    overrides: list[str] = field(default_factory=list)
    record_episodes: int = 3
    torch_threads: int = 0
