"""The Levenberg–Marquardt core shared by incremental and global IK (batch-last tensors).

One iteration, per batch element, with the tool error e = [Δp; log(R* Rᵀ)] (6,) and Jacobian J:

1. Step clamp: Δp is shortened to at most `max_position_step` metres and the rotation vector to
   `max_angle_step` rad, so a large target (0.3 m, 80°) is approached in bounded, well-linearised
   steps.
2. Weighted damped least squares: (Jᵀ W J + λ I) dq = Jᵀ W e, W = diag(w_p I3, w_r I3),
   with error-based damping λ = μ · (λ_min + E), E = ½ eᵀ W e (Sugihara's LM damping: large far
   away, vanishing near the solution) and μ the LM trust factor (× `mu_up` after a rejected
   step, ÷ `mu_down` after an accepted one, never below 1).
3. Active set: a joint sitting on a bound whose gradient (Jᵀ W e) points outwards is removed
   from the solve (its row/column replaced by identity) so the other joints compensate.
4. The step is scaled so that no joint moves more than `max_joint_step`, then q is clamped
   to the bounds [lo, hi] (position limits ∩ velocity box for incremental IK).
5. Accept/reject: the new pose is evaluated; if the weighted error did not decrease the
   element keeps its previous q (and J, e) and μ grows. Converged elements are frozen.

The 6x6 (n x n) systems are solved by a batch-last Gauss–Jordan elimination without pivoting
(`solve_spd_t`): the damped matrices are symmetric positive definite, and element-wise ops over
(n, n + 1, B) are 2-3x faster here than `torch.linalg.solve` on (B, n, n).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

from tscli.kinematics.rotations import pose_error_t

FkJacobian = Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor]]
"""q_t (n, B) → tool R (3, 3, B), p (3, B), Jacobian (n, 6, B)."""


@dataclass
class LMConfig:
    """Parameters of the LM iteration (see the module docstring).

    Attributes:
        position_tolerance: metres; converged when the position error is at most this …
        angle_tolerance: … and the rotation error at most this (rad).
        position_weight, orientation_weight: w_p, w_r of the weighted least squares.
        damping_min: λ_min, the damping floor.
        max_position_step: metres of position error used per iteration (step clamp).
        max_angle_step: rad of rotation error used per iteration.
        max_joint_step: largest joint change per iteration (rad or m).
        mu_up, mu_down: LM trust-factor update after a rejected / accepted step.
        bound_eps: distance from a bound under which a joint counts as sitting on it.
    """

    position_tolerance: float = 1e-4
    angle_tolerance: float = 1e-3
    position_weight: float = 1.0
    orientation_weight: float = 0.5
    damping_min: float = 1e-6
    max_position_step: float = 0.1
    max_angle_step: float = 0.5
    max_joint_step: float = 0.6
    mu_up: float = 8.0
    mu_down: float = 4.0
    bound_eps: float = 1e-7


def det_spd_t(A: torch.Tensor) -> torch.Tensor:
    """Determinants of a batch of SPD matrices, batch-last: A (n, n, B) → (B,) (product of pivots)."""
    n = A.shape[0]
    det = torch.ones_like(A[0, 0])
    M = A
    for k in range(n):
        pivot = M[k, k]
        det = det * pivot
        M = M - M[:, k : k + 1] * (M[k] / pivot)[None]
    return det


def solve_spd_t(A: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Solve A x = b for a batch of SPD matrices, batch-last: A (n, n, B), b (n, B) → x (n, B)."""
    n = A.shape[0]
    M = torch.cat([A, b[:, None, :]], dim=1)  # (n, n + 1, B)
    for k in range(n):
        row = M[k] / M[k, k]
        M = M - M[:, k : k + 1] * row[None]
        M[k] = row
    return M[:, n]


@dataclass
class LMState:
    """Per-element state of the iteration, batch-last.

    Attributes:
        q: (n, B) joints of the accepted iterate.
        R, p: (3, 3, B), (3, B) its tool pose.
        J: (n, 6, B) its Jacobian.
        e: (6, B) its pose error; pos_err, ang_err: (B,) norms of its parts.
        E: (B,) ½ eᵀ W e.
        mu: (B,) LM trust factor.
        converged: (B,) bool.
        blocked_lo, blocked_hi: (n, B) bool, joint held by its lower / upper bound in the last step.
        iterations: iterations run.
    """

    q: torch.Tensor
    R: torch.Tensor
    p: torch.Tensor
    J: torch.Tensor
    e: torch.Tensor
    pos_err: torch.Tensor
    ang_err: torch.Tensor
    E: torch.Tensor
    mu: torch.Tensor
    converged: torch.Tensor
    blocked_lo: torch.Tensor
    blocked_hi: torch.Tensor
    iterations: int = 0

    def select(self, index: torch.Tensor) -> "LMState":
        """The state of the batch elements `index` (long (K,)), batch-last indexing."""
        out = LMState(**{k: (v[..., index] if isinstance(v, torch.Tensor) else v) for k, v in vars(self).items()})
        return out


def _weights(cfg: LMConfig, dtype: torch.dtype) -> torch.Tensor:
    wp, wr = cfg.position_weight, cfg.orientation_weight
    return torch.tensor([wp, wp, wp, wr, wr, wr], dtype=dtype)[:, None]  # (6, 1)


