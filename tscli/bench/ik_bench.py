"""`taskspace bench ik`: incremental and global IK against pytorch-kinematics' PseudoInverseIK and TRAC-IK.

Incremental: a batch of `batch` problems mixed over the built-in robots (element b runs robot
b mod 3), q uniform inside the limits, targets FK(q + dq) with q + dq inside the limits and a
tool step of at most 3 cm / 5° (`reachable_steps`), velocity box of control period `dt`.
`IncrementalIK` on the `MultiRobotKinematics` batch against a seeded `PseudoInverseIK` per robot
(same start q, same targets, same tolerance 1e-4 m / 1e-3 rad, 10 iterations, early stop,
the same joint limits), both float32. The time per batch is the median over repeats, wall clock
(`ms_per_batch`) and process CPU time (`cpu_ms_per_batch`, less sensitive to other processes
on a shared machine); `speedup_vs_pseudoinverse` is the wall-clock ratio.

Global: `global_poses` random reachable poses per robot (FK of uniform in-limit q), float64
as `taskspace ik` runs, one torch thread. `GlobalIK` with random restarts, its first seed and
preferred solution the zero configuration ("solve from zeros"); solve rate, solves/s, joint-limit
violations. Baselines on the same poses:
- `PseudoInverseIK` with 10 random restarts and 50 iterations on the first
  `baseline_global_poses` of them;
- TRAC-IK (`pytracik`, optional: `pip install 'taskspace[bench]'`) on all of them, single thread,
  from zeros, `TRACIK_TIMEOUT_S` (5 ms, wall clock) and `TRACIK_EPS` (1e-5, on every component of
  KDL's twist error: stricter than our 1e-4 m / 1e-3 rad), solve type Speed, the chain
  base_link → tool_link of the pack's URDF with the pack's joint limits. Its FK is checked against
  ours first (`TracIK` raises when they differ). A pose counts as solved, for both solvers, only
  when our float64 FK of the returned joints is within 1e-4 m / 1e-3 rad of the target and the
  joints are inside the pack's limits (`LIMIT_TOLERANCE`). TRAC-IK is timed call by call
  (median, p99); ours solves all poses of a robot in one batch, so its per-pose time is not
  observable and `ms_per_solve` is batch time / poses. TRAC-IK's pose counts as solved when it
  returned success (return code ≥ 0) and our check confirms it; joints it returns with a failure
  code are counted apart (`failed_but_within_our_tolerance`: they miss its eps, not ours).
  `speedup_vs_tracik`: our solves/s over TRAC-IK's, solves/s being poses attempted / total
  wall time for both (`cpu_speedup_vs_tracik`: the same in process CPU time).
- The hard subset (`hard_subset`): the uniform samples with a joint near a limit, near a wrist
  singularity or near a shoulder singularity; both solvers' solve rates on it (from the run
  above), TRAC-IK's times on it, and ours solving only those poses as one batch.

Threads: the incremental timing is repeated with 1 and 2 torch threads; the run uses the
faster (`threads` in the result). On the 2-core development machine 1 thread won for these
small batched ops (the extra thread's sync costs more than it parallelises). The global part
always runs at 1 thread, like TRAC-IK.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from typing import Callable, Iterator

import numpy as np
import torch

from tscli.bench.timing import median_seconds
from tscli.errors import TaskspaceError
from tscli.ik.global_ik import GlobalIK
from tscli.ik.incremental import IncrementalIK
from tscli.ik.targets import reachable_steps
from tscli.kinematics.kinematics import Kinematics
from tscli.kinematics.multi import MultiRobotKinematics
from tscli.kinematics.rotations import matrix_to_quat, pose_error

BUILTIN_ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")
POSITION_TOLERANCE = 1e-4
ANGLE_TOLERANCE = 1e-3
LIMIT_TOLERANCE = 1e-6
"""rad (m): how far outside the pack's limits returned joints may be and still count (rounding)."""

