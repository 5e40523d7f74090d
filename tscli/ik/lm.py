"""The Levenberg–Marquardt core shared by incremental and global IK (batch-last tensors).

One iteration, per batch element, with the tool error e = [Δp; log(R* Rᵀ)] (6,) and Jacobian J:

1. Step clamp: Δp is shortened to at most `max_position_step` metres and the rotation vector to
   `max_angle_step` rad, so a large target (0.3 m, 80°) is approached in bounded, well-linearised
   steps.
2. Weighted damped least squares: (Jᵀ W J + λ I) dq = Jᵀ W e, W = diag(w_p I3, w_r I3),
   with error-based adaptive damping λ = μ · (λ_min + c·E), E = ½ eᵀ W e of the clamped error
   (Sugihara's LM damping: large far from the solution and where the target is out of reach,
   vanishing near the solution) and μ the LM trust factor (× `mu_up` after a rejected step,
   ÷ `mu_down` after an accepted one, never below 1).
3. Active set: a joint sitting on a bound whose gradient (Jᵀ W e) or whose solved step points
   outwards is removed from the solve (its row/column replaced by identity, then re-solved when
   the step was the reason) so the other joints compensate.
4. The step is scaled so that no joint moves more than `max_joint_step`, optionally shifted by
   ±2π into the limits (global IK), then clamped to the bounds [lo, hi] (position limits, ∩ the
   velocity box for incremental IK).
5. Accept/reject: the new pose is evaluated; if the weighted error did not decrease, the
   element keeps its previous q (and J, e) and μ grows. Converged elements are frozen, and the
   iteration continues on the unconverged ones only once they are fewer than `compact_below`
   of the working set (index_select; the work is then proportional to what is left).

The n x n systems are solved by a batch-last Gauss–Jordan elimination without pivoting
(`solve_spd_t`): the damped matrices are symmetric positive definite, and element-wise ops over
(n, n + 1, B) beat `torch.linalg.solve` on (B, n, n) here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Callable

import torch

from tscli.kinematics.rotations import pose_error_t

FkJacobian = Callable[..., tuple[torch.Tensor, torch.Tensor, torch.Tensor]]
"""fkj(q_t (n, K), index (K,) long | None) → tool R (3, 3, K), p (3, K), Jacobian (n, 6, K)."""


@dataclass
class LMConfig:
    """Parameters of the LM iteration (see the module docstring).

    Attributes:
        position_tolerance: metres; converged when the position error is at most this …
        angle_tolerance: … and the rotation error at most this (rad).
        position_weight, orientation_weight: w_p, w_r of the weighted least squares.
        damping_min: λ_min, the damping floor.
        damping_error_gain: c of the error-based damping λ = μ (λ_min + c E).
        max_position_step: metres of position error used per iteration (step clamp).
        max_angle_step: rad of rotation error used per iteration.
        max_joint_step: largest joint change per iteration (rad or m).
        mu_up, mu_down: LM trust-factor update after a rejected / accepted step.
        bound_eps: distance from a bound under which a joint counts as sitting on it.
        compact_below: continue on the unconverged subset once it is below this fraction.
    """

    position_tolerance: float = 1e-4
    angle_tolerance: float = 1e-3
    position_weight: float = 1.0
    orientation_weight: float = 0.5
    damping_min: float = 1e-6
    damping_error_gain: float = 0.3
    max_position_step: float = 0.15
    max_angle_step: float = 0.5
    max_joint_step: float = 0.6
    mu_up: float = 8.0
    mu_down: float = 4.0
    bound_eps: float = 1e-7
    compact_below: float = 0.5


def solve_spd_t(A: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Solve A x = b for a batch of SPD matrices, batch-last: A (n, n, B), b (n, B) → x (n, B)."""
    n = A.shape[0]
    M = torch.cat([A, b[:, None, :]], dim=1)  # (n, n + 1, B)
    for k in range(n):
        row = M[k, k:] / M[k, k]  # (n + 1 - k, B); columns < k are already eliminated
        col = M[:, k : k + 1].clone()  # (n, 1, B)
        M[:, k:].addcmul_(col, row[None], value=-1.0)
        M[k, k:] = row
    return M[:, n]


def det_spd_t(A: torch.Tensor) -> torch.Tensor:
    """Determinants of a batch of SPD matrices, batch-last: A (n, n, B) → (B,) (product of pivots)."""
    n = A.shape[0]
    M = A.clone()
    det = M[0, 0].clone()
    for k in range(n - 1):
        factor = M[k + 1 :, k : k + 1] / M[k, k]  # (n - k - 1, 1, B)
        M[k + 1 :, k + 1 :].addcmul_(factor, M[k, None, k + 1 :], value=-1.0)
        det.mul_(M[k + 1, k + 1])
    return det


