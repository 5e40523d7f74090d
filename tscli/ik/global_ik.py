"""Global IK: batched random restarts, joint limits enforced, for sampling and for users.

    gik = GlobalIK(kin)                       # a Kinematics (one robot)
    res = gik.solve(target)                   # target (B, 4, 4) tool poses in the base frame
    res = gik.solve(position=p, quat_xyzw=quat, q_seed=home)

Each round gives every still-unsolved target `seeds` starting configurations (uniform inside the
limits; in the first round, seed 0 is `q_seed` if given) and runs the LM iteration of
`tscli.ik.lm` on all of them in one batch. Every `check_every` iterations, targets with a converged
seed are done and all their seeds are dropped, so the batch shrinks as targets are solved. Joints
are clamped to their limits at every step and never wrapped into ±π: a revolute joint that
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
from tscli.kinematics.kinematics import Kinematics


def _global_lm() -> LMConfig:
    return LMConfig(max_position_step=0.25, max_angle_step=1.0, max_joint_step=0.8, compact_below=0.5)


@dataclass
class GlobalIKConfig:
    """Global IK settings.

    Attributes:
        seeds: random starts per unsolved target and round.
        rounds: restart rounds at most.
        iterations: LM iterations per round.
        check_every: iterations between drops of solved targets.
        lm: LM parameters (tolerances, weights, damping, step clamps).
        singular_threshold: manipulability under which `singular` is set.
    """

    seeds: int = 4
    rounds: int = 6
    iterations: int = 24
    check_every: int = 4
    lm: LMConfig = field(default_factory=_global_lm)
    singular_threshold: float = 1e-3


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
        R_all, p_all = target_t(target, position, quat_xyzw, dtype)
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

        best_q = pref.clone()
        best_E = torch.full((B,), math.inf, dtype=dtype)
        solved = torch.zeros(B, dtype=torch.bool)
        fkj = kin.fk_jacobian_t
        iterations = 0
        K = cfg.seeds
        for round_ in range(cfg.rounds):
            todo = (~solved).nonzero()[:, 0]
            if todo.numel() == 0:
                break
            tid = todo.repeat_interleave(K)  # (T·K,) target of every row
            u = torch.rand(n, tid.numel(), generator=generator, dtype=dtype)
            q0 = s_lo[:, None] + u * (s_hi - s_lo)[:, None]
            if round_ == 0 and ref is not None:
                q0[:, ::K] = ref[:, todo]
            rows = tid.numel()
            prob = LMProblem(R_all[..., tid], p_all[:, tid], lower.expand(n, rows).contiguous(),
                             upper.expand(n, rows).contiguous())
            state = init_state(fkj, q0, prob, cfg.lm)
            done_iters = 0
            while True:
                conv = state.converged
                hit = torch.zeros(B, dtype=torch.bool).index_put_((tid[conv],), torch.ones((), dtype=torch.bool))
                new = hit & ~solved
                if bool(new.any()):
                    self._take(state, tid, conv & new[tid], pref, best_q, force=True)
                    solved |= new
                better = state.E < best_E[tid]
                if bool(better.any()):
                    self._take_best(state, tid, ~solved[tid], best_q, best_E)
                keep = (~solved[tid]).nonzero()[:, 0]
                if keep.numel() == 0 or done_iters >= cfg.iterations:
                    break
                if keep.numel() < rows:
                    state, prob, tid = state.select(keep), prob.select(keep), tid[keep]
                    rows = tid.numel()
                step = min(cfg.check_every, cfg.iterations - done_iters)
                state = lm_solve(fkj, state, prob, cfg.lm, step, wrap=wrap)
                done_iters += step
            iterations += done_iters

        R, p, J = fkj(best_q)
        from tscli.kinematics.rotations import pose_error_t

        _, pe, ae = pose_error_t(R, p, R_all, p_all)
        conv = (pe <= cfg.lm.position_tolerance) & (ae <= cfg.lm.angle_tolerance)
        eps = 1e-6
        at_limit = ((best_q <= lower + eps) | (best_q >= upper - eps)).any(0)
        return IKResult(
            joints=best_q.T.contiguous(),
            pose=to_pose(R, p),
            position_error=pe,
            angle_error=ae,
            converged=conv,
            limited_by_joint_limit=~conv & at_limit,
            limited_by_velocity=torch.zeros(B, dtype=torch.bool),
            singular=manipulability_t(J) < cfg.singular_threshold,
            iterations=iterations,
        )

    @staticmethod
    def _take(state, tid, rows_mask, pref, best_q, force: bool) -> None:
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
