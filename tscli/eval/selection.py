"""Which finished episodes an evaluation keeps: the first episodes of every env, not the first to finish.

Episodes that end early (a collision on step 3) finish first; stopping at "the first N finished
episodes" would over-count them. Instead every env contributes its first `ceil(N / E)` episodes
and exactly N are kept, ordered by env index, then episode index within the env.
"""

from __future__ import annotations

import math

import numpy as np


def episodes_per_env(episodes: int, num_envs: int) -> int:
    """Episodes each env must finish: ceil(episodes / num_envs)."""
    if episodes < 1 or num_envs < 1:
        raise ValueError(f"need episodes >= 1 and num_envs >= 1, got {episodes} and {num_envs}")
    return math.ceil(episodes / num_envs)


def select_episodes(env_index: np.ndarray, episode_index: np.ndarray, per_env: int, episodes: int) -> np.ndarray:
    """Indices (≤ episodes,) into the finished-episode arrays, sorted by (env, episode index).

    Args:
        env_index: (M,) env of each finished episode.
        episode_index: (M,) its index among that env's episodes (0 = the env's first).
        per_env: keep only episode_index < per_env.
        episodes: keep the first this many after sorting.
    """
    env_index = np.asarray(env_index, dtype=np.int64)
    episode_index = np.asarray(episode_index, dtype=np.int64)
    eligible = np.nonzero(episode_index < per_env)[0]
    order = np.lexsort((episode_index[eligible], env_index[eligible]))
    return eligible[order][:episodes]
