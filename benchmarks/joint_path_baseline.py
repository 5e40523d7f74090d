"""What a policy has to beat: the joint-path controller (no learning) in the eval's own scenes.

    python benchmarks/joint_path_baseline.py [--recipe recipes/best.toml] [--robot lrmate200id4s,crx10ia,gofa5]
                                             [--episodes 2000] [--seed 1000] [--set key=value ...]

A policy that always outputs zero, evaluated by `tscli.eval` with the `joint_path_residual` action:
every step is the step along the joint-space line to the target's IK solution, so this is the
joint-path controller, run through exactly the env, scenes (same seed, 500 envs × k episodes),
safety filter, stall handover and metrics of `taskspace eval --run RUN` for that recipe. Compare
its success with the policy's eval JSON of the same recipe and seed. Prints one JSON object per
robot.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from tscli.policy.loaded import LoadedPolicy
from tscli.eval.results import evaluate
from tscli.eval.settings import EvalSettings

KEYS = ("success_rate", "collision_rate", "time_out_rate", "safety_filter_rate", "stall_handover_rate", "episode_length_mean")


def zero_action_policy(recipe: Path) -> LoadedPolicy:
    """A deterministic zero-action policy that takes its env settings from `recipe`."""
    return LoadedPolicy(module=lambda obs: torch.zeros(obs.shape[0], 6), observation_dim=None, action_dim=6,
                        source=Path("<joint-path controller>"), kind="scripted", recipe_path=recipe)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recipe", type=Path, default=Path("recipes/best.toml"))
    parser.add_argument("--robot", default="lrmate200id4s,crx10ia,gofa5")
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    settings = EvalSettings(episodes=args.episodes, seed=args.seed,
                            overrides=['actions={joint_path_residual = {fade_steps = 1.0}}', *args.overrides],
                            record_episodes=0)
    doc = evaluate(zero_action_policy(args.recipe), args.robot.split(","), settings)
    for robot_id, m in doc["robots"].items():
        print(json.dumps({"robot": robot_id, "overrides": settings.overrides,
                          **{k: m.get(k) for k in KEYS}}))


if __name__ == "__main__":
    main()
