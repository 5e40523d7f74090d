"""`taskspace bench collision`: batched capsule feasibility vs FCL on the meshes, same run.

What is timed, per built-in robot, on one batch of random configurations (uniform inside the
joint limits) each with its own scene of `obstacles` mixed boxes/spheres/cylinders within reach:
- torch: `CollisionModel.check` (self pairs, tool, obstacles, floor, workspace, joint limits)
  on precomputed float32 link poses, median of `repeats` calls after warm-up, in wall time and
  in process CPU time (the latter does not count time the OS gave to other jobs); also with
  the fused FK (`tscli.kinematics`) included;
- FCL: `FclReference.check` (python-fcl on the collision meshes, tool capsule, obstacle
  primitives, floor box, plus the containment test) on the same configurations, one pass.
The two results are compared per category: misses (FCL finds, torch does not; must be 0) and
false alarms (torch flags, FCL does not).

The full verdict (`model.check(..., exact=True)`: the capsules, then FCL on the pairs they flag,
`tscli.collision.exact`) is timed and compared the same way, on the random batch and on a
near-contact-heavy set: random scenes (4 times the batch drawn) kept where the capsules report
a self, obstacle, tool or floor contact, i.e. every configuration needs the narrow phase. On
that set the fast model, the full verdict and FCL alone are timed in the same process
(`near_contact`), so their ratios hold on a loaded machine too.

Threads: with `threads=None` the torch check is timed with 1 and with 2 threads and the faster
is used (on the 2-core machine 1 thread won: many small ops, thread start-up dominates).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Sequence

import torch

import robot_packs
from tscli.bench.timing import median_seconds
from tscli.collision.config import FeasibilityConfig
from tscli.collision.fcl_reference import FclReference, FclResult
from tscli.collision.model import CollisionModel
from tscli.collision.validation import CategoryStats, compare, random_scenes
from tscli.robots.pack import RobotPack
from tscli.robots.registry import discover

COLLISION_CATEGORIES = ("self_collision", "obstacle_collision", "tool_collision", "floor_violation")

BYTES_PER_CONFIG = 16 * 1024
BYTES_PER_CONFIG_OBSTACLE = 2 * 1024
"""Peak memory of one configuration of the batch: BYTES_PER_CONFIG plus BYTES_PER_CONFIG_OBSTACLE per
obstacle of its scene (the peak resident-set growth per configuration between batches of 2 048 and
16 384 on the CRX was 7.5 kB plus 1.4 kB per obstacle; rounded up)."""


def check_batch_memory(batch: int, obstacles: int) -> None:
    """TaskspaceError (one line, `tscli.train.trainer.check_memory_need`) when a batch of `batch`
    configurations with `obstacles` obstacles each cannot fit in the available memory."""
    from tscli.train.trainer import check_memory_need

    need = batch * (BYTES_PER_CONFIG + obstacles * BYTES_PER_CONFIG_OBSTACLE)
    check_memory_need(need, f"--batch {batch} with --obstacles {obstacles}", "lower --batch (or --obstacles)")


def workspace_config(pack: RobotPack) -> FeasibilityConfig:
    """A workspace box of ±reach in x, y and 0 .. 1.2 reach in z, floor at z = 0."""
    reach = pack.datasheet.reach_measured_m or pack.datasheet.reach_m
    return FeasibilityConfig(workspace_lo=(-reach, -reach, 0.0), workspace_hi=(reach, reach, 1.2 * reach), floor_z=0.0)


def bench_robot(pack: RobotPack, batch: int, obstacles: int, repeats: int, threads: int, seed: int) -> dict:
    """Timings and agreement for one robot (see the module docstring)."""
    from tscli.kinematics import Kinematics

    torch.set_num_threads(threads)
    scenes = random_scenes(pack, batch, obstacles=obstacles, seed=seed)
    kin = Kinematics.from_pack(pack, dtype=torch.float32)
    model = CollisionModel.from_pack(pack, kin.link_names, config=workspace_config(pack))
    poses64 = Kinematics.from_pack(pack, dtype=torch.float64).link_poses(scenes.q)
    poses = poses64.float()
    q = scenes.q.float()
    obs = scenes.obstacles

    check_s = median_seconds(lambda: model.check(poses, q, obs), repeats)
    check_cpu_s = median_seconds(lambda: model.check(poses, q, obs), repeats, clock=time.process_time)
    with_fk_s = median_seconds(lambda: model.check(kin.link_poses(q), q, obs), repeats)
    report = model.check(poses, q, obs)

    exact_repeats = max(1, repeats // 4)
    exact_s = median_seconds(lambda: model.check(poses, q, obs, exact=True), exact_repeats)
    exact_report = model.check(poses, q, obs, exact=True)

    reference = FclReference(pack, model)
    t0 = time.perf_counter()
    result = reference.check(poses64.numpy(), obs)
    fcl_s = time.perf_counter() - t0
    stats = compare(report, result)
    exact_stats = compare(exact_report, result)
    near = near_contact_bench(pack, model, kin, batch, obstacles, repeats, seed)
    return {
        "exact_configs_per_s": batch / exact_s,
        "exact_missed_vs_fcl": sum(exact_stats[c].missed for c in COLLISION_CATEGORIES),
        "exact_false_alarms_vs_fcl": sum(exact_stats[c].false_alarms for c in COLLISION_CATEGORIES),
        "near_contact": near,
        "batch": batch,
        "obstacles": obstacles,
        "ms_per_batch": check_s * 1e3,
        "configs_per_s": batch / check_s,
        "configs_per_cpu_s": batch / max(check_cpu_s, 1e-9),
        "configs_per_s_with_fk": batch / with_fk_s,
        "fcl_configs_per_s": batch / fcl_s,
        "missed_vs_fcl": sum(s.missed for s in stats.values()),
        "categories": {name: _stats_dict(s) for name, s in stats.items()},
    }


def near_contact_bench(pack: RobotPack, model: CollisionModel, kin, batch: int, obstacles: int, repeats: int,
                       seed: int) -> dict:
    """The fast model, the full verdict and FCL alone on configurations the capsules flag (see the
    module docstring): configs/s of each, and the misses and false alarms of both checks vs FCL."""
    scenes = random_scenes(pack, 4 * batch, obstacles=obstacles, seed=seed + 1000)
    poses64 = kin.to(torch.float64).link_poses(scenes.q)
    flagged = model.check(poses64.float(), scenes.q.float(), scenes.obstacles)
    contact = flagged.self_collision | flagged.obstacle_collision | flagged.tool_collision | flagged.floor_violation
    rows = contact.nonzero().squeeze(1)[:batch]
    n = int(rows.numel())
    if n == 0:
        return {"configs": 0}
    poses64 = poses64[rows]
    poses, q, obs = poses64.float(), scenes.q[rows].float(), scenes.obstacles.select(rows)
    fast_s = median_seconds(lambda: model.check(poses, q, obs), repeats)
    exact_s = median_seconds(lambda: model.check(poses, q, obs, exact=True), max(1, repeats // 4))
    t0 = time.perf_counter()
    result = FclReference(pack, model).check(poses64.numpy(), obs)
    fcl_s = time.perf_counter() - t0
    fast = compare(model.check(poses, q, obs), result)
    exact = compare(model.check(poses, q, obs, exact=True), result)
    return {
        "configs": n,
        "configs_per_s": n / fast_s,
        "exact_configs_per_s": n / exact_s,
        "fcl_configs_per_s": n / fcl_s,
        "exact_speedup_vs_fcl": fcl_s / exact_s,
        "missed_vs_fcl": sum(fast[c].missed for c in COLLISION_CATEGORIES),
        "false_alarms_vs_fcl": sum(fast[c].false_alarms for c in COLLISION_CATEGORIES),
        "exact_missed_vs_fcl": sum(exact[c].missed for c in COLLISION_CATEGORIES),
        "exact_false_alarms_vs_fcl": sum(exact[c].false_alarms for c in COLLISION_CATEGORIES),
    }


def _stats_dict(s: CategoryStats) -> dict:
    return {
        "fcl_positive": s.fcl_positive,
        "torch_positive": s.torch_positive,
        "missed": s.missed,
        "false_alarms": s.false_alarms,
        "false_alarm_rate": s.false_alarm_rate,
    }


def measure_threads(pack: RobotPack, batch: int, obstacles: int, repeats: int, seed: int) -> dict[int, float]:
    """configs/s of the torch check with 1 and 2 torch threads (same scenes)."""
    scenes = random_scenes(pack, batch, obstacles=obstacles, seed=seed)
    model = CollisionModel.from_pack(pack, scenes.link_names, config=workspace_config(pack))
    poses, q = scenes.link_poses.float(), scenes.q.float()
    out = {}
    before = torch.get_num_threads()
    for n in (1, 2):
        torch.set_num_threads(n)
        out[n] = batch / median_seconds(lambda: model.check(poses, q, scenes.obstacles), repeats)
    torch.set_num_threads(before)
    return out


def run_collision_bench(
    batch: int = 1024,
    obstacles: int = 8,
    robots: Sequence[str] | None = None,
    repeats: int = 20,
    threads: int | None = None,
    seed: int = 0,
    robot_path: Sequence[str | Path] = (),
) -> dict:
    """The benchmark over the built-in robots (or `robots`: ids in the registry, searched with
    `robot_path` too; RegistryError naming the known ids for one it lacks); returns one dict.

    Top-level keys: configs_per_s (all robots' configs / total check time), batch,
    missed_vs_fcl (sum over robots and categories), false_alarm_rate (false alarms / FCL-free
    cases over the collision categories self, obstacle, tool, floor), fcl_configs_per_s,
    speedup_vs_fcl, configs_per_s_with_fk, configs_per_cpu_s (the same check timed with process
    CPU time: robust to other jobs on a shared machine), load_average_1min, threads,
    threads_measured, false_alarm_rate_by_category, robots (per-robot details);
    exact_configs_per_s, exact_missed_vs_fcl, exact_false_alarms_vs_fcl (the full verdict on the
    random batch) and near_contact (configs, configs_per_s, exact_configs_per_s,
    fcl_configs_per_s, exact_missed_vs_fcl, exact_false_alarms_vs_fcl on the near-contact set).
    """
    check_batch_memory(batch, obstacles)
    registry = discover(robot_path)
    packs = [registry.get(robot_id) for robot_id in (robots or robot_packs.BUILTIN_IDS)]
    before = torch.get_num_threads()
    measured = measure_threads(packs[0], batch, obstacles, max(5, repeats // 2), seed) if threads is None else {}
    chosen = threads if threads is not None else max(measured, key=measured.get)
    try:
        per_robot = {p.id: bench_robot(p, batch, obstacles, repeats, chosen, seed + i) for i, p in enumerate(packs)}
    finally:
        torch.set_num_threads(before)

    def total_rate(key: str) -> float:
        return len(per_robot) * batch / sum(batch / r[key] for r in per_robot.values())

    by_category = {}
    for name in FclResult.CATEGORIES:
        fa = sum(r["categories"][name]["false_alarms"] for r in per_robot.values())
        free = sum(batch - r["categories"][name]["fcl_positive"] for r in per_robot.values())
        by_category[name] = fa / free if free else 0.0
    fa = sum(r["categories"][c]["false_alarms"] for r in per_robot.values() for c in COLLISION_CATEGORIES)
    free = sum(batch - r["categories"][c]["fcl_positive"] for r in per_robot.values() for c in COLLISION_CATEGORIES)
    configs_per_s = total_rate("configs_per_s")
    fcl_rate = total_rate("fcl_configs_per_s")
    near = [r["near_contact"] for r in per_robot.values() if r["near_contact"]["configs"]]

    def near_rate(key: str) -> float | None:
        return sum(x["configs"] for x in near) / sum(x["configs"] / x[key] for x in near) if near else None

    return {
        "exact_configs_per_s": total_rate("exact_configs_per_s"),
        "exact_missed_vs_fcl": sum(r["exact_missed_vs_fcl"] for r in per_robot.values()),
        "exact_false_alarms_vs_fcl": sum(r["exact_false_alarms_vs_fcl"] for r in per_robot.values()),
        "near_contact": {
            "configs": sum(x["configs"] for x in near),
            "configs_per_s": near_rate("configs_per_s"),
            "exact_configs_per_s": near_rate("exact_configs_per_s"),
            "fcl_configs_per_s": near_rate("fcl_configs_per_s"),
            "exact_missed_vs_fcl": sum(x["exact_missed_vs_fcl"] for x in near),
            "exact_false_alarms_vs_fcl": sum(x["exact_false_alarms_vs_fcl"] for x in near),
        },
        "configs_per_s": configs_per_s,
        "batch": batch,
        "missed_vs_fcl": sum(r["missed_vs_fcl"] for r in per_robot.values()),
        "false_alarm_rate": fa / free if free else 0.0,
        "fcl_configs_per_s": fcl_rate,
        "speedup_vs_fcl": configs_per_s / fcl_rate,
        "configs_per_s_with_fk": total_rate("configs_per_s_with_fk"),
        "configs_per_cpu_s": total_rate("configs_per_cpu_s"),
        "load_average_1min": os.getloadavg()[0],
        "obstacles": obstacles,
        "threads": chosen,
        "threads_measured": {str(k): v for k, v in measured.items()},
        "false_alarm_rate_by_category": by_category,
        "robots": per_robot,
    }
