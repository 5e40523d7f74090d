"""Everything the env needs about one robot: kinematics, collision model, workspace, reach.

The env keeps the envs of one robot in one contiguous slice, so each batched call below runs
once per robot on a slice of the env tensors (a loop over robots, never over envs).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from tscli.collision.config import FeasibilityConfig
from tscli.collision.model import CollisionModel
from tscli.collision.obstacles import Obstacles
from tscli.collision.report import FeasibilityReport
from tscli.collision.tool import ToolGeometry
from tscli.env.config import EnvConfig, WorkspaceConfig
from tscli.kinematics.kinematics import Kinematics
from tscli.robots.pack import RobotPack


def workspace_box(ws: WorkspaceConfig, reach: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The workspace box (lo, hi corners, base frame, m) of `ws` for a robot of this reach."""
    lo = (-ws.half_extent_xy * reach, -ws.half_extent_xy * reach, ws.floor_z_m + ws.z_min_m)
    hi = (ws.half_extent_xy * reach, ws.half_extent_xy * reach, ws.floor_z_m + ws.z_max * reach)
    return lo, hi


@dataclass
class RobotRuntime:
    """One robot of the env.

    Attributes:
        pack: the robot pack.
        envs: slice of env indices that run this robot.
        kinematics: float32 chain base_link → tool link.
        collision: batched feasibility model (workspace and floor of this robot).
        scene_collision: the same model refining obstacle distances only below the obstacles'
            `clearance_m` (all scene sampling needs; same verdicts, fewer exact searches).
        reach: reach (m) used to scale observations, obstacles and the workspace.
        workspace_lo, workspace_hi: (3,) workspace box in the base frame (m).
    """

    pack: RobotPack
    envs: slice
    kinematics: Kinematics
    collision: CollisionModel
    scene_collision: CollisionModel
    reach: float
    workspace_lo: torch.Tensor
    workspace_hi: torch.Tensor

    @staticmethod
    def build(pack: RobotPack, envs: slice, cfg: EnvConfig, tool: ToolGeometry | None = None) -> "RobotRuntime":
        """The robot's runtime for the envs `envs`; `tool`: its tool geometry instead of the
        capsule of cfg.tool."""
        kin = Kinematics.from_pack(pack, dtype=torch.float32)
        reach = pack.datasheet.reach_measured_m or pack.datasheet.reach_m
        ws = cfg.workspace
        lo, hi = workspace_box(ws, reach)
        feas = FeasibilityConfig(workspace_lo=lo, workspace_hi=hi, floor_z=ws.floor_z_m,
                                 ik_position_tol=cfg.ik_tolerance_m,
                                 ik_angle_tol=math.radians(cfg.ik_tolerance_deg))
        tool = tool or ToolGeometry.default(cfg.tool.length_m, cfg.tool.radius_m)
        collision = CollisionModel.from_pack(pack, kin.link_names, tool=tool, config=feas)
        scene = dataclasses.replace(collision, config=dataclasses.replace(
            feas, distance_cutoff=min(feas.distance_cutoff, cfg.obstacles.clearance_m)))
        return RobotRuntime(pack, envs, kin, collision, scene, float(reach), torch.tensor(lo), torch.tensor(hi))

    @property
    def count(self) -> int:
        return self.envs.stop - self.envs.start

    def check(self, q: torch.Tensor, obstacles: Obstacles | None,
              position_error: torch.Tensor | None = None, angle_error: torch.Tensor | None = None,
              scene: bool = False, exact: bool = False) -> tuple[FeasibilityReport, torch.Tensor]:
        """Feasibility report and tool poses (B, 4, 4) of configurations q (B, n).

        scene: use `scene_collision` (obstacle distances exact only below the scene clearance).
        exact: the two-level verdict (contacts the capsules report decided on the meshes,
            `tscli.collision.exact`); False: the capsules alone (conservative).
        """
        poses = self.kinematics.link_poses(q)
        model = self.scene_collision if scene else self.collision
        report = model.check(poses, q=q, obstacles=obstacles, position_error=position_error,
                             angle_error=angle_error, exact=exact)
        return report, poses[:, self.collision.tool_link_index]
