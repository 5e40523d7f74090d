"""Run a policy deterministically on N seeded scenes of one robot and summarise the episodes.

A robot's N episodes are split into chunks of `settings.chunk_episodes` (episodes 0 .. C − 1,
C .. 2C − 1, ...); each chunk runs on its own `ReachEnv` with `env.robots = [robot]`,
E = min(C, max_envs) envs, seeded with the evaluation seed and `env.episode_seeds` on: episode i's
scene (start, target, obstacles) comes from (seed, robot, i) alone. In a chunk starting at episode
a, env e runs episodes a + e·k, a + e·k + 1, ... with k = ceil(C / E) and keeps its first k
(`tscli.eval.selection`), so the kept episodes are a .. a + C − 1, in order. A chunk's results
depend on nothing outside it, so chunks may run in any order, in other processes or on other
machines (`tscli.eval.sharded`), and merge (`merge_chunks`) into the same result.

Each chunk uses the action scaling of the phase the policy was trained in last and drives the
policy through the runtime layers of the recipe's `[eval]` table (`tscli.runtime`); it steps all E
envs with the policy's action mean until every env has finished k episodes. Finished episodes
are read from `env.metrics` (one record per step in which episodes ended, in env order) and
attributed to envs with the `done` mask of that step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from tscli.env.actions import phase_at
from tscli.env.metrics import EPISODE_FIELDS
from tscli.env.observations import OBSERVATION_TERMS, OBSTACLE_FEATURES, observed_obstacle_count
from tscli.env.reach_env import EpisodeNumbers, ReachEnv
from tscli.eval.errors import EvalError
from tscli.eval.metrics import robot_metrics
from tscli.policy.loaded import LoadedPolicy
from tscli.policy.recipe import robot_env_config
from tscli.eval.selection import episodes_per_env, select_episodes
from tscli.eval.settings import SEED_MAX, EvalSettings
from tscli.runtime.runtime import PolicyRuntime
from tscli.eval.trajectory import EpisodeTrajectory, TrajectoryRecorder
from tscli.recipe.schema import Recipe
from tscli.robots.pack import RobotPack

ProgressCallback = Callable[[int, int], None]
"""Called as (episodes kept so far, episodes wanted)."""

DETAIL_FIELDS = ("success", "final_distance_m", "final_angle_deg", "length", "path_length_m", "cycle_time_s",
                 "collision", "ik_failure", "workspace_violation")
"""Per-episode fields stored in the eval JSON (`episodes_detail`) for plots."""


@dataclass
class ChunkEval:
    """Evaluation of one chunk: episodes first .. first + count − 1 of one robot.

    Attributes:
        robot_id, first, count: the chunk.
        num_envs, episodes_per_env: its layout (E envs, each keeping its first ceil(count / E)).
        log: the kept episodes, field → (count,) array, in episode order.
        env_index, episode_index: (count,) env of the chunk and index within that env of each.
        trajectories: recorded first episodes of envs 0 .. record_episodes − 1 (chunk 0 only).
        wall_time_s: seconds (env construction included). env_steps: env steps (all envs).
    """

    robot_id: str
    first: int
    count: int
    num_envs: int
    episodes_per_env: int
    log: dict[str, np.ndarray]
    env_index: np.ndarray
    episode_index: np.ndarray
    trajectories: list[EpisodeTrajectory] = field(default_factory=list)
    wall_time_s: float = 0.0
    env_steps: int = 0


@dataclass
class RobotEval:
    """Evaluation of one robot.

    Attributes:
        robot_id: the robot.
        metrics: `tscli.eval.metrics.robot_metrics` plus run facts (num_envs, phase, ...).
        log: the kept episodes, field → (N,) array, in (env, episode) order.
        env_index, episode_index: (N,) where each kept episode ran (envs numbered over the chunks).
        trajectories: recorded first episodes of envs 0 .. record_episodes − 1.
        wall_time_s: seconds for this robot (env construction included).
        env_steps: env steps taken (all envs together).
    """

    robot_id: str
    metrics: dict
    log: dict[str, np.ndarray]
    env_index: np.ndarray
    episode_index: np.ndarray
    trajectories: list[EpisodeTrajectory] = field(default_factory=list)
    wall_time_s: float = 0.0
    env_steps: int = 0


def observation_mismatch(policy: LoadedPolicy, env_dim: int, env_actions: int, robot_id: str, recipe_label: str,
                         obstacle_observations: int, per_obstacle: int = OBSTACLE_FEATURES,
                         env_terms: list[str] | None = None) -> str | None:
    """A one-line explanation if the policy's input/output sizes differ from the env's, else None.

    Args:
        env_terms: the env's observation terms, in order (default: every registered term).
    """
    if policy.observation_dim is not None and policy.observation_dim != env_dim:
        head = (f"policy {policy.source} takes observations of size {policy.observation_dim}, but the env of robot "
                f"{robot_id!r} with recipe {recipe_label} gives {env_dim}")
        terms = list(OBSERVATION_TERMS) if env_terms is None else list(env_terms)
        if policy.observation_terms and list(policy.observation_terms) != terms:
            added = [t for t in terms if t not in policy.observation_terms]
            lacks = [t for t in policy.observation_terms if t not in terms]
            return (f"{head}: the policy was exported with other observation terms (this env adds "
                    f"{added or 'none'}, lacks {lacks or 'none'}); fix: evaluate with the recipe the policy was "
                    f"trained with (drop the --set that changes [observations])")
        base = env_dim - per_obstacle * obstacle_observations
        k = (policy.observation_dim - base) / per_obstacle
        hint = (f" (the policy's width matches observations.nearest_obstacles.count = {int(k)}, this env uses "
                f"{obstacle_observations})" if k >= 0 and k == int(k) else "")
        return (f"{head}{hint}; fix: evaluate with the recipe the policy was trained with (drop the --set that "
                f"changes it)")
    if policy.action_dim is not None and policy.action_dim != env_actions:
        return (f"policy {policy.source} outputs {policy.action_dim} actions, but the env of robot {robot_id!r} with "
                f"recipe {recipe_label} takes {env_actions} (dx, dy, dz, droll, dpitch, dyaw); fix: pass a "
                f"taskspace policy")
    return None


def _log_of(parts: list[dict[str, torch.Tensor]]) -> dict[str, np.ndarray]:
    if not parts:
        return {k: np.zeros(0) for k in EPISODE_FIELDS}
    return {k: torch.cat([p[k] for p in parts]).double().numpy() for k in parts[0]}


def chunk_ranges(episodes: int, chunk_episodes: int) -> list[tuple[int, int]]:
    """The (first episode, count) of each chunk of a robot's `episodes`: consecutive runs of
    `chunk_episodes`, the last one shorter."""
    if episodes < 1 or chunk_episodes < 1:
        raise EvalError(f"need episodes >= 1 and chunk_episodes >= 1, got {episodes} and {chunk_episodes}")
    return [(a, min(chunk_episodes, episodes - a)) for a in range(0, episodes, chunk_episodes)]


def check_settings(settings: EvalSettings) -> None:
    """EvalError for an episode count or seed out of range."""
    if int(settings.episodes) < 1:
        raise EvalError(f"--episodes must be at least 1, got {settings.episodes}")
    if not 0 <= int(settings.seed) <= SEED_MAX:
        raise EvalError(f"--seed {settings.seed}: out of range; fix: pass a seed from 0 to {SEED_MAX}")


def evaluate_chunk(policy: LoadedPolicy, recipe: Recipe, pack: RobotPack, settings: EvalSettings, first: int,
                   count: int, recipe_label: str = "<recipe>", on_progress: ProgressCallback | None = None
                   ) -> ChunkEval:
    """Episodes first .. first + count − 1 of robot `pack` (one chunk, see the module docstring)."""
    started = time.perf_counter()
    check_settings(settings)
    num_envs = min(count, int(settings.max_envs))
    per_env = episodes_per_env(count, num_envs)
    cfg = robot_env_config(recipe, pack.id, num_envs, settings.seed)
    env = ReachEnv(cfg, [pack], device="cpu",
                   episodes=EpisodeNumbers(first + torch.arange(num_envs) * per_env, 1))
    runtime = PolicyRuntime(env, recipe.eval)
    obs = env.get_observations()["policy"]
    problem = observation_mismatch(policy, int(obs.shape[1]), env.num_actions, pack.id, recipe_label,
                                   observed_obstacle_count(cfg.observations), OBSTACLE_FEATURES,
                                   [name for name, _ in env.observation.terms])
    if problem:
        raise EvalError(problem)
    # the action scaling of the phase the policy was trained in last
    env.total_steps = trained_steps(policy, recipe)
    recorder = TrajectoryRecorder(env, range(min(settings.record_episodes, num_envs)) if first == 0 else [])

    counts = torch.zeros(num_envs, dtype=torch.long)
    env_idx, ep_idx, parts = [], [], []
    metric_parts = env.metrics.episodes[pack.id]
    seen_parts = len(metric_parts)
    max_steps = per_env * cfg.episode_length + 1
    steps = 0
    with torch.inference_mode():
        while bool((counts < per_env).any()):
            if steps >= max_steps:
                raise EvalError(f"evaluation of {pack.id} did not finish {per_env} episodes per env in {max_steps} "
                                f"steps (episode_length {cfg.episode_length}): env bug")
            try:
                actions = policy.act(obs)
            except RuntimeError as exc:
                raise EvalError(f"policy {policy.source} fails on the observations of robot {pack.id!r} "
                                f"({tuple(obs.shape)}): {str(exc).splitlines()[0]}") from None
            obs_td, _, done, _ = runtime.step(actions)
            obs = obs_td["policy"]
            steps += 1
            recorder.after_step(done)
            ids = done.nonzero().flatten()
            new = metric_parts[seen_parts:]
            seen_parts = len(metric_parts)
            if ids.numel() == 0:
                continue
            if len(new) != 1 or new[0]["success"].numel() != ids.numel():
                raise EvalError(f"evaluation of {pack.id}: {ids.numel()} envs finished but env.metrics recorded "
                                f"{sum(p['success'].numel() for p in new)} episodes")
            env_idx.append(ids.clone())
            ep_idx.append(counts[ids].clone())
            parts.append(new[0])
            counts[ids] += 1
            if on_progress:
                on_progress(min(count, int(counts.clamp(max=per_env).sum())), count)
    all_env = torch.cat(env_idx).numpy()
    all_ep = torch.cat(ep_idx).numpy()
    keep = select_episodes(all_env, all_ep, per_env, count)
    full = _log_of(parts)
    return ChunkEval(robot_id=pack.id, first=first, count=count, num_envs=num_envs, episodes_per_env=per_env,
                     log={k: v[keep] for k, v in full.items()}, env_index=all_env[keep], episode_index=all_ep[keep],
                     trajectories=_trajectories(recorder, all_env, all_ep, full),
                     wall_time_s=time.perf_counter() - started, env_steps=steps * num_envs)


def trained_steps(policy: LoadedPolicy, recipe: Recipe) -> int:
    """Env steps the policy was trained for (its recipe's length when unknown): selects the phase."""
    return policy.trained_steps if policy.trained_steps is not None else recipe.total_steps


def merge_chunks(policy: LoadedPolicy, recipe: Recipe, robot_id: str, chunks: list[ChunkEval]) -> RobotEval:
    """One robot's `RobotEval` from its chunks (in episode order: they must cover 0 .. N − 1)."""
    chunks = sorted(chunks, key=lambda c: c.first)
    expected = 0
    for c in chunks:
        if c.robot_id != robot_id or c.first != expected or len(c.log["success"]) != c.count:
            raise EvalError(f"evaluation of {robot_id}: chunk of episodes {c.first}..{c.first + c.count - 1} "
                            f"does not follow episode {expected - 1} or is incomplete")
        expected += c.count
    cfg = robot_env_config(recipe, robot_id, chunks[0].num_envs, 0)
    phase = cfg.phases[phase_at(cfg.phases, trained_steps(policy, recipe))]
    log = {k: np.concatenate([c.log[k] for c in chunks]) for k in chunks[0].log}
    env_offset = np.cumsum([0] + [c.num_envs for c in chunks[:-1]])
    metrics = robot_metrics(log, cfg.pos_tolerance_m, cfg.angle_tolerance_deg, list(cfg.terminations))
    metrics.update({
        "num_envs": chunks[0].num_envs, "episodes_per_env": chunks[0].episodes_per_env, "chunks": len(chunks),
        "episode_length_limit": cfg.episode_length,
        "phase": phase.name, "max_translation_m": phase.max_translation_m, "max_rotation_deg": phase.max_rotation_deg,
        "control_period_s": cfg.control_period_s, "terminate_on": list(cfg.terminations),
        "safety_filter": recipe.eval.safety_filter,
        "stall_handover": recipe.eval.stall_handover, "stall_handover_steps": recipe.eval.stall_handover_steps,
        "trained_on": robot_id in policy.robots_trained,
    })
    return RobotEval(robot_id=robot_id, metrics=metrics, log=log,
                     env_index=np.concatenate([c.env_index + off for c, off in zip(chunks, env_offset)]),
                     episode_index=np.concatenate([c.episode_index for c in chunks]),
                     trajectories=[t for c in chunks for t in c.trajectories],
                     wall_time_s=sum(c.wall_time_s for c in chunks), env_steps=sum(c.env_steps for c in chunks))


def evaluate_robot(policy: LoadedPolicy, recipe: Recipe, pack: RobotPack, settings: EvalSettings,
                   recipe_label: str = "<recipe>", on_progress: ProgressCallback | None = None) -> RobotEval:
    """Evaluate `policy` on `settings.episodes` scenes of robot `pack`, chunk after chunk in this
    process (see the module docstring)."""
    check_settings(settings)
    n_wanted = int(settings.episodes)
    chunks = []
    for first, count in chunk_ranges(n_wanted, int(settings.chunk_episodes)):
        progress = (lambda done, total, a=first: on_progress(a + done, n_wanted)) if on_progress else None
        chunks.append(evaluate_chunk(policy, recipe, pack, settings, first, count, recipe_label, progress))
    return merge_chunks(policy, recipe, pack.id, chunks)


def _trajectories(recorder: TrajectoryRecorder, env_index: np.ndarray, episode_index: np.ndarray,
                  full: dict[str, np.ndarray]) -> list[EpisodeTrajectory]:
    """The recorded first episodes, each with its outcome from the episode log."""
    out = []
    for e, traj in sorted(recorder.finished.items()):
        row = np.nonzero((env_index == e) & (episode_index == 0))[0]
        if row.size:
            i = int(row[0])
            traj.outcome = {k: (bool(full[k][i] > 0.5) if k in ("success", "collision", "self_collision",
                                "obstacle_collision", "tool_collision", "ik_failure", "workspace_violation",
                                "joint_limit") else float(full[k][i])) for k in full}
            if traj.steps != int(round(traj.outcome["length"])):
                raise EvalError(f"recorded episode of env {e} has {traj.steps} steps, the env logged "
                                f"{traj.outcome['length']:.0f}")
        out.append(traj)
    return out
