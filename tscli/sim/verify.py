"""Cross-check of the batched torch feasibility verdicts against PyBullet.

`pybullet_verdicts` places one slot's robot at each configuration (and its obstacles, set only
when they change from one configuration to the next) and records PyBullet's contact verdicts;
`compare_verdicts` counts, per category, the contacts the torch report misses (PyBullet finds a
contact, torch does not: must be zero, since the torch capsules enclose the meshes) and its false
alarms (torch reports a contact PyBullet does not see: the price of the enclosing geometry).
`cross_check` runs both sides for one robot. PyBullet's robot geometry is the convex hull of each
link's collision mesh with zero margin (`tscli.sim.robot_body`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from tscli.collision.config import FeasibilityConfig
from tscli.collision.model import CollisionModel
from tscli.collision.obstacles import Obstacles
from tscli.collision.report import FeasibilityReport
from tscli.collision.tool import ToolGeometry
from tscli.robots.pack import RobotPack
from tscli.sim.contacts import CATEGORIES
from tscli.sim.errors import SimError
from tscli.sim.transforms import as_numpy as _np
from tscli.sim.world import PyBulletWorld


@dataclass
class CategoryCheck:
    """Agreement of one contact category over N configurations.

    Attributes:
        pybullet, torch: number of configurations each side flags.
        misses: PyBullet flags, torch does not (indices into the N configurations).
        false_alarms: torch flags, PyBullet does not (count).
    """

    pybullet: int
    torch: int
    misses: list[int] = field(default_factory=list)
    false_alarms: int = 0


@dataclass
class CrossCheck:
    """Result of `cross_check` for one robot.

    Attributes:
        robot_id: the pack id.
        configurations: N.
        categories: category name → `CategoryCheck`.
        pybullet_s, torch_s: wall time of each side (s).
        max_fk_error_m: largest tool-link position difference PyBullet vs torch FK (m).
    """

    robot_id: str
    configurations: int
    categories: dict[str, CategoryCheck]
    pybullet_s: float
    torch_s: float
    max_fk_error_m: float

    @property
    def total_misses(self) -> int:
        return sum(len(c.misses) for c in self.categories.values())


def _rows_equal(obstacles: Obstacles, i: int, j: int) -> bool:
    return all(torch.equal(t[i], t[j]) for t in (obstacles.kind, obstacles.pose, obstacles.size, obstacles.valid))


def pybullet_verdicts(
    world: PyBulletWorld,
    slot: int,
    q,
    obstacles: Obstacles | None = None,
    margin: float = 0.0,
    tool_link: str | None = None,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """PyBullet contact verdicts for configurations q (N, n) of `slot`'s robot.

    obstacles: batch 1 (shared) or N (one row per configuration), base frame; None → none.
    Returns category → (N,) bool, and the poses (N, 4, 4) of `tool_link` (default: the slot's
    tool link) in the base frame, as PyBullet computes them.
    """
    qn = _np(q).astype(np.float64)
    if qn.ndim != 2:
        raise SimError(f"q must be (N, n), got shape {qn.shape}")
    n = len(qn)
    if obstacles is not None and obstacles.batch not in (1, n):
        raise SimError(f"obstacles have batch {obstacles.batch}, expected 1 or {n}")
    link = tool_link or world.slots[slot].tool_link
    flags = {k: np.zeros(n, dtype=bool) for k in CATEGORIES}
    poses = np.zeros((n, 4, 4))
    if obstacles is None:
        world.set_obstacles(slot, [], np.zeros((0, 4, 4)), np.zeros((0, 3)))
    for i in range(n):
        if obstacles is not None:
            row = 0 if obstacles.batch == 1 else i
            if i == 0 or (row != 0 and not _rows_equal(obstacles, row, row - 1)):
                world.set_obstacles_from(slot, obstacles, row)
        world.set_configuration(slot, qn[i])
        for kind, hit in world.contacts(slot, margin).items():
            flags[kind][i] = hit
        poses[i] = world.link_pose(slot, link)
    return flags, poses


def compare_verdicts(pybullet: dict[str, np.ndarray], report: FeasibilityReport) -> dict[str, CategoryCheck]:
    """Per category: counts on each side, PyBullet contacts torch misses, torch false alarms."""
    out = {}
    for kind in CATEGORIES:
        pb = np.asarray(pybullet[kind], dtype=bool)
        tr = getattr(report, kind).detach().cpu().numpy().astype(bool)
        if pb.shape != tr.shape:
            raise SimError(f"{kind}: PyBullet has {pb.shape} verdicts, torch {tr.shape}")
        out[kind] = CategoryCheck(
            pybullet=int(pb.sum()),
            torch=int(tr.sum()),
            misses=np.nonzero(pb & ~tr)[0].tolist(),
            false_alarms=int((tr & ~pb).sum()),
        )
    return out


def cross_check(
    pack: RobotPack,
    q: torch.Tensor,
    obstacles: Obstacles | None = None,
    tool: ToolGeometry | None = None,
    floor_z: float = 0.0,
    world: PyBulletWorld | None = None,
    slot: int = 0,
    dtype: torch.dtype = torch.float32,
    model: CollisionModel | None = None,
) -> CrossCheck:
    """Torch (`CollisionModel` on the fused FK, in `dtype`) vs PyBullet verdicts for q (N, n) of one robot.

    float32 is what the env runs. `model` replaces the default `CollisionModel.from_pack(pack,
    kinematics links, tool, floor_z)` (it must use the kinematics' link_names and `dtype`).
    Builds a one-robot world unless `world` (whose `slot` holds this pack, with the same tool
    and floor) is given.
    """
    from tscli.kinematics.kinematics import Kinematics

    tool = ToolGeometry.default() if tool is None else tool
    kin = Kinematics.from_pack(pack, dtype=dtype)
    if model is None:
        model = CollisionModel.from_pack(pack, kin.link_names, tool=tool, config=FeasibilityConfig(floor_z=floor_z),
                                         dtype=dtype)
    q64 = torch.as_tensor(q, dtype=torch.float64)
    t0 = time.perf_counter()
    link_poses = kin.link_poses(q64.to(dtype))
    report = model.check(link_poses, q=q64.to(dtype), obstacles=None if obstacles is None else obstacles.to(dtype=dtype))
    torch_s = time.perf_counter() - t0

    own = world is None
    if own:
        world = PyBulletWorld([pack], tool=tool, floor_z_m=floor_z)
    try:
        t0 = time.perf_counter()
        flags, pb_tool = pybullet_verdicts(world, slot, q64, obstacles)
        pybullet_s = time.perf_counter() - t0
    finally:
        if own:
            world.close()
    torch_tool = link_poses[:, model.tool_link_index, :3, 3].double().numpy()
    fk_err = float(np.abs(pb_tool[:, :3, 3] - torch_tool).max()) if len(q64) else 0.0
    return CrossCheck(pack.id, len(q64), compare_verdicts(flags, report), pybullet_s, torch_s, fk_err)