def evaluate(
    fkj: FkJacobian, q: torch.Tensor, R_target: torch.Tensor, p_target: torch.Tensor, cfg: LMConfig
) -> tuple[torch.Tensor, ...]:
    """FK, Jacobian and error at q (n, B): R, p, J, e (6, B), pos_err, ang_err, E (B,), converged."""
    R, p, J = fkj(q)
    e, pos_err, ang_err = pose_error_t(R, p, R_target, p_target)
    w = _weights(cfg, q.dtype)
    E = 0.5 * (w * e * e).sum(0)
    converged = (pos_err <= cfg.position_tolerance) & (ang_err <= cfg.angle_tolerance)
    return R, p, J, e, pos_err, ang_err, E, converged


def init_state(fkj: FkJacobian, q: torch.Tensor, R_target: torch.Tensor, p_target: torch.Tensor, cfg: LMConfig) -> LMState:
    """Evaluate the starting joints q (n, B) and build the iteration state."""
    R, p, J, e, pe, ae, E, conv = evaluate(fkj, q, R_target, p_target, cfg)
    blocked = torch.zeros_like(q, dtype=torch.bool)
    return LMState(q, R, p, J, e, pe, ae, E, torch.ones_like(E), conv, blocked, blocked.clone())


def lm_step(
    s: LMState,
    lo: torch.Tensor,
    hi: torch.Tensor,
    cfg: LMConfig,
    joint_mask: torch.Tensor | None = None,
    wrap: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Candidate joints from the state: (n, B) q_new plus (n, B) bool clamped-at-lo / clamped-at-hi.

    wrap: None, or (n, 1) bool of revolute joints that may be shifted by ±2π when the step leaves
    their limits and the shifted value lies inside them (same pose; global IK only).
    """
    e = s.e
    dp, dw = e[:3], e[3:]
    pn, wn = dp.norm(dim=0), dw.norm(dim=0)
    dp = dp * (cfg.max_position_step / pn.clamp_min(cfg.max_position_step))
    dw = dw * (cfg.max_angle_step / wn.clamp_min(cfg.max_angle_step))
    e = torch.cat([dp, dw])
    w = _weights(cfg, e.dtype)
    Jw = s.J * w[None]  # (n, 6, B)
    g = (Jw * e[None]).sum(1)  # (n, B) = Jᵀ W e
    q = s.q
    at_lo = (q <= lo + cfg.bound_eps) & (g < 0)
    at_hi = (q >= hi - cfg.bound_eps) & (g > 0)
    free = ~(at_lo | at_hi)
    if joint_mask is not None:
        free = free & joint_mask
    A = (Jw[:, None] * s.J[None]).sum(2)  # (n, n, B) = Jᵀ W J
    n = q.shape[0]
    ff = (free[:, None] & free[None]).to(A.dtype)
    lam = s.mu * (cfg.damping_min + 0.5 * (w * e * e).sum(0))
    eye = torch.eye(n, dtype=A.dtype)[:, :, None]
    A = A * ff + eye * (lam + (~free).to(A.dtype))[None]
    dq = solve_spd_t(A, g * free)
    biggest = dq.abs().amax(0)
    dq = dq * (cfg.max_joint_step / biggest.clamp_min(cfg.max_joint_step))
    dq = dq * (~s.converged).to(dq.dtype)
    raw = q + dq
    if wrap is not None:
        two_pi = 2 * math.pi
        down = wrap & (raw > hi) & (raw - two_pi >= lo)
        up = wrap & (raw < lo) & (raw + two_pi <= hi)
        raw = raw - two_pi * down.to(raw.dtype) + two_pi * up.to(raw.dtype)
    q_new = torch.minimum(torch.maximum(raw, lo), hi)
    return q_new, (raw < lo) | at_lo, (raw > hi) | at_hi


def lm_iterate(
    fkj: FkJacobian,
    s: LMState,
    R_target: torch.Tensor,
    p_target: torch.Tensor,
    lo: torch.Tensor,
    hi: torch.Tensor,
    cfg: LMConfig,
    iterations: int,
    joint_mask: torch.Tensor | None = None,
    stop_when_all_converged: bool = True,
    wrap: torch.Tensor | None = None,
) -> LMState:
    """Run up to `iterations` LM iterations on the state in place (see module docstring).

    Args:
        fkj: FK + Jacobian callable, batch-last.
        s: state from `init_state` (modified and returned).
        R_target, p_target: (3, 3, B), (3, B) target tool poses.
        lo, hi: (n, B) joint bounds.
        joint_mask: None or (n, B) bool, False for padded joints (never moved).
        wrap: see `lm_step` (global IK only).
    """
    for _ in range(iterations):
        if stop_when_all_converged and bool(s.converged.all()):
            break
        q_new, clo, chi = lm_step(s, lo, hi, cfg, joint_mask, wrap)
        R, p, J, e, pe, ae, E, conv = evaluate(fkj, q_new, R_target, p_target, cfg)
        accept = ((E < s.E) | conv) & ~s.converged
        a = accept
        s.q = torch.where(a, q_new, s.q)
        s.R = torch.where(a, R, s.R)
        s.p = torch.where(a, p, s.p)
        s.J = torch.where(a, J, s.J)
        s.e = torch.where(a, e, s.e)
        s.pos_err = torch.where(a, pe, s.pos_err)
        s.ang_err = torch.where(a, ae, s.ang_err)
        s.E = torch.where(a, E, s.E)
        s.converged = s.converged | (a & conv)
        s.blocked_lo = torch.where(a, clo, s.blocked_lo)
        s.blocked_hi = torch.where(a, chi, s.blocked_hi)
        s.mu = torch.where(a, (s.mu / cfg.mu_down).clamp_min(1.0), (s.mu * cfg.mu_up).clamp_max(1e6))
        s.iterations += 1
    return s