def normal_equations(J: torch.Tensor, e: torch.Tensor, w: tuple[float, ...]) -> tuple[torch.Tensor, torch.Tensor]:
    """JᵀWJ (n, n, B) and JᵀWe (n, B) from J (n, 6, B), e (6, B) and the 6 weights."""
    cols = J.unbind(1)  # 6 x (n, B)
    rows = e.unbind(0)
    A = cols[0][:, None] * (cols[0] * w[0])[None]
    g = cols[0] * (rows[0] * w[0])
    for r in range(1, 6):
        A.addcmul_(cols[r][:, None], cols[r][None], value=w[r])
        g.addcmul_(cols[r], rows[r], value=w[r])
    return A, g


@dataclass
class LMProblem:
    """Targets and bounds, batch-last.

    Attributes:
        R_target, p_target: (3, 3, B), (3, B) target tool poses.
        lo, hi: (n, B) joint bounds.
        joint_mask: None or (n, B) bool, False for padded joints (never moved).
    """

    R_target: torch.Tensor
    p_target: torch.Tensor
    lo: torch.Tensor
    hi: torch.Tensor
    joint_mask: torch.Tensor | None = None

    def select(self, index: torch.Tensor) -> "LMProblem":
        """The problems of batch elements `index` ((K,) long)."""
        return LMProblem(*(None if v is None else v[..., index] for v in
                           (self.R_target, self.p_target, self.lo, self.hi, self.joint_mask)))

    def cat(self, other: "LMProblem") -> "LMProblem":
        """These problems followed by `other` along the batch axis."""
        return LMProblem(*(None if a is None else torch.cat([a, b], dim=-1) for a, b in
                           zip((self.R_target, self.p_target, self.lo, self.hi, self.joint_mask),
                               (other.R_target, other.p_target, other.lo, other.hi, other.joint_mask))))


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
        blocked_lo, blocked_hi: (n, B) bool, joint held by its lower / upper bound in the last
            accepted step.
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

    @property
    def batch(self) -> int:
        return int(self.E.shape[0])

    def _tensors(self) -> list[str]:
        return [f.name for f in fields(self) if f.name != "iterations"]

    def select(self, index: torch.Tensor) -> "LMState":
        """The state of batch elements `index` ((K,) long)."""
        return LMState(**{k: getattr(self, k)[..., index] for k in self._tensors()}, iterations=self.iterations)

    def cat(self, other: "LMState") -> "LMState":
        """This state followed by `other` along the batch axis."""
        return LMState(**{k: torch.cat([getattr(self, k), getattr(other, k)], dim=-1) for k in self._tensors()},
                       iterations=max(self.iterations, other.iterations))

    def put(self, index: torch.Tensor, other: "LMState") -> None:
        """Write `other` (K elements) into the elements `index` of this state."""
        for k in self._tensors():
            t = getattr(self, k)
            t[..., index] = getattr(other, k)
        self.iterations = max(self.iterations, other.iterations)


def _weights(cfg: LMConfig) -> tuple[float, ...]:
    return (cfg.position_weight,) * 3 + (cfg.orientation_weight,) * 3


def evaluate(fkj: FkJacobian, q: torch.Tensor, prob: LMProblem, cfg: LMConfig, index: torch.Tensor | None = None):
    """FK, Jacobian and error at q (n, B): R, p, J, e (6, B), pos_err, ang_err, E (B,), converged."""
    R, p, J = fkj(q, index)
    e, pos_err, ang_err = pose_error_t(R, p, prob.R_target, prob.p_target)
    wp, wr = cfg.position_weight, cfg.orientation_weight
    E = 0.5 * (wp * pos_err * pos_err + wr * ang_err * ang_err)
    converged = (pos_err <= cfg.position_tolerance) & (ang_err <= cfg.angle_tolerance)
    return R, p, J, e, pos_err, ang_err, E, converged


def init_state(fkj: FkJacobian, q: torch.Tensor, prob: LMProblem, cfg: LMConfig,
               index: torch.Tensor | None = None) -> LMState:
    """Evaluate the starting joints q (n, B) and build the iteration state (index: as in `lm_solve`)."""
    R, p, J, e, pe, ae, E, conv = evaluate(fkj, q, prob, cfg, index)
    blocked = torch.zeros_like(q, dtype=torch.bool)
    return LMState(q.clone(), R, p, J, e, pe, ae, E, torch.ones_like(E), conv, blocked, blocked.clone())


