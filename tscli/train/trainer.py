"""Train a recipe with rsl-rl's PPO: recipe → env → OnPolicyRunner → run folder.

The training loop is rsl-rl's own `OnPolicyRunner.learn`, run by `TaskspaceRunner`
(tscli/train/runner.py), which after each iteration writes metrics.jsonl and the checkpoints,
sets the "linear" learning rate and reports progress; phases switch inside the env by total
step count. A checkpoint holds the runner state plus the env state and every RNG state at an
iteration boundary, so `--resume` continues exactly as an uninterrupted run would; Ctrl-C writes
the last boundary as `latest.pt`.
"""

from __future__ import annotations

import random
import shutil
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from tscli.env.reach_env import ReachEnv
from tscli.errors import RegistryError, TaskspaceError
from tscli.recipe.dump import dump_recipe
from tscli.recipe.schema import Recipe
from tscli.robots.registry import discover
from tscli.train.export import export_policy
from tscli.train.resume import ResumePoint, last_logged_metrics, remove_partial_writes, resume_point, trim_metrics
from tscli.train.run_folder import (
    CHECKPOINT_DIR,
    LATEST_CHECKPOINT,
    METRICS_FILE,
    RECIPE_FILE,
    RUN_FILE,
    atomic_torch_save,
    atomic_write_bytes,
    atomic_write_text,
    check_output_dir,
    new_run_dir,
    provenance,
    write_json,
)
from tscli.train.interrupt import interrupt_handled, raise_if_interrupted, sticky_interrupt
from tscli.train.distributed import leave_process_group, rank_device, rank_seed, ranks_from_env
from tscli.train.runner import ProgressCallback, TaskspaceRunner, scheduled_learning_rate, set_rng_state

__all__ = ["TrainResult", "build_env", "check_device", "check_memory", "check_memory_need",
           "check_run_folder_writable", "scheduled_learning_rate", "seed_everything", "train_run"]


@dataclass
class TrainResult:
    """What a finished (or interrupted) run produced (run_dir None on a torchrun rank > 0)."""

    run_dir: Path | None
    iterations: int
    total_steps: int
    wall_time_s: float
    interrupted: bool
    final_metrics: dict


def seed_everything(seed: int) -> None:
    """rsl-rl seeds nothing: seed Python, numpy and torch before anything is built."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def build_env(recipe: Recipe, robot_path=(), source: str = "the recipe", seed: int | None = None) -> ReachEnv:
    """The env of a recipe, robots resolved through the registry, seeded with `seed` (default run.seed).

    Raises:
        TaskspaceError: a robot of `env.robots` is not registered (naming `source` and the key).
    """
    registry = discover(robot_path)
    try:
        packs = [registry.get(robot_id) for robot_id in recipe.env.robots]
    except RegistryError as exc:
        raise TaskspaceError(f"{source}: env.robots: {exc}") from None
    recipe.env.seed = recipe.run.seed if seed is None else seed
    # the env's batched kernels run on the CPU; run.device places the networks (rsl-rl moves the
    # observations there and the actions back)
    return ReachEnv(recipe.env, packs, device="cpu")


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
    obs_guess = 512  # more than any recipe's observation today (61 + 11 K floats)
    per_sample = 4 * (2 * obs_guess + 3 * 6 + 8)
    need = recipe.env.num_envs * (ENV_BYTES_PER_ENV + recipe.ppo.num_steps_per_env * per_sample)
    check_memory_need(need, f"{source}: env.num_envs = {recipe.env.num_envs} with ppo.num_steps_per_env = "
                            f"{recipe.ppo.num_steps_per_env}", "lower env.num_envs (or ppo.num_steps_per_env)")


def check_memory_need(need: int, what: str, fix: str) -> None:
    """Raise a one-line TaskspaceError "<what> needs ~X GiB, and this machine has Y GiB available;
    fix: <fix>" when `need` bytes exceed the available memory (nothing where it cannot be read)."""
    available = _available_memory()
    if available is not None and need > available:
        raise TaskspaceError(f"{what} needs ~{need / 2**30:.1f} GiB, and this machine has "
                             f"{available / 2**30:.1f} GiB available; fix: {fix}")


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


def check_run_folder_writable(recipe: Recipe, point: ResumePoint | None, source: str = "the recipe") -> None:
    """Raise a one-line TaskspaceError when the run folder cannot be written: `run.output_dir` for
    a new run (a file in the way, no write permission), the run folder itself for a resumed one."""
    from tscli.output_paths import check_writable_folder

    if point is None:
        check_output_dir(recipe.run.output_dir, source)
    else:
        check_writable_folder(point.run_dir, f"--resume {point.run_dir}",
                              "make it writable, or copy it to a folder you can write in and resume the copy")