TRACIK_TIMEOUT_S = 0.005
TRACIK_EPS = 1e-5
TRACIK_SOLVE_TYPE = "Speed"
TRACIK_FK_TOLERANCE = 1e-9
"""m and rad: TRAC-IK's FK and ours must agree to this on sample configurations (same frames)."""

HARD_LIMIT_MARGIN_RAD = math.radians(5.0)
HARD_WRIST_SIN = math.sin(math.radians(5.0))
HARD_SHOULDER_RADIUS_M = 0.05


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


def hard_subset(kin: Kinematics, q: torch.Tensor) -> dict[str, torch.Tensor]:
    """Which of the configurations q (B, n) are hard cases, by criterion: (B,) bool tensors.

    - `near_limit`: some joint within `HARD_LIMIT_MARGIN_RAD` (5°) of its lower or upper limit.
      Joints whose range is at least 2π + 2 · 5° are skipped: a configuration near such a limit
      reaches the same pose at q ∓ 2π, inside the range and more than 5° from both limits.
    - `wrist`: |z4 × z6| < `HARD_WRIST_SIN` (sin 5°), z4 and z6 the axes of the fourth and sixth
      joints in the base frame: within 5° of parallel, the wrist singularity. This is |sin θ5| on
      the built-in arms, spherical wrist (LR Mate) or offset (CRX, GoFa).
    - `shoulder`: the wrist point (the point of the fifth joint's axis closest to the fourth's,
      their intersection on the built-in arms) within `HARD_SHOULDER_RADIUS_M` (5 cm) of the first
      joint's axis: the shoulder singularity of a spherical wrist; on the offset wrists of the CRX
      and GoFa, the same geometric condition on their J4/J5 intersection.
    - `hard`: any of the three.

    `wrist` and `shoulder` need a chain of 6 revolute joints; they are all False for other chains.
    Axes come from the Jacobian at the tool origin: angular column i is joint i's axis z_i, and
    p + z_i × (linear column i) a point on it.
    """
    q = torch.as_tensor(q, dtype=kin.dtype)
    B = q.shape[0]
    span = kin.upper - kin.lower
    binding = span < 2 * math.pi + 2 * HARD_LIMIT_MARGIN_RAD
    near = ((q - kin.lower < HARD_LIMIT_MARGIN_RAD) | (kin.upper - q < HARD_LIMIT_MARGIN_RAD)) & binding
    out = {"near_limit": near.any(dim=1)}
    if kin.dof == 6 and bool(kin.revolute.all()):
        T, J = kin.fk_and_jacobian(q)
        z = J[:, 3:, :].transpose(1, 2)  # (B, 6, 3) joint axes
        o = T[:, None, :3, 3] + torch.linalg.cross(z, J[:, :3, :].transpose(1, 2))  # a point on each axis
        out["wrist"] = torch.linalg.cross(z[:, 3], z[:, 5]).norm(dim=-1) < HARD_WRIST_SIN
        z4, z5 = z[:, 3], z[:, 4]
        w = o[:, 4] - o[:, 3]
        b = (z5 * z4).sum(-1)
        denom = (1 - b * b).clamp_min(1e-12)  # unit axes; parallel J4/J5 would leave the point at o5
        s = (b * (z4 * w).sum(-1) - (z5 * w).sum(-1)) / denom
        wrist_point = o[:, 4] + s[:, None] * z5
        rel = wrist_point - o[:, 0]
        radial = rel - (rel * z[:, 0]).sum(-1, keepdim=True) * z[:, 0]
        out["shoulder"] = radial.norm(dim=-1) < HARD_SHOULDER_RADIUS_M
    else:
        out["wrist"] = torch.zeros(B, dtype=torch.bool)
        out["shoulder"] = torch.zeros(B, dtype=torch.bool)
    out["hard"] = out["near_limit"] | out["wrist"] | out["shoulder"]
    return out


