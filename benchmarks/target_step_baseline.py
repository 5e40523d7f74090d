"""What a plain task-space delta policy has to beat: the step at the target (no learning).

    python benchmarks/target_step_baseline.py [--recipe recipes/paper-faithful.toml]
                                              [--robot lrmate200id4s,crx10ia,gofa5]
                                              [--episodes 2000] [--seed 1000] [--set key=value ...]

A scripted policy that outputs its own `target_in_action_units` observation: the pose error in
units of the phase's step, clipped to [-1, 1] per axis, i.e. a full step along each axis until
the target is within one step, then the step onto it. Evaluated by `tscli.eval` under the
recipe's action term (`task_space_delta`: the executed step is that action) in exactly the env,
scenes (same seed, 500 envs × k episodes) and metrics of `taskspace eval --run RUN` for that
recipe, at the phase of its end. Compare its success with the policy's eval JSON of the same
recipe and seed. Prints one JSON object per robot.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from tscli.env.reach_env import ReachEnv
from tscli.errors import TaskspaceError
from tscli.policy.loaded import LoadedPolicy
from tscli.policy.recipe import eval_recipe, robot_env_config
from tscli.eval.results import evaluate
from tscli.eval.settings import EvalSettings
from tscli.robots.registry import get_pack

KEYS = ("success_rate", "collision_rate", "time_out_rate", "episode_length_mean")
TERM = "target_in_action_units"


def term_slice(recipe_path: Path, overrides: list[str], robot_id: str) -> slice:
    """Where `target_in_action_units` lies in the recipe's observation vector (its 6 columns)."""
    recipe = eval_recipe(recipe_path, overrides)
    env = ReachEnv(robot_env_config(recipe, robot_id, 1, 0), [get_pack(robot_id)])
    start = 0
    for name, fn in env.observation.terms:
        width = int(fn(env).shape[1])
        if name == TERM:
            return slice(start, start + width)
        start += width
    raise TaskspaceError(f"{recipe_path}: [observations] lacks {TERM}; fix: list it (the baseline copies it)")


def target_step_policy(recipe: Path, columns: slice) -> LoadedPolicy:
    """A deterministic policy whose action is its observation's `columns` (B, 6)."""
    return LoadedPolicy(module=lambda obs: obs[:, columns].clone(), observation_dim=None, action_dim=6,
                        source=Path("<target-step controller>"), kind="scripted", recipe_path=recipe)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recipe", type=Path, default=Path("recipes/paper-faithful.toml"))
    parser.add_argument("--robot", default="lrmate200id4s,crx10ia,gofa5")
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    torch.set_num_threads(1)
    robots = args.robot.split(",")
    settings = EvalSettings(episodes=args.episodes, seed=args.seed, overrides=list(args.overrides), record_episodes=0)
    policy = target_step_policy(args.recipe, term_slice(args.recipe, list(args.overrides), robots[0]))
    doc = evaluate(policy, robots, settings)
    for robot_id, m in doc["robots"].items():
        print(json.dumps({"robot": robot_id, "overrides": settings.overrides, **{k: m.get(k) for k in KEYS},
                          "final_distance_mean_m": m["final_distance_m"]["mean"],
                          "final_angle_mean_deg": m["final_angle_deg"]["mean"],
                          "phase": [m["max_translation_m"], m["max_rotation_deg"]]}))


if __name__ == "__main__":
    main()
