"""The result of one batched feasibility check."""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch


@dataclass
class FeasibilityReport:
    """Per-configuration flags and minimum distances, all (B,).

    Flags (bool):
        self_collision: two robot links of a checked pair (pack.checked_pairs()) overlap.
        obstacle_collision: a robot link overlaps an obstacle.
        tool_collision: the tool overlaps an obstacle or a robot link it is checked against.
        workspace_violation: the tool link origin is outside the workspace box.
        floor_violation: a moving link (not fixed to the base) or the tool reaches below the floor.
        joint_limit_violation: a joint is outside its limits (beyond the tolerance).
        ik_failure: the IK residual is above tolerance (False where no residual was given).

    Distances (m; +inf where there is nothing to measure; negative = penetration depth of the
    capsule models). Exact up to the search slack below `distance_cutoff`, lower bounds above:
        min_self_distance, min_obstacle_distance (robot links vs obstacles),
        min_tool_distance (tool vs obstacles and checked links), min_floor_distance
        (lowest moving point above the floor).

    Per obstacle (B, K): obstacle_clearance, the distance from the whole body (links and tool)
    to each obstacle slot (+inf for unused slots; same accuracy rules as above).
    Per obstacle (B, K, 3), `MultiRobotCollision` only: obstacle_body_point, the point of the
    body capsule nearest to that obstacle that lies closest to the obstacle's centre (base
    frame, m): where on the arm a collision with it would happen.
    """

    self_collision: torch.Tensor
    obstacle_collision: torch.Tensor
    tool_collision: torch.Tensor
    workspace_violation: torch.Tensor
    floor_violation: torch.Tensor
    joint_limit_violation: torch.Tensor
    ik_failure: torch.Tensor
    min_self_distance: torch.Tensor
    min_obstacle_distance: torch.Tensor
    min_tool_distance: torch.Tensor
    min_floor_distance: torch.Tensor
    obstacle_clearance: torch.Tensor | None = None
    obstacle_body_point: torch.Tensor | None = None

    FLAGS = (
        "self_collision",
        "obstacle_collision",
        "tool_collision",
        "workspace_violation",
        "floor_violation",
        "joint_limit_violation",
        "ik_failure",
    )

    @property
    def collision(self) -> torch.Tensor:
        """Any contact: self, obstacle or tool (B,) bool."""
        return self.self_collision | self.obstacle_collision | self.tool_collision

    @property
    def feasible(self) -> torch.Tensor:
        """No flag raised (B,) bool."""
        out = torch.ones_like(self.self_collision)
        for name in self.FLAGS:
            out &= ~getattr(self, name)
        return out

    def as_dict(self) -> dict[str, torch.Tensor]:
        """Field name → tensor (per-config fields only)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("obstacle_clearance", "obstacle_body_point")}
