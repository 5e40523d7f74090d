"""Episode starts and targets: pre-sampled start pools per robot, targets drawn per episode.

Global IK and rejection sampling are too slow to run inside a step, so each robot gets a pool
at construction: collision-free start configurations; a reset then draws starts from it and
reachable, collision-free targets, batched over the envs being reset. The obstacles of an
episode come from `tscli.env.scenes`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from tscli.env.config import TargetConfig
from tscli.env.episode_random import GeneratorDraws, SceneDraws
from tscli.env.robot_runtime import RobotRuntime
from tscli.errors import TaskspaceError
from tscli.kinematics.rotations import rotation_log

class SceneError(TaskspaceError):
    """A scene cannot be sampled (e.g. no collision-free configuration found)."""


@dataclass
class ScenePool:
    """Pre-sampled start configurations of one robot.

    Attributes:
        start_q: (P, n) collision-free configurations with the tool inside the workspace.
        start_pose: (P, 4, 4) their tool poses.
    """

    start_q: torch.Tensor
    start_pose: torch.Tensor


def feasible_configurations(robot: RobotRuntime, count: int, generator: torch.Generator, offset_deg: float = 180.0,
                            max_rounds: int = 50) -> tuple[torch.Tensor, torch.Tensor]:
    """`count` random configurations within ±offset_deg of the pack's home (clamped to the
    limits; 180 or more: uniform over the limits) with no self/floor/workspace violation.

    Returns q (count, n) and tool poses (count, 4, 4).
    """
    kin = robot.kinematics
    home = torch.tensor(robot.pack.home, dtype=kin.dtype)
    kept_q, kept_pose, have = [], [], 0
    for _ in range(max_rounds):
        m = max(2 * count, 256)
        if offset_deg >= 180.0:
            q = kin.random_q(m, generator=generator)
        else:
            q = kin.clamp(home + math.radians(offset_deg) * (2 * torch.rand(m, kin.dof, generator=generator) - 1))
        report, tool = robot.check(q, None)
        ok = report.feasible
        kept_q.append(q[ok])
        kept_pose.append(tool[ok])
        have += int(ok.sum())
        if have >= count:
            return torch.cat(kept_q)[:count], torch.cat(kept_pose)[:count]
    raise SceneError(f"robot {robot.pack.id}: only {have} of {count} random configurations were collision-free "
                     f"inside the workspace; enlarge env.workspace or check the pack's collision model")


def build_pool(robot: RobotRuntime, cfg: TargetConfig, generator: torch.Generator) -> ScenePool:
    """The start pool of one robot."""
    return ScenePool(*feasible_configurations(robot, cfg.pool_size, generator, cfg.start_offset_deg))


def as_draws(random: torch.Generator | SceneDraws) -> SceneDraws:
    """A `SceneDraws` of `random`: a torch.Generator is wrapped (`GeneratorDraws`), draws pass through."""
    return GeneratorDraws(random) if isinstance(random, torch.Generator) else random


def draw_episodes(robot: RobotRuntime, pool: ScenePool, count: int, cfg: TargetConfig,
                  generator: torch.Generator | SceneDraws, tries: int = 16
                  ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Start q (count, n), start tool pose, target pose (count, 4, 4) and target q for new episodes.

    The target is the tool pose of a configuration drawn uniformly within ±`joint_offset_deg`
    of the start (±`wide_joint_offset_deg` for a `wide_fraction` of them), clamped to the limits:
    reachable by construction, with a known IK solution.
    Candidates that are infeasible (self collision, floor, workspace) or closer to the start than
    `min_distance` × reach or `min_angle_deg` are rejected; `tries` candidates per episode are
    tested in one batch, and an episode whose candidates all fail draws another start.

    Args:
        generator: a torch.Generator (one stream for all episodes), or `SceneDraws` with one row
            per episode (`EpisodeDraws`: each episode's draws from its own key).
    """
    draws = as_draws(generator)
    n = robot.kinematics.dof
    start_q = torch.empty(count, n)
    start_pose = torch.empty(count, 4, 4)
    target_q = torch.empty(count, n)
    target_pose = torch.empty(count, 4, 4)
    todo = torch.arange(count)
    offset, wide = math.radians(cfg.joint_offset_deg), math.radians(cfg.wide_joint_offset_deg)
    for _ in range(64):
        m = todo.numel()
        pick = draws.randint(0, pool.start_q.shape[0], todo)
        q0, p0 = pool.start_q[pick], pool.start_pose[pick]
        spread = torch.full((m,), offset)
        if cfg.wide_fraction > 0:  # drawn only then: the scenes of recipes without it stay those of their seed
            spread[draws.rand(todo, 1).reshape(m) < cfg.wide_fraction] = wide
        spread = spread.repeat_interleave(tries)[:, None]
        cand = q0.repeat_interleave(tries, 0) + spread * (2 * draws.rand(todo, tries, n).reshape(m * tries, n) - 1)
        cand = robot.kinematics.clamp(cand)
        report, tool = robot.check(cand, None)
        d = torch.linalg.norm(tool[:, :3, 3] - p0.repeat_interleave(tries, 0)[:, :3, 3], dim=-1)
        rel = p0.repeat_interleave(tries, 0)[:, :3, :3].transpose(-1, -2) @ tool[:, :3, :3]
        angle = torch.linalg.norm(rotation_log(rel), dim=-1)
        ok = report.feasible & (d >= cfg.min_distance * robot.reach) & (angle >= math.radians(cfg.min_angle_deg))
        ok = ok.reshape(m, tries)
        found = ok.any(dim=1)
        first = ok.float().argmax(dim=1) + torch.arange(m) * tries
        ids = todo[found]
        start_q[ids], start_pose[ids] = q0[found], p0[found]
        target_q[ids], target_pose[ids] = cand[first[found]], tool[first[found]]
        todo = todo[~found]
        if todo.numel() == 0:
            return start_q, start_pose, target_pose, target_q
    raise SceneError(f"robot {robot.pack.id}: no feasible target within ±{cfg.joint_offset_deg}° of the start "
                     f"configurations satisfies env.targets.min_distance / min_angle_deg; relax them")
