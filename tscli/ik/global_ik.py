"""Global IK: batched random restarts, joint limits enforced, for sampling and for users.

    gik = GlobalIK(kin)                       # a Kinematics (one robot)
    res = gik.solve(target)                   # target (B, 4, 4) tool poses in the base frame
    res = gik.solve(position=p, quat_xyzw=quat, q_seed=home)

Every target gets `seeds` starting configurations (uniform inside the limits; seed 0 is `q_seed`
if given), and the LM iteration of `tscli.ik.lm` runs on all of them in one batch. Every
`check_every` iterations, targets with a converged seed are done and all their seeds are dropped
(the batch shrinks as targets are solved), seeds stuck in a local minimum (LM trust factor at
`restart_mu`) or unconverged after `seed_iterations` restart from fresh random configurations,
and once fewer than `min_rows` seeds are left the hard targets get extra seeds (the per-iteration
cost is per-op overhead at that size, so they are nearly free). Joints are clamped to their
limits at every step and never wrapped into ±π: a revolute joint that
leaves its range is only shifted by ±2π when the shifted value is inside the range (same pose),
which matters for ranges over 2π such as ±360°. Among the converged seeds of a target, the one
closest to `q_seed` (or to the middle of the limits) is returned; for unsolved targets, the seed
with the smallest weighted error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from tscli.ik.incremental import manipulability_t
from tscli.ik.lm import LMConfig, LMProblem, init_state, lm_solve
from tscli.ik.result import IKResult
from tscli.ik.targets import target_t
from tscli.kinematics.fused import to_pose
from tscli.kinematics.rotations import pose_error_t
from tscli.kinematics.kinematics import Kinematics


def _global_lm() -> LMConfig:
    return LMConfig(max_position_step=0.25, max_angle_step=1.0, max_joint_step=0.8, compact_below=0.5)


@dataclass
class GlobalIKConfig:
    """Global IK settings.

    Attributes:
        seeds: seeds per target running at the same time, at first.
        min_rows: once fewer seeds than this are left, unsolved targets get more seeds (up to
            `max_seeds` each) to fill the batch up to it (small batches cost the same per
            iteration: the time is per-op overhead there).
        iterations: LM iterations at most, in total.
        check_every: iterations between harvests (drop solved targets, restart stuck seeds).
        restart_mu: a seed whose LM trust factor reached this is stuck in a local minimum …
        seed_iterations: … as is a seed unconverged after this many iterations: both restart
            from a fresh random configuration.
        lm: LM parameters (tolerances, weights, damping, step clamps).
        singular_threshold: manipulability under which `singular` is set.
    """

    seeds: int = 4
    min_rows: int = 512
    max_seeds: int = 64
    iterations: int = 120
    check_every: int = 4
    restart_mu: float = 1e4
    seed_iterations: int = 32
    lm: LMConfig = field(default_factory=_global_lm)
    singular_threshold: float = 1e-4


class GlobalIK:
    """Random-restart batched IK for one robot (see the module docstring).

    Attributes:
        kin: the `Kinematics`.
        config: `GlobalIKConfig`.
    """

    def __init__(self, kin: Kinematics, config: GlobalIKConfig | None = None):
        self.kin = kin
        self.config = config or GlobalIKConfig()

    def solve(
        self,
        target: torch.Tensor | None = None,
        *,
        position: torch.Tensor | None = None,
        quat_xyzw: torch.Tensor | None = None,
        q_seed: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> IKResult:
        """Solve B targets.

        Args:
            target: (B, 4, 4) tool poses in the base frame, or position (B, 3) + quat_xyzw (B, 4).
            q_seed: None, (n,) or (B, n): first seed of every target, and the preferred solution.
            generator: random generator for the seeds (reproducible runs).

        Returns:
            `IKResult`; `limited_by_velocity` is always False.
        """
        cfg, kin = self.config, self.kin
        dtype, n = kin.dtype, kin.dof
        C_all, p_all = target_t(target, position, quat_xyzw, dtype)
        B = p_all.shape[1]
        lower, upper = kin.lower[:, None], kin.upper[:, None]
        s_lo, s_hi = kin.sampling_bounds()
        ref = None
        if q_seed is not None:
            ref = torch.as_tensor(q_seed, dtype=dtype)
            ref = (ref[None].expand(B, n) if ref.dim() == 1 else ref).T.contiguous()  # (n, B)
            ref = torch.minimum(torch.maximum(ref, lower), upper)
        pref = ref if ref is not None else ((s_lo + s_hi) / 2)[:, None].expand(n, B)
        wrap = kin.revolute[:, None]
        fkj = kin.fk_jacobian_t

        def random_q(rows: int) -> torch.Tensor:
            u = torch.rand(n, rows, generator=generator, dtype=dtype)
            return s_lo[:, None] + u * (s_hi - s_lo)[:, None]

        def problem(tid: torch.Tensor) -> LMProblem:
            rows = tid.numel()
            return LMProblem(C_all[..., tid], p_all[:, tid], lower.expand(n, rows).contiguous(),
                             upper.expand(n, rows).contiguous())

        K = cfg.seeds
        tid = torch.arange(B).repeat_interleave(K)  # target of every row
        q0 = random_q(tid.numel())
        if ref is not None:
            q0[:, ::K] = ref
        prob = problem(tid)
        state = init_state(fkj, q0, prob, cfg.lm)
        age = torch.zeros(tid.numel(), dtype=torch.long)
        best_q = pref.clone()
        best_E = torch.full((B,), math.inf, dtype=dtype)
        solved = torch.zeros(B, dtype=torch.bool)
        done = 0
        while True:
            conv = state.converged
            if bool(conv.any()):
                new = torch.zeros(B, dtype=torch.bool).index_fill_(0, tid[conv], True) & ~solved
                self._take(state, tid, conv & new[tid], pref, best_q)
                solved |= new
            open_rows = ~solved[tid]
            self._take_best(state, tid, open_rows, best_q, best_E)
            keep = open_rows.nonzero()[:, 0]
            if keep.numel() == 0 or done >= cfg.iterations:
                break
            if keep.numel() < tid.numel():
                state, prob, tid, age = state.select(keep), prob.select(keep), tid[keep], age[keep]
            open_targets = (~solved).nonzero()[:, 0]
            room = min(cfg.min_rows, open_targets.numel() * cfg.max_seeds) - tid.numel()
            if room > 0:
                extra = open_targets.repeat((room + open_targets.numel() - 1) // open_targets.numel())[:room]
                extra_prob = problem(extra)
                fresh = init_state(fkj, random_q(extra.numel()), extra_prob, cfg.lm)
                state, prob = state.cat(fresh), prob.cat(extra_prob)
                tid = torch.cat([tid, extra])
                age = torch.cat([age, torch.zeros_like(extra)])
            stuck = ((state.mu >= cfg.restart_mu) | (age >= cfg.seed_iterations)) & ~state.converged
            if bool(stuck.any()):
                rows = stuck.nonzero()[:, 0]
                fresh = init_state(fkj, random_q(rows.numel()), prob.select(rows), cfg.lm)
                fresh.iterations = state.iterations
                state.put(rows, fresh)
                age[rows] = 0
            step = min(cfg.check_every, cfg.iterations - done)
            state = lm_solve(fkj, state, prob, cfg.lm, step, wrap=wrap)
            age += step
            done += step

        C, p, J = fkj(best_q)
        _, pe, ae = pose_error_t(C, p, C_all, p_all)
        conv = (pe <= cfg.lm.position_tolerance) & (ae <= cfg.lm.angle_tolerance)
        eps = 1e-6
        at_limit = ((best_q <= lower + eps) | (best_q >= upper - eps)).any(0)
        return IKResult(
            joints=best_q.T.contiguous(),
            pose=to_pose(C, p),
            position_error=pe,
            angle_error=ae,
            converged=conv,
            limited_by_joint_limit=~conv & at_limit,
            limited_by_velocity=torch.zeros(B, dtype=torch.bool),
            singular=manipulability_t(J) < cfg.singular_threshold,
            iterations=done,
        )

    @staticmethod
    def _take(state, tid, rows_mask, pref, best_q) -> None:
        """For targets with rows in rows_mask, copy the row closest to pref into best_q."""
        rows = rows_mask.nonzero()[:, 0]
        t = tid[rows]
        dist = ((state.q[:, rows] - pref[:, t]) ** 2).sum(0)
        best = torch.full((pref.shape[1],), math.inf, dtype=dist.dtype).scatter_reduce(0, t, dist, "amin")
        pick = rows[dist <= best[t]]
        best_q[:, tid[pick]] = state.q[:, pick]

    @staticmethod
    def _take_best(state, tid, rows_mask, best_q, best_E) -> None:
        """For unsolved targets, keep the row with the smallest weighted error seen so far."""
        rows = rows_mask.nonzero()[:, 0]
        t = tid[rows]
        E = state.E[rows]
        cand = best_E.clone().scatter_reduce(0, t, E, "amin")
        pick = rows[(E <= cand[t]) & (E < best_E[t])]
        best_q[:, tid[pick]] = state.q[:, pick]
        best_E.copy_(cand)
