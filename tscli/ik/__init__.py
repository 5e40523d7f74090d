"""Batched inverse kinematics.

- `IncrementalIK` (`incremental.py`): the env step; a few LM iterations warm-started at the
  current joints, position limits, per-step velocity box, step clamps for large steps, flags.
- `GlobalIK` (`global_ik.py`): random restarts for sampling reachable targets/start configs and
  for `taskspace ik`.
- `IKResult` (`result.py`): joints, reached pose, residuals, flags (batch-first).
- `lm.py`: the shared LM core (batch-last); `targets.py`: target conversion and reachable
  step sampling; `user_poses.py`: pose files and the user-facing solve.

The names below load their module (and torch) on first use, so `tscli.ik.user_poses` can read a
pose file without importing the solvers.
"""

from importlib import import_module

_EXPORTS = {"GlobalIK": "global_ik", "GlobalIKConfig": "global_ik", "IncrementalIK": "incremental",
            "IncrementalIKConfig": "incremental", "LMConfig": "lm", "IKResult": "result"}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f"tscli.ik.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'tscli.ik' has no attribute {name!r}")
