"""Train a recipe with rsl-rl's PPO: recipe → env → OnPolicyRunner → run folder.

The loop is rsl-rl's `OnPolicyRunner.learn` unrolled one iteration at a time (same calls:
`alg.act`, `env.step`, `alg.process_env_step`, `alg.compute_returns`, `alg.update`, the
runner's logger for TensorBoard), so that we can report progress, write metrics.jsonl, switch
phases (inside the env, by total step count, without restarting the runner), and checkpoint
on Ctrl-C. A checkpoint holds the runner state plus the env state and every RNG state at an
iteration boundary, so `--resume` continues exactly as an uninterrupted run would.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner

from tscli.env.reach_env import ReachEnv
from tscli.errors import RegistryError, TaskspaceError
from tscli.recipe.dump import dump_recipe, recipe_to_dict
from tscli.recipe.rsl_rl_config import to_rsl_rl_config
from tscli.recipe.schema import Recipe
from tscli.robots.registry import discover
from tscli.train.export import export_policy
from tscli.train.resume import ResumePoint, remove_partial_writes, resume_point, trim_metrics
from tscli.train.run_folder import (
    CHECKPOINT_DIR,
    LATEST_CHECKPOINT,
    METRICS_FILE,
    RECIPE_FILE,
    RUN_FILE,
    atomic_torch_save,
    atomic_write_text,
    new_run_dir,
    provenance,
    write_json,
)

ProgressCallback = Callable[[dict], None]


@dataclass
class TrainResult:
    """What a finished (or interrupted) run produced."""

    run_dir: Path
    iterations: int
    total_steps: int
    wall_time_s: float
    interrupted: bool
    final_metrics: dict


def scheduled_learning_rate(recipe: Recipe, iteration: int) -> float | None:
    """The "linear" schedule's rate for 0-based `iteration` (None for rsl-rl's own schedules)."""
    ppo = recipe.ppo
    if ppo.schedule != "linear":
        return None
    frac = iteration / max(1, recipe.num_iterations - 1)
    return ppo.learning_rate + (ppo.final_learning_rate - ppo.learning_rate) * min(1.0, frac)


def _set_learning_rate(runner: OnPolicyRunner, lr: float) -> None:
    runner.alg.learning_rate = lr
    for group in runner.alg.optimizer.param_groups:
        group["lr"] = lr


def seed_everything(seed: int) -> None:
    """rsl-rl seeds nothing: seed Python, numpy and torch before anything is built."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def build_env(recipe: Recipe, robot_path=(), source: str = "the recipe") -> ReachEnv:
    """The env of a recipe, robots resolved through the registry.

    Raises:
        TaskspaceError: a robot of `env.robots` is not registered (naming `source` and the key).
    """
    registry = discover(robot_path)
    try:
        packs = [registry.get(robot_id) for robot_id in recipe.env.robots]
    except RegistryError as exc:
        raise TaskspaceError(f"{source}: env.robots: {exc}") from None
    recipe.env.seed = recipe.run.seed
    return ReachEnv(recipe.env, packs, device=recipe.run.device)


def check_device(device: str, source: str = "the recipe") -> None:
    """Raise a one-line TaskspaceError when `run.device` names a device this torch build cannot use."""
    if not device.startswith("cuda"):
        return
    if not torch.cuda.is_available():
        raise TaskspaceError(f"{source}: run.device = {device!r}, and this torch build has no usable CUDA device "
                             f"(torch {torch.__version__}, cuda {torch.version.cuda or 'none'}); fix: --set run.device=cpu, "
                             "or install a CUDA build of torch on a machine with an NVIDIA GPU")
    index = int(device.split(":")[1]) if ":" in device else 0
    if index >= torch.cuda.device_count():
        raise TaskspaceError(f"{source}: run.device = {device!r}, and this machine has {torch.cuda.device_count()} "
                             f"CUDA device(s); fix: use cuda:0 .. cuda:{torch.cuda.device_count() - 1}")


ENV_BYTES_PER_ENV = 64 * 1024
"""Resident memory one env of the reach env takes (robot state, scene, IK and collision buffers):
the resident-set growth per env between a 512- and a 4096-env env of recipes/best.toml (~37 kB),
rounded up."""


