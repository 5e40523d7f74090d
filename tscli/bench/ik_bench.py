"""`taskspace bench ik`: incremental and global IK against pytorch-kinematics' PseudoInverseIK.

Incremental: a batch of `batch` problems mixed over the built-in robots (element b runs robot
b mod 3), q uniform inside the limits, targets FK(q + dq) with q + dq inside the limits and a
tool step of at most 3 cm / 5° (`reachable_steps`), velocity box of control period `dt`.
`IncrementalIK` on the `MultiRobotKinematics` batch against a seeded `PseudoInverseIK` per robot
(same start q, same targets, same tolerance 1e-4 m / 1e-3 rad, 10 iterations, early stop,
the same joint limits), both float32. The time per batch is the median over repeats, wall clock
(`ms_per_batch`) and process CPU time (`cpu_ms_per_batch`, less sensitive to other processes
on a shared machine); `speedup_vs_pseudoinverse` is the wall-clock ratio.

Global: `global_poses` random reachable poses per robot (FK of uniform in-limit q),
`GlobalIK` with random restarts; solve rate, solves/s, joint-limit violations. Baseline:
`PseudoInverseIK` with 10 random restarts and 50 iterations on the first
`baseline_global_poses` of the same poses.

Threads: the incremental timing is repeated with 1 and 2 torch threads; the run uses the
faster (`threads` in the result). On the 2-core development machine 1 thread won for these
small batched ops (the extra thread's sync costs more than it parallelises).
"""

from __future__ import annotations

import time
from typing import Callable

import torch

from tscli.bench.timing import median_seconds
from tscli.ik.global_ik import GlobalIK
from tscli.ik.incremental import IncrementalIK
from tscli.ik.targets import reachable_steps
from tscli.kinematics.kinematics import Kinematics
from tscli.kinematics.multi import MultiRobotKinematics

BUILTIN_ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")
POSITION_TOLERANCE = 1e-4
ANGLE_TOLERANCE = 1e-3


def _median_ms(fn: Callable[[], object], repeats: int, cpu: bool = False) -> float:
    """Median wall-clock (or process CPU) milliseconds of fn() over `repeats` calls, after a warm-up."""
    return median_seconds(fn, repeats, clock=time.process_time if cpu else time.perf_counter) * 1e3


def _pk_seeded(kin: Kinematics, q0: torch.Tensor, target: torch.Tensor, iterations: int = 10):
    """pytorch-kinematics PseudoInverseIK warm-started at q0 (one retry per problem)."""
    import pytorch_kinematics as pk

    limits = torch.stack([kin.lower, kin.upper], dim=1)
    solver = pk.PseudoInverseIK(
        kin.pk_chain(), pos_tolerance=POSITION_TOLERANCE, rot_tolerance=ANGLE_TOLERANCE,
        retry_configs=q0.clone(), joint_limits=limits, max_iterations=iterations,
        early_stopping_any_converged=True, early_stopping_no_improvement=None,
    )
    # one seed per problem: PseudoInverseIK reads (M, retries, dof) seeds when retries == 1
    solver.initial_config = q0[:, None, :].clone()
    solver.num_retries = 1
    sol = solver.solve(pk.Transform3d(matrix=target))
    return sol.converged_any, sol.solutions[:, 0]


def _pk_global(kin: Kinematics, target: torch.Tensor, generator: torch.Generator):
    import pytorch_kinematics as pk

    limits = torch.stack([kin.lower, kin.upper], dim=1)
    solver = pk.PseudoInverseIK(
        kin.pk_chain(), pos_tolerance=POSITION_TOLERANCE, rot_tolerance=ANGLE_TOLERANCE,
        retry_configs=kin.random_q(10, generator), joint_limits=limits, max_iterations=50,
        early_stopping_any_converged=True,
    )
    return solver.solve(pk.Transform3d(matrix=target)).converged_any


