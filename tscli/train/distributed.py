"""Multi-process training through rsl-rl's own `torch.distributed` path, started by `torchrun`.

    torchrun --nproc_per_node 4 .venv/bin/taskspace train recipes/best.toml --set run.device=cuda

torchrun starts one process per GPU and sets WORLD_SIZE, RANK and LOCAL_RANK; rsl-rl's
`OnPolicyRunner` then initialises NCCL, broadcasts rank 0's networks before the first iteration,
averages the gradients of every mini-batch over the ranks (and the observation normaliser's
statistics, and the adaptive schedule's KL). What taskspace adds (`tscli.train.trainer`):

- each rank runs its own `env.num_envs` envs, seeded with `rank_seed(run.seed, rank)`
  (run.seed + rank), and seeds torch / numpy / Python the same way, so the ranks see different
  scenes; one iteration trains on WORLD_SIZE × num_envs × num_steps_per_env samples;
- `run.device = "cuda"` (or "cuda:N") becomes `cuda:<LOCAL_RANK>` on each rank (`rank_device`);
  `run.device = "cpu"` runs the same path over the gloo backend (CPU machines, the tests);
- rank 0 alone writes the run folder (recipe.toml, run.json, metrics.jsonl from its own envs,
  checkpoints in the usual format, TensorBoard, the export); the other ranks write nothing.

This module reads the environment and imports torch only inside the functions that need it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Mapping

from tscli.errors import TaskspaceError

SEED_MODULUS = 2**32


@dataclass(frozen=True)
class Ranks:
    """This process's place in a torchrun job (world_size 1, rank 0: not distributed)."""

    world_size: int = 1
    rank: int = 0
    local_rank: int = 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @property
    def main(self) -> bool:
        """Rank 0: the process that writes the run folder and reports progress."""
        return self.rank == 0


def ranks_from_env(env: Mapping[str, str] | None = None) -> Ranks:
    """WORLD_SIZE / RANK / LOCAL_RANK (as torchrun sets them); TaskspaceError naming a bad value."""
    env = os.environ if env is None else env
    values = {}
    for name, default in (("WORLD_SIZE", "1"), ("RANK", "0"), ("LOCAL_RANK", "0")):
        text = env.get(name, default)
        try:
            values[name] = int(text)
        except ValueError:
            raise TaskspaceError(f"environment variable {name}={text!r} is not an integer; fix: start multi-process "
                                 "training with torchrun, which sets WORLD_SIZE, RANK and LOCAL_RANK") from None
    ranks = Ranks(values["WORLD_SIZE"], values["RANK"], values["LOCAL_RANK"])
    if ranks.world_size < 1 or not 0 <= ranks.rank < ranks.world_size or not 0 <= ranks.local_rank < ranks.world_size:
        raise TaskspaceError(f"WORLD_SIZE={ranks.world_size}, RANK={ranks.rank}, LOCAL_RANK={ranks.local_rank}: need "
                             "0 <= RANK, LOCAL_RANK < WORLD_SIZE; fix: start the job with torchrun")
    return ranks


def rank_seed(seed: int, rank: int) -> int:
    """The seed of `rank`'s env and RNGs: run.seed + rank (mod 2^32, the range of run.seed)."""
    return (int(seed) + int(rank)) % SEED_MODULUS


def rank_device(device: str, ranks: Ranks) -> str:
    """The torch device of this rank's networks: "cuda[:N]" → f"cuda:{LOCAL_RANK}" when distributed
    (one GPU per process, as rsl-rl expects), anything else unchanged."""
    if ranks.distributed and device.startswith("cuda"):
        return f"cuda:{ranks.local_rank}"
    return device


def init_cpu_process_group(ranks: Ranks) -> None:
    """Join the torchrun job over gloo (CPU training; rsl-rl itself initialises only NCCL)."""
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group(backend="gloo", rank=ranks.rank, world_size=ranks.world_size)


def leave_process_group() -> None:
    """Destroy the process group if one is initialised (end of a distributed run)."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()