def check_memory(recipe: Recipe, source: str = "the recipe") -> None:
    """Raise a one-line TaskspaceError when the env and rollout buffer cannot fit in available memory.

    The estimate is ENV_BYTES_PER_ENV per env plus rsl-rl's rollout storage (float32 observations
    for actor and critic, actions, means, stds, rewards, values, returns, log-probs per sample).
    """
    available = _available_memory()
    if available is None:
        return
    obs_guess = 512  # more than any recipe's observation today (61 + 11 K floats)
    per_sample = 4 * (2 * obs_guess + 3 * 6 + 8)
    need = recipe.env.num_envs * (ENV_BYTES_PER_ENV + recipe.ppo.num_steps_per_env * per_sample)
    if need > available:
        raise TaskspaceError(
            f"{source}: env.num_envs = {recipe.env.num_envs} with ppo.num_steps_per_env = "
            f"{recipe.ppo.num_steps_per_env} needs ~{need / 2**30:.1f} GiB, and this machine has "
            f"{available / 2**30:.1f} GiB available; fix: lower env.num_envs (or ppo.num_steps_per_env)")


def _available_memory() -> int | None:
    """MemAvailable from /proc/meminfo in bytes (None where it cannot be read)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _rng_state() -> dict:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def _set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def _snapshot(runner: OnPolicyRunner, env: ReachEnv, iteration: int, recipe: dict) -> dict:
    """Runner + env + RNG state and the resolved recipe at an iteration boundary (deep copies)."""
    saved = runner.alg.save()
    saved = torch.load(_to_buffer(saved), weights_only=False)  # deep copy of nested state dicts
    saved["iter"] = iteration
    saved["infos"] = {"taskspace": {"env": env.state_dict(), "rng": _rng_state(), "iteration": iteration,
                                    "recipe": recipe}}
    return saved


def _to_buffer(obj) -> io.BytesIO:
    buf = io.BytesIO()
    torch.save(obj, buf)
    buf.seek(0)
    return buf


def _iteration_record(iteration: int, env: ReachEnv, metrics: dict, fps: float, collect_s: float,
                      learn_s: float, losses: dict, lr: float) -> dict:
    robots = list(metrics.values())
    def mean(key):
        vals = [m[key] for m in robots]
        return float(np.mean(vals)) if vals else None
    return {
        "iteration": iteration, "steps": env.total_steps, "phase": env.cfg.phases[env.phase_index].name,
        "fps": fps, "collect_s": collect_s, "learn_s": learn_s, "learning_rate": lr,
        "reward": mean("return"), "episode_length": mean("episode_length"), "success_rate": mean("success_rate"),
        "final_distance_m": mean("final_distance_m"), "final_angle_deg": mean("final_angle_deg"),
        "collision_rate": mean("collision_rate"), "self_collision_rate": mean("self_collision_rate"),
        "ik_failure_rate": mean("ik_failure_rate"), "workspace_violation_rate": mean("workspace_violation_rate"),
        "losses": {k: float(v) for k, v in losses.items()}, "robots": metrics,
    }


def train_run(recipe: Recipe, recipe_path: Path | None = None, name: str | None = None,
              resume: Path | ResumePoint | None = None,
              on_progress: ProgressCallback | None = None, robot_path=(), max_iterations: int | None = None
              ) -> TrainResult:
    """Train `recipe`; write the run folder; return where it is and how it ended.

    Args:
        resume: a run folder with `checkpoints/latest.pt` (or its checked `ResumePoint`): continue it
            with its own recipe, after `resume_point`'s checks.
        on_progress: called after each iteration with a dict (step, total_steps, fps, success_rate,
            final_distance_m, final_angle_deg, phase, iteration, iterations).
        max_iterations: stop after this many iterations of this call (tests; the run stays resumable).
    """
    resume_dir = resume.run_dir if isinstance(resume, ResumePoint) else resume
    source = str(Path(resume_dir) / RECIPE_FILE) if resume_dir is not None else str(recipe_path or "the recipe")
    check_device(recipe.run.device, source)
    if isinstance(resume, ResumePoint):
        point = resume
    else:
        point = resume_point(Path(resume), recipe) if resume is not None else None
    check_memory(recipe, source)
    if recipe.run.torch_threads > 0:
        torch.set_num_threads(recipe.run.torch_threads)
    seed_everything(recipe.run.seed)
    env = build_env(recipe, robot_path, source)
    if point is not None:
        run_dir = point.run_dir
        info = point.info
        remove_partial_writes(run_dir)
        trim_metrics(run_dir / METRICS_FILE, point.iteration)
    else:
        run_dir = new_run_dir(Path(recipe.run.output_dir), name or recipe.run.name or
                              (recipe_path.stem if recipe_path else "run"))
        atomic_write_text(run_dir / RECIPE_FILE, dump_recipe(recipe, header=f"resolved from {recipe_path}"))
        info = provenance(recipe.run.seed)
        info.update({"recipe": str(recipe_path) if recipe_path else None, "status": "running",
                     "total_steps": recipe.total_steps, "num_envs": recipe.env.num_envs,
                     "robots": list(recipe.env.robots), "wall_time_s": 0.0})
        write_json(run_dir / RUN_FILE, info)

    cfg = to_rsl_rl_config(recipe)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(env, cfg, log_dir=str(run_dir / "tensorboard"), device=recipe.run.device)
        runner.logger.init_logging_writer()
    start_iteration = 0
    if point is not None:
        try:
            runner.alg.load(point.state, None, strict=True)
        except (RuntimeError, KeyError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise TaskspaceError(
                f"{source}: the checkpoint's networks do not fit this recipe ({first}); the network sizes "
                "(ppo.actor_hidden_dims, ppo.critic_hidden_dims) or the observations (env.*) were changed; fix: "
                "put them back to resume, or start a new run from the edited recipe") from None
        extra = point.state["infos"]["taskspace"]
        env.load_state_dict(extra["env"])
        _set_rng_state(extra["rng"])
        start_iteration = point.iteration
    recipe_dict = recipe_to_dict(recipe)
    total_iterations = recipe.num_iterations
    stop_at = total_iterations if max_iterations is None else min(total_iterations, start_iteration + max_iterations)
    wall_before = float(info.get("wall_time_s", 0.0))
    started = time.time()
    interrupted = False
    last_metrics: dict = {}
    iteration = start_iteration
    snapshot = _snapshot(runner, env, iteration, recipe_dict)
    obs = env.get_observations()
    runner.alg.train_mode()
    save_interval = max(1, recipe.ppo.save_interval)
    try:
        while iteration < stop_at:
            t0 = time.time()
            with torch.inference_mode():
                for _ in range(recipe.ppo.num_steps_per_env):
                    actions = runner.alg.act(obs)
                    obs, rewards, dones, extras = env.step(actions)
                    runner.alg.process_env_step(obs, rewards, dones, extras)
                    runner.logger.process_env_step(rewards, dones, extras, None)
                collect_s = time.time() - t0
                runner.alg.compute_returns(obs)
            t1 = time.time()
            lr = scheduled_learning_rate(recipe, iteration)
            if lr is not None:
                _set_learning_rate(runner, lr)
            losses = runner.alg.update()
            learn_s = time.time() - t1
            runner.current_learning_iteration = iteration
            with contextlib.redirect_stdout(io.StringIO()):
                runner.logger.log(it=iteration, start_it=start_iteration, total_it=total_iterations,
                                  collect_time=collect_s, learn_time=learn_s, loss_dict=losses,
                                  learning_rate=runner.alg.learning_rate,
                                  action_std=runner.alg.get_policy().output_std, rnd_weight=None)
            iteration += 1
            metrics = env.metrics.drain()
            last_metrics = metrics or last_metrics
            fps = recipe.steps_per_iteration / max(collect_s + learn_s, 1e-9)
            record = _iteration_record(iteration, env, metrics, fps, collect_s, learn_s, losses,
                                       runner.alg.learning_rate)
            with open(run_dir / METRICS_FILE, "a") as fh:
                fh.write(json.dumps(record) + "\n")
            obs = env.get_observations()
            snapshot = _snapshot(runner, env, iteration, recipe_dict)
            if iteration % save_interval == 0 or iteration == stop_at:
                atomic_torch_save(snapshot, run_dir / CHECKPOINT_DIR / f"model_{iteration}.pt")
                atomic_torch_save(snapshot, run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT)
            if on_progress:
                on_progress({**{k: record[k] for k in ("fps", "success_rate", "final_distance_m", "final_angle_deg",
                                                       "phase", "iteration")},
                             "step": env.total_steps, "total_steps": recipe.total_steps,
                             "iterations": total_iterations})
    except KeyboardInterrupt:
        interrupted = True
        atomic_torch_save(snapshot, run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT)
        iteration = snapshot["iter"]
    except Exception as exc:
        info.update({"status": "failed", "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
                     "wall_time_s": wall_before + time.time() - started})
        write_json(run_dir / RUN_FILE, info)
        raise
    wall = wall_before + time.time() - started
    finished = iteration >= total_iterations
    if finished:
        runner.alg.eval_mode()
        export_policy(runner, env, run_dir)
    runner.logger.stop_logging_writer() if runner.logger.writer is not None else None
    info.update({"status": "finished" if finished else ("interrupted" if interrupted else "paused"),
                 "wall_time_s": wall, "iterations": iteration, "steps": iteration * recipe.steps_per_iteration,
                 "final_metrics": last_metrics})
    write_json(run_dir / RUN_FILE, info)
    return TrainResult(run_dir, iteration, iteration * recipe.steps_per_iteration, wall, interrupted, last_metrics)