def lm_step(
    s: LMState, prob: LMProblem, cfg: LMConfig, wrap: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Candidate joints from the state: (n, B) q_new plus (n, B) bool held-at-lo / held-at-hi.

    wrap: None, or (n, 1) bool of revolute joints that may be shifted by ±2π when the step leaves
    their limits and the shifted value lies inside them (same pose; global IK only).
    """
    lo, hi = prob.lo, prob.hi
    pe, ae = s.pos_err, s.ang_err
    sp = cfg.max_position_step / pe.clamp_min(cfg.max_position_step)
    sa = cfg.max_angle_step / ae.clamp_min(cfg.max_angle_step)
    e = torch.cat([s.e[:3] * sp, s.e[3:] * sa])
    A, g = normal_equations(s.J, e, _weights(cfg))
    q = s.q
    n = q.shape[0]
    pe_c, ae_c = pe * sp, ae * sa
    lam = s.mu * (cfg.damping_min + cfg.damping_error_gain * 0.5 * (cfg.position_weight * pe_c * pe_c
                                                                     + cfg.orientation_weight * ae_c * ae_c))
    near_lo, near_hi = q <= lo + cfg.bound_eps, q >= hi - cfg.bound_eps
    if prob.joint_mask is None and not bool((near_lo | near_hi).any()):
        A.diagonal(dim1=0, dim2=1).add_(lam[:, None])  # no joint on a bound: plain damped LS
        dq = solve_spd_t(A, g)
        at_lo = at_hi = torch.zeros_like(near_lo)
    else:
        at_lo, at_hi = near_lo & (g < 0), near_hi & (g > 0)
        free = ~(at_lo | at_hi)
        if prob.joint_mask is not None:
            free = free & prob.joint_mask
        dq = _masked_solve(A, g, free, lam)
        # a joint on a bound that the solve would push further out is held too, the rest re-solved
        out_lo, out_hi = near_lo & (dq < 0), near_hi & (dq > 0)
        if bool((out_lo | out_hi).any()):
            at_lo, at_hi = at_lo | out_lo, at_hi | out_hi
            dq = _masked_solve(A, g, free & ~(out_lo | out_hi), lam)
    biggest = dq.abs().amax(0)
    scale = (cfg.max_joint_step / biggest.clamp_min(cfg.max_joint_step)) * (~s.converged).to(dq.dtype)
    raw = q + dq * scale
    if wrap is not None:
        two_pi = 2 * math.pi
        down = wrap & (raw > hi) & (raw - two_pi >= lo)
        up = wrap & (raw < lo) & (raw + two_pi <= hi)
        raw = raw - two_pi * down.to(raw.dtype) + two_pi * up.to(raw.dtype)
    q_new = torch.minimum(torch.maximum(raw, lo), hi)
    return q_new, (raw < lo) | at_lo, (raw > hi) | at_hi


def _masked_solve(A: torch.Tensor, g: torch.Tensor, free: torch.Tensor, lam: torch.Tensor) -> torch.Tensor:
    """Solve (A + λI) dq = g with the joints not in `free` held (dq = 0 there); A is not modified."""
    fm = free.to(A.dtype)
    M = A * fm[:, None]
    M.mul_(fm[None])
    M.diagonal(dim1=0, dim2=1).add_((lam + (1 - fm)).T)
    return solve_spd_t(M, g * fm)


def _advance(fkj: FkJacobian, s: LMState, prob: LMProblem, cfg: LMConfig, index, wrap) -> None:
    """One LM iteration on the state, in place."""
    q_new, clo, chi = lm_step(s, prob, cfg, wrap)
    R, p, J, e, pe, ae, E, conv = evaluate(fkj, q_new, prob, cfg, index)
    accept = ((E < s.E) | conv) & ~s.converged
    if bool(accept.all()):
        s.q, s.R, s.p, s.J, s.e, s.pos_err, s.ang_err, s.E = q_new, R, p, J, e, pe, ae, E
        s.converged = conv
        s.blocked_lo, s.blocked_hi = clo, chi
        s.mu = (s.mu / cfg.mu_down).clamp_min(1.0)
    else:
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


def lm_solve(
    fkj: FkJacobian,
    s: LMState,
    prob: LMProblem,
    cfg: LMConfig,
    iterations: int,
    wrap: torch.Tensor | None = None,
    index: torch.Tensor | None = None,
) -> LMState:
    """Run up to `iterations` LM iterations (see the module docstring); returns the updated state.

    Args:
        fkj: FK + Jacobian callable, batch-last, taking the batch-element index of its input.
        s: state from `init_state` (updated in place and returned).
        prob: targets and bounds.
        wrap: see `lm_step` (global IK only).
        index: None, or (B,) long: the elements of the fkj batch that s and prob hold.
    """
    work, wprob, windex = s, prob, index
    sub: torch.Tensor | None = None  # positions in s of the working set, None = all
    for _ in range(iterations):
        active = ~work.converged
        n_active = int(active.sum())
        if n_active == 0:
            break
        if n_active < cfg.compact_below * work.batch:
            sel = active.nonzero()[:, 0]
            if sub is not None:
                s.put(sub, work)
            sub = sel if sub is None else sub[sel]
            work, wprob = work.select(sel), wprob.select(sel)
            windex = sub if index is None else index[sub]
        _advance(fkj, work, wprob, cfg, windex, wrap)
    if sub is not None:
        s.put(sub, work)
    return s
