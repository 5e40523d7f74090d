"""Compare the batched torch check with the exact FCL mesh check on random scenes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from tscli.collision.fcl_reference import FclReference, FclResult
from tscli.collision.model import CollisionModel
from tscli.collision.pk_poses import PkLinkPoses
from tscli.collision.report import FeasibilityReport
from tscli.collision.scenes import random_configurations, random_obstacles
from tscli.robots.pack import RobotPack


@dataclass(frozen=True)
class CategoryStats:
    """Agreement of one category over n configurations.

    Attributes:
        n: configurations compared.
        fcl_positive: configurations FCL flags.
        torch_positive: configurations the torch check flags.
        missed: flagged by FCL but not by torch (must be 0).
        false_alarms: flagged by torch but not by FCL.
    """

    n: int
    fcl_positive: int
    torch_positive: int
    missed: int
    false_alarms: int

    @property
    def false_alarm_rate(self) -> float:
        """false_alarms / configurations FCL finds free (0 when there are none)."""
        free = self.n - self.fcl_positive
        return self.false_alarms / free if free else 0.0


def compare(report: FeasibilityReport, reference: FclResult) -> dict[str, CategoryStats]:
    """Category → agreement stats between a torch report and the FCL result of the same batch."""
    out = {}
    for name in FclResult.CATEGORIES:
        mine = getattr(report, name).cpu().numpy().astype(bool)
        ref = getattr(reference, name)
        out[name] = CategoryStats(
            n=len(ref),
            fcl_positive=int(ref.sum()),
            torch_positive=int(mine.sum()),
            missed=int((ref & ~mine).sum()),
            false_alarms=int((mine & ~ref).sum()),
        )
    return out


@dataclass
class RandomScenes:
    """A batch of random configurations with random obstacles for one robot.

    Attributes:
        q: joints (B, dof) float64.
        link_poses: frames of `link_names` (B, L, 4, 4) float64.
        link_names: frame names of the poses.
        obstacles: per-config obstacles (B, K).
    """

    q: torch.Tensor
    link_poses: torch.Tensor
    link_names: tuple[str, ...]
    obstacles: object


def random_scenes(pack: RobotPack, batch: int, obstacles: int = 8, seed: int = 0, min_count: int | None = None) -> RandomScenes:
    """Uniform joints inside the limits and `obstacles` mixed obstacles within reach per config."""
    g = torch.Generator().manual_seed(seed)
    fk = PkLinkPoses(pack, dtype=torch.float64)
    q = random_configurations(pack, batch, g)
    poses = fk(q)
    reach = pack.datasheet.reach_measured_m or pack.datasheet.reach_m
    shoulder_z = float(fk(torch.tensor([pack.home], dtype=torch.float64))[0, 1, 2, 3])
    obs = random_obstacles(batch, obstacles, g, reach=reach, centre_z=shoulder_z, min_count=min_count)
    return RandomScenes(q=q, link_poses=poses, link_names=fk.link_names, obstacles=obs)


def validate_against_fcl(
    pack: RobotPack, model: CollisionModel, scenes: RandomScenes, chunk: int = 4096
) -> dict[str, CategoryStats]:
    """Run both checks on the same scenes (torch in chunks of `chunk`) and compare them."""
    reference = FclReference(pack, model)
    reports, results = [], []
    for start in range(0, scenes.q.shape[0], chunk):
        sl = slice(start, start + chunk)
        obs = scenes.obstacles
        part = type(obs)(obs.kind[sl], obs.pose[sl], obs.size[sl], obs.valid[sl])
        reports.append(model.check(scenes.link_poses[sl].to(model.dtype), scenes.q[sl], part))
        results.append(reference.check(scenes.link_poses[sl].numpy(), part))
    report = FeasibilityReport(**{k: torch.cat([r.as_dict()[k] for r in reports]) for k in reports[0].as_dict()})
    result = FclResult(**{k: np.concatenate([getattr(r, k) for r in results]) for k in FclResult.CATEGORIES})
    return compare(report, result)


AGREEMENT_OBSTACLES = 6
"""Random obstacles per configuration in `capsule_agreement`'s obstacle category (3 to this many)."""


def capsule_agreement(pack: RobotPack, samples: int, seed: int = 0, chunk: int = 4096,
                      obstacles: int = AGREEMENT_OBSTACLES) -> dict[str, tuple[CategoryStats, CategoryStats]]:
    """Agreement of the capsules alone and of the two-level verdict with FCL on the pack's meshes.

    `samples` configurations uniform inside the joint limits (torch generator `seed`), no tool,
    the floor at z = 0 and the pack's checked pairs, the checks in float32 as in the env; each
    configuration also gets 3 to `obstacles` random boxes, spheres and cylinders within reach
    (generator `seed + 1`, so the configurations do not depend on it; 0: none). Returns
    {"self_collision", "floor_violation", "obstacle_collision" (only with obstacles)} →
    (capsules vs FCL, two-level verdict vs FCL).
    """
    from tscli.collision.config import FeasibilityConfig
    from tscli.collision.exact import refine_report
    from tscli.collision.tool import ToolGeometry

    fk = PkLinkPoses(pack, dtype=torch.float64)
    q = random_configurations(pack, samples, torch.Generator().manual_seed(seed))
    obs = None
    if obstacles > 0:
        reach = pack.datasheet.reach_measured_m or pack.datasheet.reach_m
        shoulder_z = float(fk(torch.tensor([pack.home], dtype=torch.float64))[0, 1, 2, 3])
        obs = random_obstacles(samples, obstacles, torch.Generator().manual_seed(seed + 1), reach=reach,
                               centre_z=shoulder_z, min_count=min(3, obstacles))
    model = CollisionModel.from_pack(pack, fk.link_names, tool=ToolGeometry.none(), config=FeasibilityConfig())
    reference = FclReference(pack, model)
    fast, exact, results = [], [], []
    for start in range(0, samples, chunk):
        poses = fk(q[start : start + chunk])
        part = None if obs is None else obs.select(torch.arange(start, min(start + chunk, samples)))
        report = model.check(poses.to(model.dtype), obstacles=part)
        fast.append(FeasibilityReport(**{k: v.clone() for k, v in report.as_dict().items()}))
        exact.append(refine_report(model, report, poses, part))  # FCL on the float64 poses, as the reference
        results.append(reference.check(poses.numpy(), part))

    def joined(reports: list[FeasibilityReport]) -> FeasibilityReport:
        return FeasibilityReport(**{k: torch.cat([r.as_dict()[k] for r in reports]) for k in reports[0].as_dict()})

    result = FclResult(**{k: np.concatenate([getattr(r, k) for r in results]) for k in FclResult.CATEGORIES})
    fast_stats, exact_stats = compare(joined(fast), result), compare(joined(exact), result)
    names = ("self_collision", "floor_violation") + (("obstacle_collision",) if obs is not None else ())
    return {name: (fast_stats[name], exact_stats[name]) for name in names}