def _incremental(kins, batch: int, dt: float, repeats: int, generator: torch.Generator) -> dict:
    robot_index = torch.arange(batch) % len(kins)
    n = max(k.dof for k in kins)
    q0 = torch.zeros(batch, n)
    goal = torch.zeros(batch, 4, 4)
    for r, kin in enumerate(kins):
        sel = robot_index == r
        q, _, target = reachable_steps(kin, int(sel.sum()), joint_step=0.1, generator=generator)
        q0[sel, : kin.dof] = q
        goal[sel] = target
    multi = MultiRobotKinematics(kins, robot_index)
    ik = IncrementalIK(multi)
    res = ik.solve(q0, goal, dt=dt)
    timings = {}
    for threads in (1, 2):
        torch.set_num_threads(threads)
        timings[threads] = _median_ms(lambda: ik.solve(q0, goal, dt=dt), repeats)
    threads = min(timings, key=timings.get)
    torch.set_num_threads(threads)
    ours_ms = _median_ms(lambda: ik.solve(q0, goal, dt=dt), repeats)
    ours_cpu_ms = _median_ms(lambda: ik.solve(q0, goal, dt=dt), repeats, cpu=True)

    groups = [(kin, (robot_index == r).nonzero()[:, 0]) for r, kin in enumerate(kins)]

    def baseline():
        return [_pk_seeded(kin, q0[idx, : kin.dof], goal[idx]) for kin, idx in groups]

    base = baseline()
    base_conv = sum(int(c.sum()) for c, _ in base) / batch
    base_ms = _median_ms(baseline, max(2, repeats // 5))
    base_cpu_ms = _median_ms(baseline, max(2, repeats // 5), cpu=True)
    inside = multi.within_limits(res.joints)
    box = ((res.joints - q0).abs() <= multi.velocity * dt + 1e-6).all(dim=1)
    return {
        "incremental": {
            "batch": batch,
            "robots": [k.name for k in kins],
            "dt_s": dt,
            "max_step": "3 cm / 5 deg",
            "converged_rate": float(res.converged.float().mean()),
            "ms_per_batch": ours_ms,
            "cpu_ms_per_batch": ours_cpu_ms,
            "ms_per_batch_by_threads": {str(t): v for t, v in timings.items()},
            "iterations": res.iterations,
            "max_position_error_m": float(res.position_error.max()),
            "max_angle_error_rad": float(res.angle_error.max()),
            "limit_violations": int((~inside).sum()),
            "velocity_violations": int((~box).sum()),
        },
        "baseline_pseudoinverse": {
            "converged_rate": base_conv,
            "ms_per_batch": base_ms,
            "cpu_ms_per_batch": base_cpu_ms,
            "iterations": 10,
        },
        "speedup_vs_pseudoinverse": base_ms / ours_ms,
        "threads": threads,
    }


def _global(kins, poses: int, baseline_poses: int, generator: torch.Generator) -> dict:
    per_robot, total_s, solved, violations = {}, 0.0, 0, 0
    base_solved, base_n, base_s = 0, 0, 0.0
    for kin in kins:
        target = kin.fk(kin.random_q(poses, generator))
        gik = GlobalIK(kin)
        t0 = time.perf_counter()
        res = gik.solve(target, generator=generator)
        dt = time.perf_counter() - t0
        viol = int((~kin.within_limits(res.joints)).sum())
        total_s += dt
        solved += int(res.converged.sum())
        violations += viol
        entry = {"solve_rate": float(res.converged.float().mean()), "solves_per_s": poses / dt,
                 "limit_violations": viol}
        if baseline_poses > 0:
            t0 = time.perf_counter()
            conv = _pk_global(kin, target[:baseline_poses], generator)
            bdt = time.perf_counter() - t0
            base_s += bdt
            base_solved += int(conv.sum())
            base_n += baseline_poses
            entry["baseline_solve_rate"] = float(conv.float().mean())
        per_robot[kin.name] = entry
    out = {
        "global": {
            "poses_per_robot": poses,
            "solve_rate": solved / (poses * len(kins)),
            "solves_per_s": poses * len(kins) / total_s,
            "limit_violations": violations,
            "per_robot": per_robot,
        }
    }
    if base_n:
        out["baseline_global_pseudoinverse"] = {
            "poses": base_n, "restarts": 10, "iterations": 50,
            "solve_rate": base_solved / base_n, "solves_per_s": base_n / base_s,
        }
    return out


def run_ik_bench(
    batch: int = 1024,
    global_poses: int = 1000,
    baseline_global_poses: int = 200,
    dt: float = 0.05,
    repeats: int = 20,
    seed: int = 0,
    robots: tuple[str, ...] = BUILTIN_ROBOTS,
) -> dict:
    """Run the IK benchmark (see the module docstring) and return one JSON-ready dict."""
    from tscli.robots.registry import get_pack

    previous_threads = torch.get_num_threads()
    generator = torch.Generator().manual_seed(seed)
    kins = [Kinematics.from_pack(get_pack(r), dtype=torch.float32) for r in robots]
    try:
        out = _incremental(kins, batch, dt, repeats, generator)
        out.update(_global(kins, global_poses, baseline_global_poses, generator))
    finally:
        torch.set_num_threads(previous_threads)
    out["tolerance"] = {"position_m": POSITION_TOLERANCE, "angle_rad": ANGLE_TOLERANCE}
    out["torch"] = torch.__version__
    return out