def read_init_checkpoint(path: Path, source: str) -> dict:
    """The state of the rsl-rl checkpoint `path` that `run.init_checkpoint` names; TaskspaceError
    (one line) when it is missing or is not a checkpoint with an actor and a critic."""
    where = f"{source}: run.init_checkpoint = {str(path)!r}"
    if not path.is_file():
        raise TaskspaceError(f"{where} is not a file; fix: name a checkpoint, e.g. RUN/checkpoints/latest.pt")
    try:
        with warnings.catch_warnings():  # a TorchScript file: torch.load warns before it loads it
            warnings.simplefilter("ignore")
            state = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as exc:  # pickle, zip and torch errors alike
        raise TaskspaceError(f"{where} cannot be read as a checkpoint ({type(exc).__name__}); fix: name an rsl-rl "
                             "checkpoint written by taskspace train (RUN/checkpoints/model_<i>.pt)") from None
    if not isinstance(state, dict) or "actor_state_dict" not in state or "critic_state_dict" not in state:
        raise TaskspaceError(f"{where} holds no actor and critic; fix: name an rsl-rl checkpoint "
                             "(RUN/checkpoints/model_<i>.pt), not a TorchScript export")
    return state


def load_networks(runner: TaskspaceRunner, state: dict, load_cfg: dict | None, what: str, fix: str) -> None:
    """`runner.alg.load(state, load_cfg)` (strict); where the networks differ from the recipe's, a
    one-line TaskspaceError "<what> do not fit this recipe (<first difference>); <fix>"."""
    try:
        runner.alg.load(state, load_cfg, strict=True)
    except (RuntimeError, KeyError):
        raise TaskspaceError(f"{what} do not fit this recipe ({_first_difference(runner, state)}); {fix}") from None


