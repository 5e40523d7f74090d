"""Incremental IK for the env step: a few LM iterations warm-started at the current joints.

    ik = IncrementalIK(kin)                      # Kinematics or MultiRobotKinematics
    res = ik.solve(q, target, dt=0.05)           # q (B, n), target (B, 4, 4) tool poses
    res = ik.solve(q, position=p, quat_xyzw=quat, dt=0.05)

Each joint stays inside [max(lower, q − v·dt), min(upper, q + v·dt)] at every iteration (v the
pack's velocity limits, dt the control period; dt=None drops the velocity box). A start q
outside the position limits is first clamped into them. The LM iteration is `tscli.ik.lm`:
per-iteration step clamps (so large 0.3 m / 80° steps move as far as the few iterations allow
and report `converged=False`), error-based adaptive damping with an LM trust factor, an active
set for joints held by a bound, position/orientation weights. Flags: see `IKResult`.

For a `MultiRobotKinematics` batch, q is padded to its max dof and padded joints never move.

The solver does not change torch's thread count; the caller (env, bench) sets it
(`taskspace bench ik` times 1 and 2 threads).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from tscli.ik.lm import LMConfig, LMProblem, det_spd_t, init_state, lm_solve, normal_equations
from tscli.ik.result import IKResult
from tscli.ik.targets import target_t
from tscli.kinematics.fused import to_pose


@dataclass
class IncrementalIKConfig:
    """Incremental IK settings.

    Attributes:
        max_iterations: LM iterations per call at most (stops early once all converged).
        lm: the LM parameters (tolerances, weights, damping, step clamps).
        singular_threshold: manipulability sqrt(det(JᵀJ)) under which `singular` is set; 1e-4
            flags about 2 % of uniformly random configurations of the built-in 6-axis arms
            (median 8e-3) and every configuration with an exact wrist singularity.
    """

    max_iterations: int = 5
    lm: LMConfig = field(default_factory=LMConfig)
    singular_threshold: float = 1e-4


def manipulability_t(J: torch.Tensor, joint_mask: torch.Tensor | None = None) -> torch.Tensor:
    """sqrt(det(JᵀJ)) of batch-last Jacobians (n, 6, B) → (B,); padded joints are ignored."""
    A, _ = normal_equations(J, J[0, 0][None].expand(6, -1), (1.0,) * 6)  # (n, n, B) = JᵀJ
    extra = 1e-12 if joint_mask is None else 1e-12 + (~joint_mask).to(J.dtype).T
    A.diagonal(dim1=0, dim2=1).add_(extra)
    return det_spd_t(A).clamp_min(0).sqrt()


class IncrementalIK:
    """Warm-started batched LM IK with position and velocity limits (see the module docstring).

    Attributes:
        kin: the `Kinematics` or `MultiRobotKinematics` it solves for.
        config: `IncrementalIKConfig`.
    """

    def __init__(self, kin, config: IncrementalIKConfig | None = None):
        self.kin = kin
        self.config = config or IncrementalIKConfig()

    def _limits_t(self, B: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor | None]:
        kin = self.kin
        if kin.lower.dim() == 1:
            lower = kin.lower[:, None].expand(-1, B).contiguous()
            upper = kin.upper[:, None].expand(-1, B).contiguous()
            velocity = kin.velocity[:, None].expand(-1, B)
            return lower, upper, velocity, None
        mask = None if bool(kin.joint_mask.all()) else kin.joint_mask_t
        return kin.lower_t, kin.upper_t, kin.velocity_t, mask

    def solve(
        self,
        q: torch.Tensor,
        target: torch.Tensor | None = None,
        *,
        position: torch.Tensor | None = None,
        quat_xyzw: torch.Tensor | None = None,
        dt: float | torch.Tensor | None = None,
        max_iterations: int | None = None,
        warm_start: torch.Tensor | None = None,
    ) -> IKResult:
        """Move q (B, n) towards the target tool poses.

        Args:
            q: (B, n) current joints (the warm start; the velocity box is centred on it).
            target: (B, 4, 4) target tool poses in the base frame, or
            position, quat_xyzw: (B, 3) and (B, 4) (x, y, z, w) instead of target.
            dt: control period (s), scalar or (B,); None: no velocity limit.
            max_iterations: overrides config.max_iterations.
            warm_start: (B, n) joints to start the iteration from instead of q (clamped into the
                limits and q's velocity box): near a singularity many joint motions give the same
                tool motion, and the iteration keeps the one it starts on.

        Returns:
            `IKResult` (joints, reached pose, residuals, flags).
        """
        cfg = self.config
        kin = self.kin
        dtype = kin.dtype
        B = q.shape[0]
        R_tgt, p_tgt = target_t(target, position, quat_xyzw, dtype)
        lower, upper, velocity, mask = self._limits_t(B)
        if lower.shape[1] != B:
            raise ValueError(f"joints have batch {B}, the kinematics batch is {lower.shape[1]}")
        q0 = torch.minimum(torch.maximum(q.to(dtype).T.contiguous(), lower), upper)
        if dt is None:
            lo, hi = lower, upper
            vel_lo = vel_hi = torch.zeros_like(q0, dtype=torch.bool)
        else:
            dt_t = torch.as_tensor(dt, dtype=dtype)
            reach = velocity * (dt_t if dt_t.dim() == 0 else dt_t[None, :])
            lo = torch.maximum(lower, q0 - reach)
            hi = torch.minimum(upper, q0 + reach)
            vel_lo, vel_hi = q0 - reach > lower, q0 + reach < upper  # velocity bound is the binding one
        fkj = kin.fk_jacobian_t
        prob = LMProblem(R_tgt, p_tgt, lo, hi, mask)
        start = q0 if warm_start is None else torch.minimum(torch.maximum(warm_start.to(dtype).T, lo), hi).contiguous()
        state = init_state(fkj, start, prob, cfg.lm)
        iters = cfg.max_iterations if max_iterations is None else max_iterations
        state = lm_solve(fkj, state, prob, cfg.lm, iters)
        conv = state.converged
        by_vel = (state.blocked_lo & vel_lo) | (state.blocked_hi & vel_hi)
        by_pos = (state.blocked_lo & ~vel_lo) | (state.blocked_hi & ~vel_hi)
        if mask is not None:
            by_vel, by_pos = by_vel & mask, by_pos & mask
        w = manipulability_t(state.J, mask)
        return IKResult(
            joints=state.q.T.contiguous(),
            pose=to_pose(state.R, state.p),
            position_error=state.pos_err,
            angle_error=state.ang_err,
            converged=conv,
            limited_by_joint_limit=~conv & by_pos.any(0),
            limited_by_velocity=~conv & by_vel.any(0),
            singular=w < cfg.singular_threshold,
            iterations=state.iterations,
        )
