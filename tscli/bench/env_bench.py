"""`taskspace bench env`: end-to-end env steps/s and the time share of each stage.

What is timed: policy inference (an rsl-rl-sized MLP actor, 256×256 by default), then
`ReachEnv.step` (action scaling, IK, feasibility, the PyBullet cross-check of
`verify_with_pybullet` envs when set, reward/termination, resets, observation), with resets
drawn from the pre-sampled pools as in training. No PPO update.

Two baselines, each measured in the same run, each a per-env Python loop over one PyBullet world:
- minimal (`tscli.bench.naive_baseline`; `baseline_steps_per_s`, `speedup_vs_baseline`,
  `baseline_stage_ms`): per env `getLinkState`, a random action, `calculateInverseKinematics`,
  `setJointMotorControlArray`; one `stepSimulation`; per env `getContactPoints`. It does much
  less than our step (no policy, no self/tool collision, no workspace or joint-limit check, no
  observation, no reward), so its ratio is not like-for-like;
- matched work (`tscli.bench.matched_baseline`; `matched_baseline_steps_per_s`,
  `speedup_vs_matched_baseline`, `matched_baseline_stage_ms`): our step's job done naively per
  env: numpy observation (with `getClosestPoints` obstacle features), this bench's MLP on a
  (1, D) vector, the same IK, `resetJointState` (kinematic mode), `performCollisionDetection`,
  obstacle / floor / self / tool contact queries, workspace and joint-limit checks, reward.
  It leaves out episode resets, so it is still a lower bound of our work.
"""

from __future__ import annotations

import time

import torch

from tscli.bench.policy import bench_policy
from tscli.env.config import EnvConfig, PhaseConfig
from tscli.env.reach_env import ReachEnv
from tscli.robots.registry import discover


BYTES_PER_ENV = 5 * 2**18
"""Peak memory one env of this benchmark takes (1.25 MiB): the batched env and one robot, with its
meshes, in each of the two PyBullet baselines' worlds (the peak resident-set growth per env between
64 and 256 envs was ~1.0 MB; rounded up)."""


def check_env_count(num_envs: int) -> None:
    """TaskspaceError (one line) when `num_envs` is above training's env bound or cannot fit in the
    available memory (`tscli.train.trainer.check_memory_need`), before anything is allocated."""
    from tscli.errors import TaskspaceError
    from tscli.recipe.validate import NUM_ENVS_MAX
    from tscli.train.trainer import check_memory_need

    if num_envs > NUM_ENVS_MAX:
        raise TaskspaceError(f"--envs {num_envs}: more than {NUM_ENVS_MAX} envs (the most env.num_envs of a "
                             f"recipe may ask for); fix: measure at most {NUM_ENVS_MAX}")
    check_memory_need(num_envs * BYTES_PER_ENV, f"--envs {num_envs}", "lower --envs")


def default_threads(num_envs: int) -> int:
    """Torch threads: 1 at every batch size (docs/benchmarks.md says why); `--threads` overrides it."""
    return 1


def bench_env(num_envs: int = 25, steps: int = 200, robots: list[str] | None = None, threads: int | None = None,
              verify: int = 0, baseline_steps: int = 50, seed: int = 0, robot_path=()) -> dict:
    """Measure steps/s of the batched env (+ policy inference) and of the two naive baselines
    (`check_env_count` first)."""
    check_env_count(num_envs)
    threads = threads or default_threads(num_envs)
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        registry = discover(robot_path)
        cfg = EnvConfig(num_envs=num_envs, seed=seed, verify_with_pybullet=verify,
                        phases=[PhaseConfig("fine", 0.05, 10.0, 10**12)])
        if robots:
            cfg.robots = list(robots)
        packs = [registry.get(r) for r in cfg.robots]
        env = ReachEnv(cfg, packs)
        policy = bench_policy(env.get_observations()["policy"].shape[1])
        obs = env.get_observations()
        with torch.inference_mode():
            for _ in range(10):  # warm-up: first calls allocate
                obs, *_ = env.step(policy(obs["policy"]))
            env.times.enabled = True
            env.times.reset()
            inference = 0.0
            start = time.perf_counter()
            for _ in range(steps):
                t = time.perf_counter()
                action = policy(obs["policy"]) + 0.3 * torch.randn(num_envs, 6)
                inference += time.perf_counter() - t
                obs, *_ = env.step(action)
            wall = time.perf_counter() - start
        stage_ms = {"policy": 1000 * inference / steps}
        stage_ms.update({name: 1000 * sec / steps for name, sec in env.times.seconds.items()})
        accounted = sum(stage_ms.values())
        stage_ms["other"] = max(0.0, 1000 * wall / steps - accounted)
        from tscli.bench.matched_baseline import run_matched_baseline
        from tscli.bench.naive_baseline import run_naive_baseline

        minimal = run_naive_baseline(packs, num_envs, baseline_steps, seed=seed)
        matched = run_matched_baseline(packs, num_envs, baseline_steps, policy=policy, seed=seed)
        baseline, matched_sps = minimal.steps_per_s, matched.steps_per_s
        steps_per_s = num_envs * steps / wall
        return {
            "envs": num_envs, "steps": steps, "threads": threads, "robots": cfg.robots,
            "steps_per_s": steps_per_s, "ms_per_step": 1000 * wall / steps,
            "baseline_steps_per_s": baseline, "speedup_vs_baseline": steps_per_s / baseline if baseline else None,
            "baseline_stage_ms": minimal.stage_ms,
            "matched_baseline_steps_per_s": matched_sps,
            "speedup_vs_matched_baseline": steps_per_s / matched_sps if matched_sps else None,
            "matched_baseline_stage_ms": matched.stage_ms,
            "stage_ms": stage_ms, "verify_with_pybullet": verify,
        }
    finally:
        torch.set_num_threads(previous)