def _first_difference(runner: TaskspaceRunner, state: dict) -> str:
    """The first parameter whose shape (or presence) differs between the checkpoint and the runner's
    networks, e.g. "actor mlp.0.weight: (128, 117) there, (128, 57) here"."""
    for name, net in (("actor", runner.alg.get_policy()), ("critic", runner.alg._raw_critic)):
        theirs, ours = state[f"{name}_state_dict"], net.state_dict()
        for key in sorted(set(theirs) | set(ours)):
            a, b = theirs.get(key), ours.get(key)
            if a is None or b is None or tuple(a.shape) != tuple(b.shape):
                there = tuple(a.shape) if a is not None else "missing"
                here = tuple(b.shape) if b is not None else "missing"
                return f"{name} {key}: {there} there, {here} here"
    return "the parameters differ"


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

    A KeyboardInterrupt during training writes the last iteration boundary as `latest.pt` and ends
    the run "interrupted"; any other exception marks run.json "failed" and propagates. A SIGINT
    that other code swallowed (`tscli.train.interrupt`) still stops the run: once the env is built
    (before the run folder is created: KeyboardInterrupt), after the iteration it landed in
    ("interrupted"), or after the export (KeyboardInterrupt, run.json still "running":
    `--resume` finishes it).

    Under torchrun (WORLD_SIZE > 1) every rank trains its own envs through rsl-rl's distributed
    PPO and rank 0 alone writes the run folder (`tscli.train.distributed`); a resumed job restores
    rank 0's envs from the checkpoint and starts the other ranks' envs afresh.
    """
    with sticky_interrupt():
        return _train_run(recipe, recipe_path, name, resume, on_progress, robot_path, max_iterations)


def _open_run_folder(recipe: Recipe, recipe_path: Path | None, name: str | None, point: ResumePoint | None,
                     ranks) -> tuple[Path | None, dict]:
    """The run folder and its run.json record: the resumed run's (partial writes removed, metrics
    trimmed to the checkpoint, latest.pt the checkpoint it continues from), a new one with the
    resolved recipe, or none on a torchrun rank > 0 (it trains its own envs and writes nothing)."""
    if not ranks.main:
        return None, {}
    if point is not None:
        run_dir = point.run_dir
        remove_partial_writes(run_dir)
        trim_metrics(run_dir / METRICS_FILE, point.iteration)
        if point.source.name != LATEST_CHECKPOINT:  # latest.pt is the checkpoint the run continues from
            atomic_write_bytes(run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT, point.source.read_bytes())
        return run_dir, point.info
    run_dir = new_run_dir(Path(recipe.run.output_dir), name or recipe.run.name or
                          (recipe_path.stem if recipe_path else "run"))
    atomic_write_text(run_dir / RECIPE_FILE, dump_recipe(recipe, header=f"resolved from {recipe_path}"))
    info = provenance(recipe.run.seed)
    info.update({"recipe": str(recipe_path) if recipe_path else None, "status": "running",
                 "total_steps": recipe.total_steps, "num_envs": recipe.env.num_envs,
                 "robots": list(recipe.env.robots), "wall_time_s": 0.0})
    if ranks.distributed:
        info.update({"world_size": ranks.world_size,
                     "rank_seeds": [rank_seed(recipe.run.seed, r) for r in range(ranks.world_size)]})
    write_json(run_dir / RUN_FILE, info)
    return run_dir, info


def _load_start(runner: TaskspaceRunner, env, point: ResumePoint | None, ranks, run_dir: Path | None,
                init_state: dict | None, init_path: Path | None, source: str) -> int:
    """Load what the run starts from into `runner` and `env`, and return its first iteration: the
    networks of `run.init_checkpoint` (actor and critic only, the optimizer fresh; a new run folder
    is removed when they do not fit), or everything of the resumed checkpoint (rank 0's envs and
    random state; the other ranks take its step count only)."""
    start_iteration = 0
    if init_state is not None:  # the actor and critic only: the optimizer stays fresh
        try:
            load_networks(runner, init_state, {"actor": True, "critic": True},
                          f"{source}: run.init_checkpoint = {str(init_path)!r}: its networks",
                          "fix: use the network sizes (ppo.actor_hidden_dims, ppo.critic_hidden_dims) and the "
                          "observations of the run it comes from")
        except TaskspaceError:
            if run_dir is not None:  # nothing trained: the new run folder holds only its recipe and run.json
                shutil.rmtree(run_dir, ignore_errors=True)
            raise
    if point is not None:
        load_networks(runner, point.state, None, f"{source}: the checkpoint's networks",
                      "the network sizes (ppo.actor_hidden_dims, ppo.critic_hidden_dims) or the observations "
                      "(env.*) were changed; fix: put them back to resume, or start a new run from the edited recipe")
        extra = point.state["infos"]["taskspace"]
        if ranks.main:  # the checkpoint holds rank 0's envs; the other ranks go on with fresh scenes
            env.load_state_dict(extra["env"])
            set_rng_state(extra["rng"])
        else:
            env.total_steps = int(extra["env"]["total_steps"])  # the same phase as rank 0
        start_iteration = point.iteration
        if run_dir is not None:  # the final metrics of a run resumed at its last iteration (killed in its export)
            runner.last_metrics = last_logged_metrics(run_dir / METRICS_FILE, point.iteration)
    return start_iteration


def _train_run(recipe: Recipe, recipe_path: Path | None, name: str | None, resume: Path | ResumePoint | None,
               on_progress: ProgressCallback | None, robot_path, max_iterations: int | None) -> TrainResult:
    resume_dir = resume.run_dir if isinstance(resume, ResumePoint) else resume
    source = str(Path(resume_dir) / RECIPE_FILE) if resume_dir is not None else str(recipe_path or "the recipe")
    check_device(recipe.run.device, source)
    if isinstance(resume, ResumePoint):
        point = resume
    else:
        point = resume_point(Path(resume), recipe) if resume is not None else None
    check_memory(recipe, source)
    ranks = ranks_from_env()
    if ranks.main:
        check_run_folder_writable(recipe, point, source)
    init_path = Path(recipe.run.init_checkpoint) if point is None and recipe.run.init_checkpoint else None
    init_state = read_init_checkpoint(init_path, source) if init_path is not None else None
    if recipe.run.torch_threads > 0:
        torch.set_num_threads(recipe.run.torch_threads)
    seed = rank_seed(recipe.run.seed, ranks.rank)
    seed_everything(seed)
    env = build_env(recipe, robot_path, source, seed)
    raise_if_interrupted()  # a SIGINT swallowed while the env was built (trimesh's imports catch BaseException)
    run_dir, info = _open_run_folder(recipe, recipe_path, name, point, ranks)

    runner = TaskspaceRunner(env, recipe, run_dir, on_progress if ranks.main else None,
                             device=rank_device(recipe.run.device, ranks))
    start_iteration = _load_start(runner, env, point, ranks, run_dir, init_state, init_path, source)
    total_iterations = recipe.num_iterations
    stop_at = total_iterations if max_iterations is None else min(total_iterations, start_iteration + max_iterations)
    wall_before = float(info.get("wall_time_s", 0.0))
    started = time.time()
    interrupted = False
    try:
        iteration = runner.train(start_iteration, stop_at)
    except KeyboardInterrupt:
        interrupt_handled()
        interrupted = True
        if run_dir is not None:
            atomic_torch_save(runner.snapshot, run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT)
        iteration = runner.snapshot["iter"]
    except Exception as exc:
        if run_dir is not None:
            info.update({"status": "failed", "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
                         "wall_time_s": wall_before + time.time() - started})
            write_json(run_dir / RUN_FILE, info)
        raise
    finally:
        runner.close_writer()
        if ranks.distributed:
            leave_process_group()
    wall = wall_before + time.time() - started
    if run_dir is None:
        return TrainResult(None, iteration, iteration * recipe.steps_per_iteration, wall, interrupted, runner.last_metrics)
    last_metrics = runner.last_metrics
    finished = iteration >= total_iterations
    if finished:
        runner.alg.eval_mode()
        export_policy(runner, env, run_dir)
        raise_if_interrupted()  # swallowed during the export: the run is left to `--resume`, as if killed there
    info.update({"status": "finished" if finished else ("interrupted" if interrupted else "paused"),
                 "wall_time_s": wall, "iterations": iteration, "steps": iteration * recipe.steps_per_iteration,
                 "final_metrics": last_metrics})
    write_json(run_dir / RUN_FILE, info)
    return TrainResult(run_dir, iteration, iteration * recipe.steps_per_iteration, wall, interrupted, last_metrics)
