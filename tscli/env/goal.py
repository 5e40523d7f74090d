"""The joint goal of an episode: the target pose's IK solution nearest the start joints.

The `joint_path_residual` action term steers along the joint-space line to it. The goal is solved
from the target pose (what a user gives), never taken from the sampled target joints:

    goals = GoalJoints(multi_kin, [GlobalIK(k) for k in multi_kin.kinematics])
    goal_q = goals.solve(ids, target, start_q, generator)   # ids (R,), target (R, 4, 4), start_q (R, n)

First the LM iteration runs from the start joints, for all robots in one heterogeneous batch (a
reset touches a few envs of each robot; per-call overhead dominates such batches): it stays in
the start's configuration branch, as a controller moving from there would (a global solve alone
returns whichever random seed converges first; tests/test_env.py compares the two). The targets
that LM misses go to the robot's global solve, nearest converged seed.
"""

from __future__ import annotations

import torch

from tscli.ik.global_ik import GlobalIK
from tscli.ik.lm import LMConfig, LMProblem, init_state, lm_solve
from tscli.ik.targets import target_t
from tscli.kinematics.multi import MultiRobotKinematics


class GoalJoints:
    """Nearest-solution IK for the envs of a heterogeneous batch.

    Attributes:
        kin: the env's `MultiRobotKinematics` (its robot_index maps envs to robots).
        global_ik: one `GlobalIK` per robot, for the targets LM misses.
        lm: LM parameters of the local solve (the global IK's, large steps).
        iterations: LM iterations of the local solve.
    """

    def __init__(self, kin: MultiRobotKinematics, global_ik: list[GlobalIK], iterations: int = 20):
        self.kin = kin
        self.global_ik = global_ik
        self.lm: LMConfig = global_ik[0].config.lm
        self.iterations = iterations

    def solve(self, ids: torch.Tensor, target: torch.Tensor, start_q: torch.Tensor,
              generator: torch.Generator | None = None) -> torch.Tensor:
        """Goal joints (R, n) (padded like the env's q) of envs ids (R,) for target poses (R, 4, 4),
        nearest start_q (R, n)."""
        kin = self.kin
        C, p = target_t(target, None, None, kin.dtype)
        lo, hi = kin.lower_t[:, ids].contiguous(), kin.upper_t[:, ids].contiguous()
        q0 = torch.minimum(torch.maximum(start_q.to(kin.dtype).T, lo), hi).contiguous()
        mask = kin.joint_mask_t[:, ids]
        prob = LMProblem(C, p, lo, hi, None if bool(mask.all()) else mask)
        state = init_state(kin.fk_jacobian_t, q0, prob, self.lm, ids)
        state = lm_solve(kin.fk_jacobian_t, state, prob, self.lm, self.iterations, index=ids)
        goal = state.q.T.contiguous()
        missed = ~state.converged
        robot = kin.robot_index[ids]
        for r in robot[missed].unique().tolist():
            rows = (missed & (robot == r)).nonzero()[:, 0]
            n = kin.kinematics[r].dof
            goal[rows, :n] = self.global_ik[r].solve(target[rows], q_seed=start_q[rows, :n],
                                                     generator=generator).joints
        return goal
