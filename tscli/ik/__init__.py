"""Batched inverse kinematics.

- `IncrementalIK` (`incremental.py`): the env step; a few LM iterations warm-started at the
  current joints, position limits, per-step velocity box, step clamps for large steps, flags.
- `GlobalIK` (`global_ik.py`): random restarts for sampling reachable targets/start configs and
  for `taskspace ik`.
- `IKResult` (`result.py`): joints, reached pose, residuals, flags (batch-first).
- `lm.py`: the shared LM core (batch-last); `targets.py`: target conversion and reachable
  step sampling; `user_poses.py`: pose files and the user-facing solve.
"""

from tscli.ik.global_ik import GlobalIK, GlobalIKConfig
from tscli.ik.incremental import IncrementalIK, IncrementalIKConfig
from tscli.ik.lm import LMConfig
from tscli.ik.result import IKResult

__all__ = ["GlobalIK", "GlobalIKConfig", "IncrementalIK", "IncrementalIKConfig", "LMConfig", "IKResult"]
