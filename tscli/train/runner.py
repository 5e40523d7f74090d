"""rsl-rl's `OnPolicyRunner`, with the run folder's per-iteration work hooked into its own `learn()`.

`OnPolicyRunner.learn` does the rollouts, the NaN/Inf check of env outputs, the PPO updates and the
TensorBoard logging, and calls `self.logger.log(...)` once after each iteration's update.
`TaskspaceRunner` wraps that call; after each iteration it

- appends the iteration's line to metrics.jsonl (the env's finished-episode metrics, drained),
- takes the iteration-boundary snapshot `--resume` continues from (`snapshot`: runner, env and RNG
  state plus the resolved recipe),
- writes it as `checkpoints/model_<N>.pt` and `latest.pt` every `ppo.save_interval` iterations and
  after the last iteration of the call (N counts iterations done, from 1),
- sets the "linear" learning rate of the next iteration,
- reports progress, and
- stops the run (KeyboardInterrupt) when a SIGINT arrived during the iteration and was swallowed
  by the code it landed in (`tscli.train.interrupt`).

Under torchrun (`tscli.train.distributed`) only rank 0 does the writing and reporting; on the
CPU the runner joins the job over gloo where rsl-rl would initialise NCCL.

rsl-rl's own checkpoints (`save`) are not written and its console prints are silenced.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner

from tscli.env.reach_env import ReachEnv
from tscli.recipe.dump import recipe_to_dict
from tscli.recipe.rsl_rl_config import to_rsl_rl_config
from tscli.recipe.schema import Recipe
from tscli.train.interrupt import raise_if_interrupted
from tscli.train.run_folder import CHECKPOINT_DIR, LATEST_CHECKPOINT, METRICS_FILE, atomic_torch_save
from tscli.train.vec_env import RslRlVecEnv

ProgressCallback = Callable[[dict], None]


def scheduled_learning_rate(recipe: Recipe, iteration: int) -> float | None:
    """The "linear" schedule's rate for 0-based `iteration` (None for rsl-rl's own schedules)."""
    ppo = recipe.ppo
    if ppo.schedule != "linear":
        return None
    frac = iteration / max(1, recipe.num_iterations - 1)
    return ppo.learning_rate + (ppo.final_learning_rate - ppo.learning_rate) * min(1.0, frac)


def rng_state() -> dict:
    """The torch, numpy and Python RNG states."""
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def set_rng_state(state: dict) -> None:
    """Restore an `rng_state()`."""
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def _quietly(fn, *args, **kwargs):
    """Call `fn` with stdout discarded (rsl-rl prints its iteration log and git-diff paths)."""
    with contextlib.redirect_stdout(io.StringIO()):
        return fn(*args, **kwargs)


def scale_rotation_noise(actor, scale: float) -> None:
    """Multiply the initial std of the actor's three rotation actions (droll, dpitch, dyaw: entries
    3..5 of its learned (6,) `std_param`) by `scale` (`ppo.init_noise_std_rotation_scale`); 1
    leaves the actor as rsl-rl built it. A resumed run then loads its learned std over it."""
    if scale == 1.0:
        return
    with torch.no_grad():
        actor.distribution.std_param[3:] *= scale


class TaskspaceRunner(OnPolicyRunner):
    """An `OnPolicyRunner` for a recipe whose `learn()` writes the run folder after each iteration.

    Attributes:
        snapshot: the latest iteration-boundary snapshot (what Ctrl-C writes as `latest.pt`).
        last_metrics: the per-robot metrics of the last iteration that finished episodes.
    """

    def __init__(self, env: ReachEnv, recipe: Recipe, run_dir: Path | None, on_progress: ProgressCallback | None = None,
                 device: str | None = None):
        """Args:
            run_dir: the run folder; None on the ranks > 0 of a torchrun job, which write nothing.
            device: the networks' device (default `run.device`; a torchrun rank's `rank_device`).
        """
        _quietly(super().__init__, RslRlVecEnv(env), to_rsl_rl_config(recipe),
                 log_dir=str(run_dir / "tensorboard") if run_dir is not None else None,
                 device=device or recipe.run.device)
        scale_rotation_noise(self.alg.actor, recipe.ppo.init_noise_std_rotation_scale)
        self.recipe = recipe
        self.recipe_dict = recipe_to_dict(recipe)
        self.run_dir = run_dir
        self.on_progress = on_progress
        self.stop_at = 0
        self.snapshot: dict = {}
        self.last_metrics: dict = {}
        rsl_log, rsl_init_writer = self.logger.log, self.logger.init_logging_writer
        self.logger.log = lambda **kwargs: self._after_iteration(rsl_log, kwargs)
        self.logger.init_logging_writer = lambda: _quietly(rsl_init_writer)

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's multi-GPU set-up (NCCL, one GPU per rank); on the CPU under torchrun the same
        distributed PPO over gloo (`tscli.train.distributed`)."""
        from tscli.train.distributed import init_cpu_process_group, ranks_from_env

        ranks = ranks_from_env()
        if not ranks.distributed or self.device.startswith("cuda"):
            super()._configure_multi_gpu()
            return
        init_cpu_process_group(ranks)
        self.gpu_world_size, self.is_distributed = ranks.world_size, True
        self.gpu_local_rank, self.gpu_global_rank = ranks.local_rank, ranks.rank
        self.cfg["multi_gpu"] = {"global_rank": ranks.rank, "local_rank": ranks.local_rank,
                                 "world_size": ranks.world_size}

    def train(self, start_iteration: int, stop_at: int) -> int:
        """Run rsl-rl's `learn()` from `start_iteration` iterations done up to `stop_at`; return iterations done.

        A KeyboardInterrupt or error propagates; `snapshot` then holds the last iteration boundary.
        """
        # learn() starts at current_learning_iteration; rsl-rl's load() sets it from a file, we resume from a ResumePoint
        self.current_learning_iteration = start_iteration
        self.stop_at = stop_at
        self.snapshot = self._take_snapshot(start_iteration)
        raise_if_interrupted()  # swallowed while the runner was built
        self._schedule_learning_rate(start_iteration)
        self.learn(max(0, stop_at - start_iteration))
        return self.snapshot["iter"]

    def save(self, path: str, infos: dict | None = None) -> None:
        """Write nothing: rsl-rl's save points (0-based, into the TensorBoard folder) are not the run folder's;
        `_after_iteration` writes the checkpoints."""

    def close_writer(self) -> None:
        """Flush and close the TensorBoard writer (rsl-rl's `stop_logging_writer` closes only its own writers)."""
        writer = self.logger.writer
        if writer is not None and hasattr(writer, "close"):
            writer.close()

    def _after_iteration(self, rsl_log, log_kwargs: dict) -> None:
        """rsl-rl's `logger.log` (quietly), then the run folder's work for the iteration just done."""
        _quietly(rsl_log, **log_kwargs)
        iteration = log_kwargs["it"] + 1  # rsl-rl passes the 0-based index; the run folder counts iterations done
        collect_s, learn_s = log_kwargs["collect_time"], log_kwargs["learn_time"]
        env = self.env
        metrics = env.metrics.drain()
        self.last_metrics = metrics or self.last_metrics
        if self.run_dir is None:  # a torchrun rank > 0: rank 0 writes the run folder
            self.snapshot = {"iter": iteration}
            self._schedule_learning_rate(iteration)
            raise_if_interrupted()
            return
        fps = self.recipe.steps_per_iteration / max(collect_s + learn_s, 1e-9)
        record = _iteration_record(iteration, env, metrics, fps, collect_s, learn_s, log_kwargs["loss_dict"],
                                   self.alg.learning_rate)
        with open(self.run_dir / METRICS_FILE, "a") as fh:
            fh.write(json.dumps(record) + "\n")
        self.snapshot = self._take_snapshot(iteration)
        if iteration % max(1, self.recipe.ppo.save_interval) == 0 or iteration == self.stop_at:
            atomic_torch_save(self.snapshot, self.run_dir / CHECKPOINT_DIR / f"model_{iteration}.pt")
            atomic_torch_save(self.snapshot, self.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT)
        self._schedule_learning_rate(iteration)
        if self.on_progress:
            self.on_progress({**{k: record[k] for k in ("fps", "success_rate", "final_distance_m", "final_angle_deg",
                                                        "phase", "iteration")},
                              "step": env.total_steps, "total_steps": self.recipe.total_steps,
                              "iterations": self.recipe.num_iterations})
        raise_if_interrupted()  # a SIGINT swallowed during the iteration: stop at its boundary

    def _schedule_learning_rate(self, iteration: int) -> None:
        """Set the "linear" schedule's rate for 0-based `iteration` (rsl-rl's own schedules: nothing)."""
        lr = scheduled_learning_rate(self.recipe, iteration)
        if lr is None:
            return
        self.alg.learning_rate = lr
        for group in self.alg.optimizer.param_groups:
            group["lr"] = lr

    def _take_snapshot(self, iteration: int) -> dict:
        """Runner + env + RNG state and the resolved recipe after `iteration` iterations (deep copies)."""
        buf = io.BytesIO()
        torch.save(self.alg.save(), buf)
        buf.seek(0)
        saved = torch.load(buf, weights_only=False)  # deep copy of nested state dicts
        saved["iter"] = iteration
        saved["infos"] = {"taskspace": {"env": self.env.state_dict(), "rng": rng_state(), "iteration": iteration,
                                        "recipe": self.recipe_dict}}
        return saved


def _iteration_record(iteration: int, env: ReachEnv, metrics: dict, fps: float, collect_s: float,
                      learn_s: float, losses: dict, lr: float) -> dict:
    """One line of metrics.jsonl: means over robots of the per-robot metrics, plus those metrics."""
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
