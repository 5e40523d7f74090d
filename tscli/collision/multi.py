"""`MultiRobotCollision`: one feasibility check for a batch whose elements are different robots.

The counterpart of `tscli.kinematics.multi.MultiRobotKinematics`: each robot's
`CollisionModel` is padded to the largest capsule count C and pair count P of the set, and the
constant tensors are gathered once per batch element (`set_robot_index`), so a heterogeneous
batch is checked with the same number of torch calls as a single robot.

Padding: every robot gets at least one padded capsule with radius −BIG (its distances are ≈ +BIG,
which `_row_min` reports as +inf) and padded pairs point at it; link poses come from
`MultiRobotKinematics.link_poses`, whose link order per element is that robot's `link_names`.
The verdicts equal the per-robot `check_feasibility` on every element (tested).
"""

from __future__ import annotations

from typing import Sequence

import torch

from tscli.collision.feasibility import (
    BIG,
    INF,
    _row_min,
    assemble_report,
    ik_failure_flags,
    joint_limit_flags,
    obstacle_distances,
)
from tscli.collision.geometry import segment_segment_distance
from tscli.collision.model import CollisionModel, CollisionModelError
from tscli.collision.obstacles import Obstacles
from tscli.collision.report import FeasibilityReport

SELF, TOOL_PAIR, PAD = 0, 1, 2
"""Pair kinds in `MultiRobotCollision`."""


def _stack_padded(rows: list[torch.Tensor], length: int, fill) -> torch.Tensor:
    """Stack tensors of shape (n_r, ...) into (R, length, ...) padded with `fill`."""
    out = rows[0].new_full((len(rows), length, *rows[0].shape[1:]), fill)
    for r, row in enumerate(rows):
        out[r, : row.shape[0]] = row
    return out


