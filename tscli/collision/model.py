"""A robot's collision model as tensors: capsules per link, tool capsules, pair indices.

`CollisionModel.from_pack(pack, link_names)` precomputes everything the batched check needs;
`model.check(link_poses, ...)` runs it (see `tscli.collision.feasibility`). The link poses come
from the kinematics (`link_poses(q) -> (B, L, 4, 4)` over `link_names`): capsules are mapped to
those frames by name, so the model works with any kinematics that names its frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch

from tscli.collision.config import FeasibilityConfig
from tscli.collision.feasibility import check_feasibility
from tscli.collision.errors import CollisionModelError
from tscli.collision.floor import floor_links as moving_floor_links
from tscli.collision.kinematic_tree import movable_ancestry
from tscli.collision.obstacles import Obstacles
from tscli.collision.report import FeasibilityReport
from tscli.collision.tool import ToolGeometry
from tscli.robots.pack import RobotPack, pair_key

TOOL = "<tool>"
"""Owner name of tool capsules in `CollisionModel.capsule_owner`."""


@dataclass
class CollisionModel:
    """Tensors for the batched feasibility check of one robot.

    Attributes:
        robot_id: the pack id.
        link_names: the L frames of the link-pose tensor, in its order.
        capsule_owner: owning link name per capsule, TOOL for tool capsules (C names).
        capsule_link: index into link_names of the frame of each capsule (C,) int64.
        capsule_p0, capsule_p1: segment ends in that frame (C, 3).
        capsule_radius: radii (C,).
        num_robot_capsules: robot capsules come first, tool capsules after them.
        self_pairs: robot capsule index pairs of the checked link pairs the capsules decide
            (P, 2) int64 (every checked pair but the pack's `exact_pairs`).
        exact_pairs: robot capsule index pairs of the pack's `exact_pairs` (E, 2) int64: the
            capsule check skips them; the two-level verdict decides them on the meshes wherever
            their capsules touch.
        tool_pairs: (tool capsule, robot capsule) index pairs (Q, 2) int64.
        all_pairs: self_pairs then tool_pairs (P + Q, 2), evaluated in one call.
        floor_capsules: capsules checked against the floor (those of `floor_links`, and the
            tool's) (F,) int64.
        tool_link_index: index into link_names of the tool link (workspace check).
        lower, upper: joint limits (dof,) rad.
        self_link_pairs: every checked link pair, the exact ones included, by name (for the FCL
            reference and reports).
        exact_link_pairs: the pack's `exact_pairs`, by name.
        tool_links: robot links checked against the tool, by name.
        floor_links: robot links checked against the floor, by name: the links some joint moves,
            minus those whose height is constant and whose mesh clears `config.floor_z`
            (`tscli.collision.floor`); computed for that floor height.
        tool: the tool geometry.
        config: thresholds and search settings.
        link_meshes: (link, mesh file) per collision link: the exact geometry level 2 of the
            two-level check decides on (`tscli.collision.exact`).
    """

    robot_id: str
    link_names: tuple[str, ...]
    capsule_owner: tuple[str, ...]
    capsule_link: torch.Tensor
    capsule_p0: torch.Tensor
    capsule_p1: torch.Tensor
    capsule_radius: torch.Tensor
    num_robot_capsules: int
    self_pairs: torch.Tensor
    tool_pairs: torch.Tensor
    floor_capsules: torch.Tensor
    all_pairs: torch.Tensor
    tool_link_index: int
    lower: torch.Tensor
    upper: torch.Tensor
    self_link_pairs: tuple[tuple[str, str], ...]
    exact_pairs: torch.Tensor
    exact_link_pairs: tuple[tuple[str, str], ...]
    tool_links: tuple[str, ...]
    floor_links: tuple[str, ...]
    tool: ToolGeometry
    config: FeasibilityConfig = field(default_factory=FeasibilityConfig)
    link_meshes: tuple[tuple[str, Path], ...] = ()

    @staticmethod
    def from_pack(
        pack: RobotPack,
        link_names: tuple[str, ...] | list[str],
        tool: ToolGeometry | None = None,
        config: FeasibilityConfig | None = None,
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
    ) -> "CollisionModel":
        """Build the tensors for `pack`, with capsules mapped onto the frames `link_names`.

        The tool is checked against every robot link except the ones in `tool.skip_links`, or
        by default (the MoveIt "adjacent" and "default" rules applied to the tool) the links
        moved by all but at most one of the tool link's joints (for a 6-axis arm: the flange
        link and the wrist link before it) and the links whose capsules the tool already
        overlaps in the pack's home configuration. The floor check covers the links some joint
        moves, except those whose height never changes and whose mesh clears the floor.
        Raises CollisionModelError when a collision link or the tool link is not a frame.
        """
        tool = ToolGeometry.default() if tool is None else tool
        config = FeasibilityConfig() if config is None else config
        names = tuple(link_names)
        index = {name: i for i, name in enumerate(names)}
        tool_link = tool.link or pack.tool_link
        for name in list(pack.link_names) + [tool_link]:
            if name not in index:
                raise CollisionModelError(
                    f"{pack.root / 'robot.toml'}: link {name!r} has no frame among the kinematics links "
                    f"{list(names)}; pass the kinematics' link_names"
                )
        owners, frames, p0, p1, radius = [], [], [], [], []
        caps_of: dict[str, list[int]] = {}
        for link in pack.links:
            for cap in link.capsules:
                caps_of.setdefault(link.link, []).append(len(owners))
                owners.append(link.link)
                frames.append(index[link.link])
                p0.append(cap.p0)
                p1.append(cap.p1)
                radius.append(cap.radius)
        num_robot = len(owners)
        tool_caps = []
        for cap in tool.capsules:
            tool_caps.append(len(owners))
            owners.append(TOOL)
            frames.append(index[tool_link])
            p0.append(cap.p0)
            p1.append(cap.p1)
            radius.append(cap.radius)

        link_pairs = tuple(pack.checked_pairs())
        exact_links = tuple(pair for pair in link_pairs if pair_key(*pair) in pack.exact_pairs)
        self_pairs = [(i, j) for a, b in link_pairs if (a, b) not in exact_links
                      for i in caps_of[a] for j in caps_of[b]]
        exact_pairs = [(i, j) for a, b in exact_links for i in caps_of[a] for j in caps_of[b]]

        ancestry = movable_ancestry(pack.urdf, pack.base_link, list(pack.link_names) + [tool_link])
        tool_depth = len(ancestry[tool_link])
        if tool.skip_links is None:
            skip = {name for name in pack.link_names if tool_depth - len(ancestry[name]) <= 1}
            skip |= tool_overlaps_at_home(pack, tool, tool_link)
        else:
            unknown = set(tool.skip_links) - set(pack.link_names)
            if unknown:
                raise CollisionModelError(f"tool.skip_links: {sorted(unknown)} are not collision links of {pack.id}")
            skip = set(tool.skip_links)
        tool_links = tuple(name for name in pack.link_names if name not in skip) if tool_caps else ()
        tool_pairs = [(t, j) for t in tool_caps for name in tool_links for j in caps_of[name]]
        floor_links = moving_floor_links(pack, ancestry, config.floor_z, config.margin)
        floor_caps = [i for name in floor_links for i in caps_of[name]] + tool_caps

        def long(rows, width=None) -> torch.Tensor:
            t = torch.tensor(rows, dtype=torch.int64, device=device)
            return t.reshape(-1, width) if width else t

        def real(rows, width=None) -> torch.Tensor:
            t = torch.tensor(rows, dtype=dtype, device=device)
            return t.reshape(-1, width) if width else t.reshape(-1)

        return CollisionModel(
            robot_id=pack.id,
            link_names=names,
            capsule_owner=tuple(owners),
            capsule_link=long(frames),
            capsule_p0=real(p0, 3),
            capsule_p1=real(p1, 3),
            capsule_radius=real(radius),
            num_robot_capsules=num_robot,
            self_pairs=long(self_pairs, 2),
            tool_pairs=long(tool_pairs, 2),
            floor_capsules=long(floor_caps),
            all_pairs=long(self_pairs + tool_pairs, 2),
            tool_link_index=index[tool_link],
            lower=real(pack.lower),
            upper=real(pack.upper),
            self_link_pairs=tuple(pair_key(a, b) for a, b in link_pairs),
            exact_pairs=long(exact_pairs, 2),
            exact_link_pairs=tuple(pair_key(a, b) for a, b in exact_links),
            tool_links=tool_links,
            floor_links=floor_links,
            tool=tool,
            config=config,
            link_meshes=tuple((link.link, Path(link.mesh)) for link in pack.links),
        )

    @property
    def device(self) -> torch.device:
        return self.capsule_p0.device

    @property
    def dtype(self) -> torch.dtype:
        return self.capsule_p0.dtype

    def check(
        self,
        link_poses: torch.Tensor,
        q: torch.Tensor | None = None,
        obstacles: Obstacles | None = None,
        position_error: torch.Tensor | None = None,
        angle_error: torch.Tensor | None = None,
        exact: bool = False,
    ) -> FeasibilityReport:
        """Feasibility of B configurations: see `tscli.collision.feasibility.check_feasibility`
        (link_poses (B, L, 4, 4), q (B, dof), obstacles (B or 1, K), residuals (B,)).

        exact: the two-level verdict (`tscli.collision.exact`): where the capsules report a self,
        obstacle, tool or floor contact, or the capsules of an exact pair touch, the flagged pairs
        are decided on the meshes with FCL; the distances stay the capsules' (lower bounds).
        False: the capsules alone (conservative, except for the pack's `exact_pairs`, skipped).
        """
        report = check_feasibility(self, link_poses, q, obstacles, position_error, angle_error)
        if exact:
            from tscli.collision.exact import refine_report

            report = refine_report(self, report, link_poses, obstacles)
        return report


def tool_overlaps_at_home(pack: RobotPack, tool: ToolGeometry, tool_link: str) -> set[str]:
    """Collision links whose capsules the tool capsules overlap at `pack.home` (float64 FK)."""
    from tscli.collision.geometry import segment_segment_distance
    from tscli.kinematics.kinematics import Kinematics

    if not tool.capsules:
        return set()
    fk = Kinematics.from_pack(pack, dtype=torch.float64)
    frames = dict(zip(fk.link_names, fk.link_poses(torch.tensor([pack.home], dtype=torch.float64))[0]))

    def world(link: str, cap) -> tuple[torch.Tensor, torch.Tensor, float]:
        pose = frames[link]
        ends = [pose[:3, :3] @ torch.tensor(p, dtype=torch.float64) + pose[:3, 3] for p in (cap.p0, cap.p1)]
        return ends[0], ends[1], cap.radius

    tool_caps = [world(tool_link, cap) for cap in tool.capsules]
    out = set()
    for link in pack.links:
        for cap in link.capsules:
            a, b, r = world(link.link, cap)
            for ta, tb, tr in tool_caps:
                if float(segment_segment_distance(a, b, ta, tb)) < r + tr:
                    out.add(link.link)
    return out