def confirmed_solved(kin: Kinematics, joints: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B,) bool: our FK of joints (B, n) is within 1e-4 m / 1e-3 rad of target (B, 4, 4) and the
    joints are inside the limits (± `LIMIT_TOLERANCE`). The one test of "solved" for every solver."""
    joints = torch.as_tensor(joints, dtype=kin.dtype)
    _, pe, ae = pose_error(kin.fk(joints), target.to(kin.dtype))
    return (pe <= POSITION_TOLERANCE) & (ae <= ANGLE_TOLERANCE) & kin.within_limits(joints, LIMIT_TOLERANCE)


@contextlib.contextmanager
def _stdout_fd_silenced() -> Iterator[None]:
    """File descriptor 1 goes to /dev/null inside the block (KDL's URDF reader writes notes there,
    e.g. on an inertia in the root link, which would corrupt `--json` output)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


class TracIK:
    """TRAC-IK (`pytracik`) on the chain kin.base_link → kin.tip_link of kin's URDF, with kin's limits.

    Raises ImportError when pytracik is not installed, and TaskspaceError when TRAC-IK's chain has
    another joint count, or its FK differs from kin's by more than `TRACIK_FK_TOLERANCE` on 16
    random configurations (other frames: tool link against flange, another base).

    Attributes:
        kin: the float64 `Kinematics` it is checked against.
        q_init: (n,) the zero configuration clamped into the limits: every solve starts there.
        timeout_s, eps, solve_type: TRAC-IK's settings.
    """

    def __init__(self, kin: Kinematics, timeout_s: float = TRACIK_TIMEOUT_S, eps: float = TRACIK_EPS,
                 solve_type: str = TRACIK_SOLVE_TYPE):
        import pytracik

        self._lib = pytracik
        self.kin = kin.to(torch.float64) if kin.dtype != torch.float64 else kin
        self.timeout_s, self.eps, self.solve_type = timeout_s, eps, solve_type
        with _stdout_fd_silenced():
            self.solver = pytracik.TRAC_IK(kin.base_link, kin.tip_link, kin.urdf.read_text(), timeout_s, eps,
                                           getattr(pytracik.SolveType, solve_type))
        n = pytracik.get_num_joints(self.solver)
        if n != kin.dof:
            raise TaskspaceError(f"TRAC-IK reads {n} joints on {kin.urdf.name} {kin.base_link} → {kin.tip_link}, "
                                 f"we read {kin.dof}")
        pytracik.set_joint_limits(self.solver, self.kin.lower.tolist(), self.kin.upper.tolist())
        self.q_init = self.kin.clamp(torch.zeros(1, n, dtype=torch.float64))[0].numpy()
        q = self.kin.random_q(16, torch.Generator().manual_seed(0))
        _, pe, ae = pose_error(self.fk(q), self.kin.fk(q))
        if float(pe.max()) > TRACIK_FK_TOLERANCE or float(ae.max()) > TRACIK_FK_TOLERANCE:
            raise TaskspaceError(f"TRAC-IK's FK of {kin.base_link} → {kin.tip_link} ({kin.name}) differs from ours by "
                                 f"{float(pe.max()):.3g} m / {float(ae.max()):.3g} rad: not the same frames")

    def fk(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) joints → (B, 4, 4) float64 tip poses computed by TRAC-IK (KDL)."""
        q = torch.as_tensor(q, dtype=torch.float64)
        return torch.stack([torch.from_numpy(self._lib.fk(self.solver, row.numpy())) for row in q])

    def solve(self, target: torch.Tensor) -> dict[str, torch.Tensor]:
        """Solve each of target (B, 4, 4), one call at a time from `q_init`.

        Returns (B,) tensors `reported` (TRAC-IK's return code ≥ 0), `wall_s` and `cpu_s` (each call,
        wall clock and process CPU time) and (B, n) `joints` (what TRAC-IK returned, also on failure).
        """
        target = target.to(torch.float64)
        quat = matrix_to_quat(target[:, :3, :3]).tolist()
        pos = target[:, :3, 3].tolist()
        ik, solver, q_init = self._lib.ik, self.solver, self.q_init
        B = len(pos)
        codes, wall, cpu, joints = [0.0] * B, [0.0] * B, [0.0] * B, []
        for b in range(B):
            (x, y, z), (qx, qy, qz, qw) = pos[b], quat[b]
            c0, w0 = time.process_time(), time.perf_counter()
            r = ik(solver, q_init, x, y, z, qx, qy, qz, qw)
            wall[b], cpu[b] = time.perf_counter() - w0, time.process_time() - c0
            codes[b] = float(r[0])
            joints.append(r[1:])
        return {"reported": torch.tensor(codes) >= 0, "wall_s": torch.tensor(wall, dtype=torch.float64),
                "cpu_s": torch.tensor(cpu, dtype=torch.float64),
                "joints": torch.tensor(np.stack(joints), dtype=torch.float64)}


def _tracik_or_reason(kin: Kinematics) -> tuple[TracIK | None, str]:
    """A `TracIK` for kin, or None and why not (pytracik not importable)."""
    try:
        return TracIK(kin), ""
    except ImportError as exc:
        return None, f"pytracik is not importable ({exc}); install it with pip install 'taskspace[bench]'"


def _ms_stats(seconds: torch.Tensor) -> dict:
    """Median and p99 milliseconds of per-call times (None for no calls)."""
    if seconds.numel() == 0:
        return {"median_ms": None, "p99_ms": None}
    ms = seconds * 1e3
    return {"median_ms": float(ms.median()), "p99_ms": float(torch.quantile(ms, 0.99))}


def _rate(n: int, seconds: float) -> float | None:
    """n / seconds, None when there is nothing to divide (no poses, or no measurable time)."""
    return n / seconds if n and seconds > 0 else None


def _ratio(a: float | None, b: float | None) -> float | None:
    """a / b, None when either is missing."""
    return a / b if a is not None and b else None


def _solve_ours(kin: Kinematics, target: torch.Tensor, generator: torch.Generator):
    """GlobalIK from zeros on target, with its wall and process CPU seconds."""
    zero = kin.clamp(torch.zeros(1, kin.dof, dtype=kin.dtype))[0]
    c0, w0 = time.process_time(), time.perf_counter()
    res = GlobalIK(kin).solve(target, q_seed=zero, generator=generator)
    return res, time.perf_counter() - w0, time.process_time() - c0


def _global(kins, poses: int, baseline_poses: int, generator: torch.Generator) -> dict:
    per_robot, total_s, total_cpu, solved, violations = {}, 0.0, 0.0, 0, 0
    base_solved, base_n, base_s = 0, 0, 0.0
    tracik_robot, tracik_s, tracik_cpu, tracik_solved, reason = {}, 0.0, 0.0, 0, ""
    for kin in kins:
        q = kin.random_q(poses, generator)
        target = kin.fk(q)
        hard = hard_subset(kin, q)
        h = hard["hard"]
        nh = int(h.sum())
        _solve_ours(kin, target[:8], generator)  # warm-up
        res, dt, cpu = _solve_ours(kin, target, generator)
        ok = confirmed_solved(kin, res.joints, target)
        viol = int((~kin.within_limits(res.joints)).sum())
        total_s += dt
        total_cpu += cpu
        solved += int(ok.sum())
        violations += viol
        hard_entry = {"poses": nh, "solve_rate": float(ok[h].float().mean()) if nh else None}
        if nh:
            _, hdt, _ = _solve_ours(kin, target[h], generator)
            hard_entry.update(solves_per_s_alone=nh / hdt, ms_per_solve_alone=hdt / nh * 1e3)
        entry = {"solve_rate": float(ok.float().mean()), "reported_solve_rate": float(res.converged.float().mean()),
                 "solves_per_s": poses / dt, "cpu_solves_per_s": _rate(poses, cpu), "ms_per_solve": dt / poses * 1e3,
                 "limit_violations": viol, "hard": hard_entry,
                 "hard_subset_counts": {k: int(v.sum()) for k, v in hard.items()}}
        if baseline_poses > 0:
            t0 = time.perf_counter()
            conv = _pk_global(kin, target[:baseline_poses], generator)
            bdt = time.perf_counter() - t0
            base_s += bdt
            base_solved += int(conv.sum())
            base_n += baseline_poses
            entry["baseline_solve_rate"] = float(conv.float().mean())
        per_robot[kin.name] = entry

        if reason:
            continue
        trac, reason = _tracik_or_reason(kin)
        if trac is None:
            continue
        trac.solve(target[:8])  # warm-up
        t = trac.solve(target)
        t_within = confirmed_solved(kin, t["joints"], target)
        t_ok = t["reported"] & t_within  # a solution TRAC-IK returned, confirmed by our FK and limits
        t_s = float(t["wall_s"].sum())
        tracik_s += t_s
        tracik_cpu += float(t["cpu_s"].sum())
        tracik_solved += int(t_ok.sum())
        t_hard = {"poses": nh, "solve_rate": float(t_ok[h].float().mean()) if nh else None,
                  "solves_per_s": _rate(nh, float(t["wall_s"][h].sum())), **_ms_stats(t["wall_s"][h])}
        tracik_robot[kin.name] = {
            "solve_rate": float(t_ok.float().mean()), "reported_solve_rate": float(t["reported"].float().mean()),
            "reported_but_not_confirmed": int((t["reported"] & ~t_within).sum()),
            "failed_but_within_our_tolerance": int((~t["reported"] & t_within).sum()),
            "solves_per_s": poses / t_s, "cpu_solves_per_s": _rate(poses, float(t["cpu_s"].sum())),
            **_ms_stats(t["wall_s"]), "hard": t_hard,
            "speedup_vs_tracik": _ratio(entry["solves_per_s"], poses / t_s),
            "cpu_speedup_vs_tracik": _ratio(entry["cpu_solves_per_s"], _rate(poses, float(t["cpu_s"].sum()))),
            "hard_speedup_vs_tracik": _ratio(hard_entry.get("solves_per_s_alone"), t_hard["solves_per_s"]),
        }
    out = {
        "global": {
            "poses_per_robot": poses,
            "solve_rate": solved / (poses * len(kins)),
            "solves_per_s": poses * len(kins) / total_s,
            "limit_violations": violations,
            "threads": 1,
            "dtype": "float64",
            "seed": "zeros",
            "per_robot": per_robot,
        }
    }
    if base_n:
        out["baseline_global_pseudoinverse"] = {
            "poses": base_n, "restarts": 10, "iterations": 50,
            "solve_rate": base_solved / base_n, "solves_per_s": base_n / base_s,
        }
    if reason:
        out["tracik"] = {"available": False, "reason": reason}
    else:
        from importlib.metadata import version

        out["tracik"] = {
            "available": True, "version": version("pytracik"), "timeout_s": TRACIK_TIMEOUT_S, "eps": TRACIK_EPS,
            "solve_type": TRACIK_SOLVE_TYPE, "seed": "zeros", "threads": 1,
            "solve_rate": tracik_solved / (poses * len(kins)), "solves_per_s": poses * len(kins) / tracik_s,
            "per_robot": tracik_robot,
        }
        out["speedup_vs_tracik"] = out["global"]["solves_per_s"] / out["tracik"]["solves_per_s"]
        out["cpu_speedup_vs_tracik"] = _ratio(_rate(poses * len(kins), total_cpu), _rate(poses * len(kins), tracik_cpu))
    out["hard_subset"] = {"joint_limit_margin_deg": math.degrees(HARD_LIMIT_MARGIN_RAD),
                          "wrist_sin_below": HARD_WRIST_SIN,
                          "wrist_axes_within_deg": math.degrees(math.asin(HARD_WRIST_SIN)), "shoulder_radius_m": HARD_SHOULDER_RADIUS_M}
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
        torch.set_num_threads(1)
        out.update(_global([k.to(torch.float64) for k in kins], global_poses, baseline_global_poses, generator))
    finally:
        torch.set_num_threads(previous_threads)
    out["tolerance"] = {"position_m": POSITION_TOLERANCE, "angle_rad": ANGLE_TOLERANCE, "limits_rad": LIMIT_TOLERANCE}
    out["load_average_1min"] = os.getloadavg()[0]
    out["torch"] = torch.__version__
    return out
