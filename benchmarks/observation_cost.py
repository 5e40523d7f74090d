"""Cost of the optional env options: env steps/s with each, as a ratio to the plain env.

    python benchmarks/observation_cost.py [--envs 512] [--steps 100]

All variants run in this one process, interleaved (plain, probes, ..., plain, probes, ...) so
that load changes on a shared machine hit them alike; each figure is the median over rounds.
The policy is a fixed random MLP with noise, as in `taskspace bench env`; scenes, robots and
action scale are those of recipes/best.toml (three built-in arms, 0.03 m / 6° steps).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from tscli.env.actions import ResidualParams
from tscli.env.config import EnvConfig, PhaseConfig
from tscli.env.terms import NoParams
from tscli.env.reach_env import ReachEnv
from tscli.robots.registry import discover
from tscli.runtime.config import EvalConfig
from tscli.runtime.runtime import PolicyRuntime

PROBES = ("direction_probes", "action_probes")

VARIANTS = {
    "plain": {},
    "direction_probes": {"observe": ("direction_probes",)},
    "direction+action_probes (best.toml)": {"observe": PROBES},
    "+ steps_without_progress": {"observe": (*PROBES, "steps_without_progress")},
    "+ joint-path residual actions + safety filter": {"observe": PROBES,
                                                      "actions": {"joint_path_residual": ResidualParams(fade_steps=1.0)},
                                                      "eval": EvalConfig(safety_filter=True)},
}


def build(num_envs: int, options: dict) -> tuple[PolicyRuntime, torch.nn.Module]:
    """The env of a variant, stepped through the runtime layers of its "eval" entry (none by default)."""
    registry = discover()
    options = dict(options)
    layers = options.pop("eval", EvalConfig())
    observe = options.pop("observe", ())
    cfg = EnvConfig(num_envs=num_envs, episode_length=100, phases=[PhaseConfig("fine", 0.03, 6.0, 10**12)],
                    **options)
    for name in observe:
        cfg.observations[name] = NoParams()
    env = PolicyRuntime(ReachEnv(cfg, [registry.get(r) for r in cfg.robots]), layers)
    dim = env.get_observations()["policy"].shape[1]
    torch.manual_seed(0)
    policy = torch.nn.Sequential(torch.nn.Linear(dim, 128), torch.nn.ELU(), torch.nn.Linear(128, 6), torch.nn.Tanh())
    return env, policy


def steps_per_s(runtime: PolicyRuntime, policy: torch.nn.Module, steps: int) -> float:
    obs = runtime.get_observations()["policy"]
    B = runtime.env.num_envs
    with torch.inference_mode():
        start = time.perf_counter()
        for _ in range(steps):
            obs = runtime.step(policy(obs) + 0.3 * torch.randn(B, 6))[0]["policy"]
        return steps * B / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=512)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    envs = {name: build(args.envs, options) for name, options in VARIANTS.items()}
    for env, policy in envs.values():
        steps_per_s(env, policy, 5)  # warm-up
    samples: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.rounds):
        for name, (env, policy) in envs.items():
            samples[name].append(steps_per_s(env, policy, args.steps))
    plain = statistics.median(samples["plain"])
    result = {name: {"env_steps_per_s": round(statistics.median(s)), "vs_plain": round(statistics.median(s) / plain, 3)}
              for name, s in samples.items()}
    print(json.dumps({"envs": args.envs, "steps": args.steps, "rounds": args.rounds, "variants": result}, indent=1))


if __name__ == "__main__":
    main()
