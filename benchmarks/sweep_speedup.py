"""A 4-trial `taskspace sweep` on a local Ray with 2 CPUs against the same 4 trials (train, then
eval) run one after another, as a user would type them, measured in the same process.

    .venv/bin/python benchmarks/sweep_speedup.py [--steps 60000] [--episodes 200] [--keep DIR]

Target (issue 18): the sweep ≥ 1.6× faster than the sequential trials on 2 cores. Both sides
are the CLI in subprocesses (`taskspace train` + `taskspace eval` per trial, then one
`taskspace sweep`), so each pays its own start-up: the sequential side four trainings' and
evals', the sweep Ray's and its workers'. The trials are recipes/quickstart.toml with a smaller
budget and `run.seed` = 0..3; the sweep's per-trial success is checked against the sequential
eval of the same seed (the same recipe, seed and eval scenes: the same numbers).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TASKSPACE = [sys.executable, "-m", "tscli"]
SEEDS = (0, 1, 2, 3)
ROBOTS = ["lrmate200id4s", "crx10ia", "gofa5"]


def budget(steps: int) -> list[str]:
    """`--set` overrides of the quickstart recipe for a `steps`-step training."""
    return ["env.num_envs=64", f"phases[0].until_step={steps // 4}", f"phases[1].until_step={steps}",
            "ppo.save_interval=1000"]


def run(cmd: list[str], cwd: Path) -> float:
    started = time.perf_counter()
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    return time.perf_counter() - started


def sequential(work: Path, steps: int, episodes: int) -> tuple[float, dict[int, float]]:
    """The four trials one after another; (wall seconds, success mean over the robots per seed)."""
    success, started = {}, time.perf_counter()
    for seed in SEEDS:
        out = work / f"seq{seed}"
        sets = [a for s in budget(steps) + [f"run.seed={seed}", f"run.output_dir=\"{out}\""] for a in ("--set", s)]
        run(TASKSPACE + ["train", str(ROOT / "recipes" / "quickstart.toml"), *sets], work)
        (folder,) = out.iterdir()
        report = work / f"seq{seed}.json"
        run(TASKSPACE + ["eval", "--run", str(folder), "--robot", ",".join(ROBOTS), "--episodes", str(episodes),
                         "--json", str(report)], work)
        robots = json.loads(report.read_text())["robots"]
        success[seed] = sum(robots[r]["success_rate"] for r in ROBOTS) / len(ROBOTS)
    return time.perf_counter() - started, success


def sweep(work: Path, steps: int, episodes: int) -> tuple[float, dict[int, float], Path]:
    """The same trials as one sweep on a local Ray with 2 CPUs; (wall seconds, success per seed, folder)."""
    sets = "\n".join(f'"{k}" = {v}' for k, v in (s.split("=", 1) for s in budget(steps)))
    path = work / "bench.toml"
    path.write_text(f'name = "bench"\nrecipe = "{ROOT / "recipes" / "quickstart.toml"}"\n[set]\n{sets}\n'
                    f'[search]\n"run.seed" = {list(SEEDS)}\n[eval]\nrobots = {json.dumps(ROBOTS)}\n'
                    f'episodes = {episodes}\n[resources]\ncpus_per_trial = 1\n')
    started = time.perf_counter()
    done = subprocess.run(TASKSPACE + ["sweep", str(path), "--output-dir", str(work / "sweeps")], cwd=work,
                          capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"sweep failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    (folder,) = (work / "sweeps").iterdir()
    rows = json.loads((folder / "results.json").read_text())["trials"]
    success = {int(r["values"]["run.seed"]): r["metric"] for r in rows}
    return wall, success, folder


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=60_000, help="training steps per trial")
    parser.add_argument("--episodes", type=int, default=200, help="eval episodes per robot")
    parser.add_argument("--keep", type=Path, help="keep the run and sweep folders here")
    args = parser.parse_args()
    if (os.cpu_count() or 1) < 2:
        raise SystemExit("needs 2 CPUs")
    work = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    print(f"{len(SEEDS)} trials of recipes/quickstart.toml at {args.steps:,} steps, eval {args.episodes} "
          f"episodes × {len(ROBOTS)} robots; load {os.getloadavg()[0]:.2f}", flush=True)
    seq_s, seq_success = sequential(work, args.steps, args.episodes)
    print(f"one after another: {seq_s:.1f} s; load {os.getloadavg()[0]:.2f}", flush=True)
    sweep_s, sweep_success, folder = sweep(work, args.steps, args.episodes)
    print(f"taskspace sweep (local Ray, 2 CPUs): {sweep_s:.1f} s; load {os.getloadavg()[0]:.2f}", flush=True)
    same = all(abs(seq_success[s] - sweep_success[s]) < 1e-9 for s in SEEDS)
    print(f"speed-up {seq_s / sweep_s:.2f}x; per-trial success "
          f"{', '.join(f'seed {s}: {seq_success[s]:.4f} / {sweep_success[s]:.4f}' for s in SEEDS)} "
          f"(sequential / sweep: {'identical' if same else 'DIFFERENT'})")
    if args.keep:
        shutil.copytree(work, args.keep, dirs_exist_ok=True)
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