class MultiRobotCollision:
    """Feasibility of a heterogeneous batch (see the module docstring).

    Attributes:
        models: the per-robot collision models, indexed by robot number r.
        num_capsules: C, padded capsule count (≥ 1 + the largest robot's).
        robot_index: (B,) long, robot of each batch element.
        capsule_link, capsule_p0, capsule_p1, capsule_radius: per element (B, C), (B, C, 3) ×2, (B, C).
        robot_capsule, tool_capsule, floor_capsule: (B, C) bool masks.
        pairs, pair_kind: (B, P, 2) capsule index pairs and (B, P) kinds (SELF, TOOL_PAIR, PAD).
        tool_link_index: (B,) index into the link axis of the tool link.
        workspace_lo, workspace_hi: (B, 3) boxes (±inf where a robot has none).
        lower, upper: (B, n) joint limits (±inf for padded joints).
    """

    def __init__(self, models: Sequence[CollisionModel], robot_index: torch.Tensor | Sequence[int]):
        if not models:
            raise CollisionModelError("MultiRobotCollision needs at least one collision model")
        self.models = list(models)
        cfgs = {(m.config.margin, m.config.distance_cutoff, m.config.golden_iterations, m.config.floor_z,
                 m.config.joint_limit_tol, m.config.ik_position_tol, m.config.ik_angle_tol) for m in models}
        if len(cfgs) != 1:
            raise CollisionModelError("MultiRobotCollision: the models' configs may differ only in their workspace boxes")
        self.config = models[0].config
        dt = models[0].dtype
        C = 1 + max(len(m.capsule_owner) for m in models)
        P = max(m.all_pairs.shape[0] for m in models)
        n = max(m.lower.numel() for m in models)
        pad_cap = C - 1
        self.num_capsules = C
        self._capsule_link = _stack_padded([m.capsule_link for m in models], C, 0)
        self._p0 = _stack_padded([m.capsule_p0 for m in models], C, 0.0)
        self._p1 = _stack_padded([m.capsule_p1 for m in models], C, 0.0)
        self._radius = _stack_padded([m.capsule_radius for m in models], C, -BIG)
        robot_caps, tool_caps, floor_caps, kinds, los, his = [], [], [], [], [], []
        for m in models:
            total = len(m.capsule_owner)
            robot_caps.append(torch.arange(C) < m.num_robot_capsules)
            tool_caps.append((torch.arange(C) >= m.num_robot_capsules) & (torch.arange(C) < total))
            floor = torch.zeros(C, dtype=torch.bool)
            floor[m.floor_capsules] = True
            floor_caps.append(floor)
            kind = torch.full((P,), PAD, dtype=torch.long)
            kind[: m.self_pairs.shape[0]] = SELF
            kind[m.self_pairs.shape[0]: m.all_pairs.shape[0]] = TOOL_PAIR
            kinds.append(kind)
            cfg = m.config
            los.append(torch.tensor(cfg.workspace_lo if cfg.workspace_lo is not None else (-INF,) * 3, dtype=dt))
            his.append(torch.tensor(cfg.workspace_hi if cfg.workspace_hi is not None else (INF,) * 3, dtype=dt))
        self._robot_capsule, self._tool_capsule = torch.stack(robot_caps), torch.stack(tool_caps)
        self._floor_capsule = torch.stack(floor_caps)
        self._pairs = _stack_padded([m.all_pairs for m in models], P, pad_cap)
        self._pair_kind = torch.stack(kinds)
        self._tool_link_index = torch.tensor([m.tool_link_index for m in models])
        self._workspace_lo, self._workspace_hi = torch.stack(los), torch.stack(his)
        self._lower = _stack_padded([m.lower for m in models], n, -INF)
        self._upper = _stack_padded([m.upper for m in models], n, INF)
        self.set_robot_index(robot_index)

    def set_robot_index(self, robot_index: torch.Tensor | Sequence[int]) -> None:
        """Choose the robot of every batch element: (B,) long in [0, len(models))."""
        idx = torch.as_tensor(robot_index, dtype=torch.long)
        if idx.dim() != 1 or (idx.numel() and (idx.min() < 0 or idx.max() >= len(self.models))):
            raise CollisionModelError(f"robot_index must be a (B,) tensor of ints in [0, {len(self.models)})")
        self.robot_index = idx
        self.capsule_link = self._capsule_link[idx]
        self.capsule_ends = torch.stack((self._p0[idx], self._p1[idx]), dim=2)  # (B, C, 2, 3)
        self.capsule_radius = self._radius[idx]
        self.robot_capsule, self.tool_capsule = self._robot_capsule[idx], self._tool_capsule[idx]
        self.floor_capsule = self._floor_capsule[idx]
        self.pairs, self.pair_kind = self._pairs[idx], self._pair_kind[idx]
        self.tool_link_index = self._tool_link_index[idx]
        self.workspace_lo, self.workspace_hi = self._workspace_lo[idx], self._workspace_hi[idx]
        self.lower, self.upper = self._lower[idx], self._upper[idx]
        self._rows = torch.arange(idx.numel())

    def tool_poses(self, link_poses: torch.Tensor) -> torch.Tensor:
        """Tool link poses (B, 4, 4) from link poses (B, L, 4, 4)."""
        return link_poses[self._rows, self.tool_link_index]

    def check(
        self,
        link_poses: torch.Tensor,
        q: torch.Tensor | None = None,
        obstacles: Obstacles | None = None,
        position_error: torch.Tensor | None = None,
        angle_error: torch.Tensor | None = None,
        body_points: bool = False,
        exact: bool = False,
    ) -> FeasibilityReport:
        """Flags and minimum distances of B configurations, as `check_feasibility` per robot.

        Args:
            link_poses: (B, L, 4, 4) from `MultiRobotKinematics.link_poses` (same robot_index).
            q: (B, n) padded joints, or None (no joint-limit check).
            obstacles: (B or 1, K) obstacles, or None.
            position_error, angle_error: (B,) IK residuals (m, rad), or None.
            body_points: also fill `obstacle_body_point` (B, K, 3) (else it stays None).
            exact: the two-level verdict: where the capsules report a self, obstacle, tool or floor
                contact, each robot's flagged pairs are decided on its meshes
                (`tscli.collision.exact.refine`, one call per robot over its flagged elements).
        """
        cfg = self.config
        batch = link_poses.shape[0]
        if batch != self.robot_index.numel():
            raise CollisionModelError(f"link_poses has batch {batch}, robot_index {self.robot_index.numel()}")
        link_poses = link_poses.to(self.capsule_ends.dtype)
        dev, dt = link_poses.device, link_poses.dtype
        frames = link_poses[self._rows[:, None], self.capsule_link, :3]  # (B, C, 3, 4)
        world = torch.einsum("bcij,bckj->kibc", frames[..., :3], self.capsule_ends) + frames[..., 3].permute(2, 0, 1)
        a, b = world[0], world[1]  # (3, B, C)
        radius = self.capsule_radius  # (B, C)

        i = self.pairs[..., 0][None].expand(3, -1, -1)
        j = self.pairs[..., 1][None].expand(3, -1, -1)
        pair_r = radius.gather(1, self.pairs[..., 0]) + radius.gather(1, self.pairs[..., 1])
        pair_d = segment_segment_distance(a.gather(2, i), b.gather(2, i), a.gather(2, j), b.gather(2, j)) - pair_r
        min_self = _row_min(pair_d.masked_fill(self.pair_kind != SELF, BIG))
        min_tool = _row_min(pair_d.masked_fill(self.pair_kind != TOOL_PAIR, BIG))

        if obstacles is not None and obstacles.count > 0:
            obs_d = obstacle_distances(a, b, radius, obstacles.expand(batch).to(dev, dt), cfg)  # (B, C, K)
            min_obstacle = _row_min(obs_d.masked_fill(~self.robot_capsule[..., None], BIG).flatten(1))
            min_tool = torch.minimum(min_tool, _row_min(obs_d.masked_fill(~self.tool_capsule[..., None], BIG).flatten(1)))
            per_obstacle, nearest = obs_d.min(dim=1)  # (B, K)
            per_obstacle = per_obstacle.masked_fill(per_obstacle > 0.5 * BIG, INF)
            body_point = (_nearest_segment_points(a, b, nearest, obstacles.expand(batch).pose[..., :3, 3].to(dev, dt))
                          if body_points else None)
        else:
            min_obstacle = link_poses.new_full((batch,), INF)
            per_obstacle = link_poses.new_zeros(batch, 0)
            body_point = link_poses.new_zeros(batch, 0, 3) if body_points else None

        if cfg.floor_z is not None:
            lowest = (torch.minimum(a[2], b[2]) - radius).masked_fill(~self.floor_capsule, INF)
            min_floor = lowest.amin(dim=1) - cfg.floor_z
        else:
            min_floor = link_poses.new_full((batch,), INF)

        tool_pos = self.tool_poses(link_poses)[:, :3, 3]
        workspace = ((tool_pos < self.workspace_lo) | (tool_pos > self.workspace_hi)).any(dim=1)
        if q is not None and q.shape != self.lower.shape:
            raise CollisionModelError(f"q must be {tuple(self.lower.shape)}, got {tuple(q.shape)}")
        limits = joint_limit_flags(q, self.lower, self.upper, cfg, batch, dev)
        ik = ik_failure_flags(position_error, angle_error, cfg, batch, dev)
        report = assemble_report(cfg, min_self, min_obstacle, min_tool, min_floor, workspace, limits, ik, per_obstacle,
                                 body_point)
        if exact:
            self._refine(report, link_poses, obstacles)
        return report

    def _refine(self, report: FeasibilityReport, link_poses: torch.Tensor, obstacles: Obstacles | None) -> None:
        """Decide the report's contact flags on the meshes where the capsules raised one or touch
        for an exact pair (in place)."""
        from tscli.collision.exact import CONTACT_CATEGORIES, exact_pairs_near, refine

        flagged = report.self_collision | report.obstacle_collision | report.tool_collision | report.floor_violation
        for r, model in enumerate(self.models):
            if model.exact_pairs.numel():
                mine = (self.robot_index == r).nonzero().squeeze(1).to(flagged.device)
                near = exact_pairs_near(model, link_poses[mine, :len(model.link_names)]).to(flagged.device)
                flagged[mine] |= near
        rows = flagged.nonzero().squeeze(1)
        if rows.numel() == 0:
            return
        batch = link_poses.shape[0]
        robots = self.robot_index[rows.cpu()]
        for r in robots.unique().tolist():
            sel = rows[(robots == r).to(rows.device)]
            model = self.models[r]
            obs = None
            if obstacles is not None and obstacles.count > 0:
                obs = obstacles.expand(batch).select(sel.to(obstacles.kind.device))
            exact = refine(model, link_poses[sel, :len(model.link_names)], obs)
            for name in CONTACT_CATEGORIES:
                flags = getattr(report, name)
                flags[sel] = torch.from_numpy(exact[name]).to(flags.device)


def _nearest_segment_points(a: torch.Tensor, b: torch.Tensor, capsule: torch.Tensor, centre: torch.Tensor
                            ) -> torch.Tensor:
    """Points (B, K, 3) of segments a–b (3, B, C) number `capsule` (B, K) closest to `centre` (B, K, 3)."""
    index = capsule[None].expand(3, -1, -1)
    p0, p1 = a.gather(2, index).permute(1, 2, 0), b.gather(2, index).permute(1, 2, 0)  # (B, K, 3)
    d = p1 - p0
    s = ((centre - p0) * d).sum(-1) / (d * d).sum(-1).clamp_min(1e-12)
    return p0 + s.clamp(0.0, 1.0)[..., None] * d
