"""Batched kinematics of robot packs.

- `Kinematics` (`kinematics.py`): one robot; `fk(q) (B,4,4)`, `link_poses(q) (B,L,4,4)`,
  `jacobian(q) (B,6,n)`, `fk_and_jacobian(q)`, limits `lower/upper/velocity (n,)`,
  `link_names`, `link_index(names)`, `pk_chain()` (pytorch-kinematics reference).
- `MultiRobotKinematics` (`multi.py`): a batch whose elements are different robots, joints padded
  to the largest dof with a mask.
- `fused.py`: the fused FK/Jacobian kernel; `urdf_chain.py`: float64 URDF chain reader;
  `rotations.py`: quaternions, rotation log, pose errors.
"""

from tscli.kinematics.kinematics import Kinematics
from tscli.kinematics.multi import MultiRobotKinematics
from tscli.kinematics.urdf_chain import KinematicsError

__all__ = ["Kinematics", "MultiRobotKinematics", "KinematicsError"]
