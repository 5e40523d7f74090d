"""Scene randomization: pre-sampled start/target pools per robot, and obstacles per episode.

Global IK and rejection sampling are too slow to run inside a step, so each robot gets pools
at construction: collision-free start configurations, and reachable, collision-free target
poses with a collision-free IK solution each. A reset then only draws indices and places
obstacles, batched over the envs being reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE, Obstacles
from tscli.env.config import ObstacleConfig, TargetConfig
from tscli.env.episode_random import GeneratorDraws, SceneDraws
from tscli.env.robot_runtime import RobotRuntime
from tscli.errors import TaskspaceError
from tscli.kinematics.rotations import quat_to_matrix, rotation_log

KIND_CODES = {"box": BOX, "sphere": SPHERE, "cylinder": CYLINDER}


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


def _random_rotations(gaussian: torch.Tensor) -> torch.Tensor:
    """Uniformly random rotation matrices (count, 3, 3) from Gaussian quaternions (count, 4), normalised."""
    return quat_to_matrix(gaussian)


def sample_obstacles(robot: RobotRuntime, start_q: torch.Tensor, target_q: torch.Tensor, start_tool: torch.Tensor,
                     target_tool: torch.Tensor, cfg: ObstacleConfig, generator: torch.Generator | SceneDraws,
                     slots: int | None = None, tries: int = 8) -> Obstacles:
    """Obstacles for `B` episodes: K slots, `min_count..max_count` used, clear of start and target.

    Candidates are placed near the straight tool path start → target (where they matter), with
    a random lateral offset; a candidate closer than `cfg.clearance_m` to the robot or tool at
    the start or target configuration is rejected; a slot with no valid candidate stays empty.

    Args:
        start_q, target_q: (B, n). start_tool, target_tool: (B, 3) tool positions.
        generator: a torch.Generator, or `SceneDraws` with one row per episode (see `draw_episodes`).
        slots: K of the returned batch (default cfg.max_count); slots beyond max_count stay empty.
    """
    B, K = start_q.shape[0], cfg.max_count if slots is None else slots
    if K == 0:
        return Obstacles.empty(B)
    draws, rows = as_draws(generator), torch.arange(B)
    scale = robot.reach if cfg.scale_by_reach else 1.0
    kinds = torch.tensor([KIND_CODES[k] for k in cfg.kinds])
    M = B * K * tries
    kind = kinds[draws.randint(0, len(kinds), rows, K * tries).reshape(M)]
    size = (cfg.size_min_m + (cfg.size_max_m - cfg.size_min_m) * draws.rand(rows, K * tries, 3).reshape(M, 3)) * scale
    size[kind == SPHERE, 1:] = 0.0
    size[kind == CYLINDER, 2] = 0.0
    u = draws.rand(rows, K * tries, 1).reshape(M, 1)
    a = start_tool.repeat_interleave(K * tries, 0)
    b = target_tool.repeat_interleave(K * tries, 0)
    centre = a + u * (b - a) + 0.25 * robot.reach * draws.randn(rows, K * tries, 3).reshape(M, 3)
    centre[:, 2] = centre[:, 2].clamp_min(robot.workspace_lo[2] + size[:, 0])
    pose = torch.eye(4).repeat(M, 1, 1)
    pose[:, :3, :3] = _random_rotations(draws.randn(rows, K * tries, 4).reshape(M, 4))
    pose[:, :3, 3] = centre
    candidates = Obstacles(kind=kind[:, None], pose=pose[:, None], size=size[:, None],
                           valid=torch.ones(M, 1, dtype=torch.bool))
    # start and target configurations in one call (per-call overhead dominates these batches)
    q = torch.cat([start_q.repeat_interleave(K * tries, 0), target_q.repeat_interleave(K * tries, 0)])
    report, _ = robot.check(q, candidates.repeat(2), scene=True)
    # distance from the whole body (links and tool) to the candidate; not min_tool_distance, which
    # also holds the tool's distance to its own arm (under 3 cm on every UR5e configuration)
    ok = report.obstacle_clearance[:, 0] >= cfg.clearance_m
    clear = (ok[:M] & ok[M:]).reshape(B, K, tries)
    first = torch.where(clear.any(-1), clear.float().argmax(-1), torch.zeros(B, K, dtype=torch.long))
    pick = (torch.arange(B * K) * tries + first.reshape(-1))
    most = min(cfg.max_count, K)
    count = draws.randint(min(cfg.min_count, most), most + 1, rows, 1)
    used = (torch.arange(K)[None] < count) & clear.any(-1)
    return Obstacles(kind=kind[pick].reshape(B, K), pose=pose[pick].reshape(B, K, 4, 4),
                     size=size[pick].reshape(B, K, 3), valid=used)
