"""Batched kinematics of robot packs, and the geometry core they are built on.

- `Kinematics` (`kinematics.py`): one robot; `fk(q) (B,4,4)`, `link_poses(q) (B,L,4,4)`,
  `jacobian(q) (B,6,n)`, `fk_and_jacobian(q)`, limits `lower/upper/velocity (n,)`,
  `link_names`, `link_index(names)`, `pk_chain()` (pytorch-kinematics reference).
- `MultiRobotKinematics` (`multi.py`): a batch whose elements are different robots, joints padded
  to the largest dof with a mask.
- `urdf.py`: the one URDF parser (`parse_urdf` → `UrdfModel`), used by the importer, the pack
  loader, the collision model and `urdf_chain.py`, the float64 serial-chain reader;
  `fused.py`: the fused FK/Jacobian kernel; `rotations.py`: the torch rotation maths (quaternions,
  SO(3) exp and log, pose errors); `rotations_np.py`: its numpy counterpart (URDF rpy, axis-angle,
  quaternions, one rotation at a time).

The names above are loaded on first use, so importing `tscli.kinematics.urdf` (the pack loader
does) does not import torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tscli.kinematics.kinematics import Kinematics
    from tscli.kinematics.multi import MultiRobotKinematics
    from tscli.kinematics.urdf_chain import KinematicsError

_EXPORTS = {
    "Kinematics": "tscli.kinematics.kinematics",
    "MultiRobotKinematics": "tscli.kinematics.multi",
    "KinematicsError": "tscli.kinematics.urdf_chain",
}

__all__ = ["Kinematics", "MultiRobotKinematics", "KinematicsError"]


def __getattr__(name: str) -> Any:
    """`Kinematics`, `MultiRobotKinematics` and `KinematicsError`, imported from their modules."""
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'tscli.kinematics' has no attribute {name!r}")
