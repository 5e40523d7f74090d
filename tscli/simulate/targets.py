"""Per target of a process: its collision-free IK solutions, or why there are none.

    solutions = target_solutions(setup, generator)   # one TargetIK per target
    solutions[i].reason     # None, "unreachable", "no_collision_free_ik" or "joint_goal_blocked"
    goal_joints(setup, solutions[i], i, q)   # the collision-free solution quickest to reach from q
    goal_joints(setup, solutions[i], i, q, rank=1)   # the next quickest (another IK branch)

A global IK (random restarts, `tscli.ik.global_ik`) runs `seeds` times per target, all targets in
one batch; converged solutions (always inside the joint limits) are de-duplicated and checked
against the cell (self, obstacles, tool, floor). A target given by joints has those joints as
its first solution (they reach its pose by construction) when they are collision-free, and
`joint_goal_blocked` as its reason when they are not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from tscli.ik.global_ik import GlobalIK
from tscli.simulate.setup import RobotSetup, blocked
from tscli.simulate.trajectory import check_path

UNREACHABLE = "unreachable"
NO_COLLISION_FREE_IK = "no_collision_free_ik"
JOINT_GOAL_BLOCKED = "joint_goal_blocked"
BRANCH_TOLERANCE_RAD = 0.01
"""Goal candidates closer than this in every joint are one branch (`goal_joints`' ranks): the
local solution converges only to within the LM's tolerance of its twin among the solutions."""


@dataclass
class TargetIK:
    """The IK solutions of one target.

    Attributes:
        joints: (S, n) distinct collision-free solutions (S may be 0).
        found: solutions within the joint limits before the collision check.
        reason: None when S > 0, else UNREACHABLE (no solution at all) or NO_COLLISION_FREE_IK;
            JOINT_GOAL_BLOCKED for a target by joints whose joints are not collision-free.
    """

    joints: torch.Tensor
    found: int
    reason: str | None


def target_solutions(setup: RobotSetup, generator: torch.Generator, seeds: int = 32,
                     joint_tolerance_rad: float = 1e-3) -> list[TargetIK]:
    """The collision-free IK solutions of every target of `setup` (see the module docstring)."""
    if not setup.targets:
        return []
    kin = setup.robot.kinematics
    poses = torch.stack([t.tool_base for t in setup.targets])  # (T, 4, 4)
    result = GlobalIK(kin).solve(poses.repeat_interleave(seeds, 0), generator=generator)
    free = ~blocked(setup.check(result.joints))
    given = [t.joint_goal for t in setup.targets if t.joint_goal is not None]
    given_free = (~blocked(setup.check(torch.stack(given)))).tolist() if given else []
    out = []
    for t, target in enumerate(setup.targets):
        rows = slice(t * seeds, (t + 1) * seeds)
        ok = result.converged[rows]
        q = result.joints[rows][ok]
        if target.joint_goal is not None:
            goal = target.joint_goal[None].to(q.dtype)
            if not given_free.pop(0):
                out.append(TargetIK(q[:0], int(distinct(torch.cat([goal, q]), joint_tolerance_rad).shape[0]),
                                    JOINT_GOAL_BLOCKED))
                continue
            q_free = distinct(torch.cat([goal, q[free[rows][ok]]]), joint_tolerance_rad)
            out.append(TargetIK(q_free, int(distinct(torch.cat([goal, q]), joint_tolerance_rad).shape[0]), None))
            continue
        q_free = distinct(q[free[rows][ok]], joint_tolerance_rad)
        found = int(distinct(q, joint_tolerance_rad).shape[0])
        reason = None if q_free.shape[0] else (UNREACHABLE if found == 0 else NO_COLLISION_FREE_IK)
        out.append(TargetIK(q_free, found, reason))
    return out


def distinct(q: torch.Tensor, tolerance: float) -> torch.Tensor:
    """The rows of q (S, n) that differ from every earlier row by more than `tolerance` in some joint."""
    keep: list[int] = []
    for i in range(q.shape[0]):
        if all((q[i] - q[j]).abs().max() > tolerance for j in keep):
            keep.append(i)
    return q[keep]


def motion_time(q_from: torch.Tensor, q_to: torch.Tensor, velocity: torch.Tensor) -> torch.Tensor:
    """(S,) seconds of synchronous joint motion q_from (n,) → each row of q_to (S, n): the slowest
    joint at its velocity limit."""
    return ((q_to - q_from[None]).abs() / velocity[None]).amax(dim=1)


def nearest(solutions: torch.Tensor, q: torch.Tensor, velocity: torch.Tensor) -> torch.Tensor:
    """(n,) the solution (S ≥ 1, n) reached quickest from q (n,) by synchronous joint motion."""
    return solutions[int(motion_time(q, solutions, velocity).argmin())]


def local_solution(setup: RobotSetup, index: int, q: torch.Tensor) -> torch.Tensor | None:
    """(n,) the IK solution of target `index` that an LM iteration from q (n,) converges to (the
    configuration branch of q), if it converges and is collision-free; else None."""
    from tscli.ik.incremental import IncrementalIK, IncrementalIKConfig

    ik = IncrementalIK(setup.robot.kinematics, IncrementalIKConfig(max_iterations=60))
    result = ik.solve(q[None].to(torch.float32), setup.targets[index].tool_base[None])
    if not bool(result.converged[0]) or bool(blocked(setup.check(result.joints))[0]):
        return None
    return result.joints[0]


def goal_joints(setup: RobotSetup, target: TargetIK, index: int, q: torch.Tensor, rank: int = 0) -> torch.Tensor:
    """(n,) the joint goal of a segment to target `index` from q (n,): of its collision-free
    solutions and the one in q's own branch (`local_solution`), the quickest to reach (rank 0),
    or the rank-th quickest of the distinct ones (counted modulo their number)."""
    local = local_solution(setup, index, q)
    candidates = target.joints if local is None else torch.cat([local[None], target.joints])
    if rank == 0:
        return nearest(candidates, q, setup.velocity)
    order = torch.argsort(motion_time(q, candidates, setup.velocity), stable=True)
    ranked = distinct(candidates[order], BRANCH_TOLERANCE_RAD)
    return ranked[rank % ranked.shape[0]]


APPROACH_STEP_M = 0.1
"""Spacing of an approach's waypoints along its axis."""
APPROACH_STEP_RAD = 0.02
"""Largest joint step between the configurations an approach's joint line is checked at."""


def approach_axes(setup: RobotSetup) -> torch.Tensor:
    """(6, 3) the TCP frame's six signed axes (unit vectors in the TCP frame), ordered by how far
    the tool link's collision geometry (its capsules and the tool's, radius included) reaches
    along them from the tool link's origin: the direction the tool points first."""
    model = setup.robot.collision
    own = model.capsule_link == model.tool_link_index
    ends = torch.cat([model.capsule_p0[own], model.capsule_p1[own]]).to(torch.float32)  # (2C, 3) tool-link frame
    radius = torch.cat([model.capsule_radius[own]] * 2).to(torch.float32)
    rotation = setup.tcp[:3, :3]  # tool link ← TCP
    axes = torch.cat([rotation.T, -rotation.T])  # (6, 3) TCP axes ±x, ±y, ±z
    if ends.shape[0] == 0:
        return axes
    reach = ((ends @ rotation) @ axes.T + radius[:, None]).amax(dim=0)  # (6,) along each axis
    return axes[torch.argsort(reach, descending=True, stable=True)]


def approach_waypoints(setup: RobotSetup, index: int, goal_q: torch.Tensor, distance_m: float, choice: int = 0
                       ) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The approach to target `index` for a segment aiming at its solution goal_q (n,): TCP poses
    (4, 4, base frame) back from the target along one of the TCP's axes, every `APPROACH_STEP_M`
    up to `distance_m`, each with its joints (n,); outermost first, [] when no axis gives one.

    The candidates are the six axes of `approach_axes` (the tool's own direction first). Along an
    axis the waypoints are solved from the target outwards, each by an LM iteration from the one
    inside it (goal_q for the first: the goal's IK branch); a waypoint counts while its
    configuration is collision-free and the straight joint line from it to the one inside is free
    (checked every `APPROACH_STEP_RAD`); the chain stops at the first that does not. An axis counts
    when its first waypoint does; `choice` picks among those that count (modulo their number).
    """
    from tscli.ik.incremental import IncrementalIK, IncrementalIKConfig

    tcp_goal = setup.targets[index].tcp_base
    axes = approach_axes(setup) @ tcp_goal[:3, :3].T  # (6, 3) in the base frame
    steps = max(1, math.ceil(distance_m / APPROACH_STEP_M - 1e-9))
    ik = IncrementalIK(setup.robot.kinematics, IncrementalIKConfig(max_iterations=100))
    tcp_inv = torch.linalg.inv(setup.tcp)
    inner = goal_q[None].repeat(6, 1).to(torch.float32)
    alive = torch.ones(6, dtype=torch.bool)
    chains: list[list[tuple[torch.Tensor, torch.Tensor]]] = [[] for _ in range(6)]
    for k in range(1, steps + 1):
        poses = tcp_goal[None].repeat(6, 1, 1)
        poses[:, :3, 3] = tcp_goal[:3, 3] - min(k * APPROACH_STEP_M, distance_m) * axes
        result = ik.solve(inner, poses @ tcp_inv)
        alive &= result.converged & ~blocked(setup.check(result.joints))
        for a in torch.nonzero(alive).flatten().tolist():
            if line_free(setup, result.joints[a], inner[a]):
                chains[a].append((poses[a], result.joints[a]))
            else:
                alive[a] = False
        inner = result.joints
        if not alive.any():
            break
    found = [chain[::-1] for chain in chains if chain]
    return found[choice % len(found)] if found else []


def line_free(setup: RobotSetup, q0: torch.Tensor, q1: torch.Tensor) -> bool:
    """Whether the straight joint line from a free q0 to q1 (n,) is free in the cell: its states
    after q0, every `APPROACH_STEP_RAD` in the joint that moves most, by the trajectory checker
    (`check_path`)."""
    return not bool(check_path(setup, torch.stack([q0, q1]), APPROACH_STEP_RAD).collides.any())
