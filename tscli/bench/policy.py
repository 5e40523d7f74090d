"""The MLP every env benchmark runs: the same policy shape for our env and the per-env baselines."""

from __future__ import annotations

import torch


def bench_policy(obs_dim: int, hidden: int = 256) -> torch.nn.Module:
    """An untrained 2 × `hidden` ELU MLP from `obs_dim` observations to 6 actions in [-1, 1] (tanh)."""
    return torch.nn.Sequential(torch.nn.Linear(obs_dim, hidden), torch.nn.ELU(), torch.nn.Linear(hidden, hidden),
                               torch.nn.ELU(), torch.nn.Linear(hidden, 6), torch.nn.Tanh())
