"""Full-body feasibility: capsule models of the robot, batched torch checks, FCL reference.

- `CollisionModel.from_pack(pack, link_names, tool, config)` (`model.py`) and
  `model.check(link_poses, q, obstacles, position_error, angle_error) -> FeasibilityReport`
  (`feasibility.py`, `report.py`): one batched call per env step.
- `Obstacles` (`obstacles.py`): boxes, spheres, cylinders, K slots per env with a mask.
- `ToolGeometry` (`tool.py`), `FeasibilityConfig` (`config.py`).
- `fit_capsule` / `fit_capsules` (`capsule_fit.py`): enclosing capsules for robot packs, several
  per link over convex slab pieces of the mesh (`slabs.py`).
- `floor.py`: which links the floor check covers (moving ones, minus constant-height links above it).
- `FclReference` (`fcl_reference.py`): exact mesh checks; `validation.py` compares the two
  (`capsule_agreement`: the figures `add-robot` records).
- `geometry.py`: the batched distance primitives (coordinates-first tensors).
- `mesh_boxes.py`: a mesh → a few boxes that enclose it (mesh obstacles of a cell).
"""

from tscli.collision.config import FeasibilityConfig
from tscli.collision.model import CollisionModel, CollisionModelError
from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Box, Cylinder, ObstacleError, Obstacles, Sphere
from tscli.collision.report import FeasibilityReport
from tscli.collision.tool import ToolGeometry

__all__ = [
    "BOX",
    "CYLINDER",
    "SPHERE",
    "Box",
    "CollisionModel",
    "CollisionModelError",
    "Cylinder",
    "FeasibilityConfig",
    "FeasibilityReport",
    "ObstacleError",
    "Obstacles",
    "Sphere",
    "ToolGeometry",
]
