"""`taskspace eval --workers 2` against `--workers 1`, as a user runs them (the CLI in a
subprocess, start-up and Ray included), alternated in the same process.

    .venv/bin/python benchmarks/sharded_eval.py [--run docs/results/best] [--episodes 1000] [--repeat 3]

Target (issue 18): `eval --robot all --run docs/results/best --episodes 1000 --workers 2` ≥ 1.6×
faster than `--workers 1`, with the same JSON apart from `created` and `timing` (checked here on
every pair). The evals also save their JSON into the run folder's eval/ (as `eval --run` does);
this script removes the files it added there.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

VOLATILE = ("created", "timing")


def eval_once(run: str, episodes: int, workers: int, out: Path) -> float:
    cmd = [sys.executable, "-m", "tscli", "eval", "--robot", "all", "--run", run, "--episodes", str(episodes),
           "--workers", str(workers), "--json", str(out), "--force"]
    started = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return wall


def stable(path: Path) -> str:
    doc = json.loads(path.read_text())
    return json.dumps({k: v for k, v in doc.items() if k not in VOLATILE}, sort_keys=True)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--run", default="docs/results/best")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    eval_dir = Path(args.run) / "eval"
    before = set(eval_dir.iterdir()) if eval_dir.is_dir() else set()
    work = Path(tempfile.mkdtemp(prefix="sharded-eval-"))
    ratios = []
    try:
        for r in range(args.repeat):
            load = os.getloadavg()[0]
            one = eval_once(args.run, args.episodes, 1, work / "w1.json")
            two = eval_once(args.run, args.episodes, 2, work / "w2.json")
            same = stable(work / "w1.json") == stable(work / "w2.json")
            ratios.append(one / two)
            print(f"[{r}] --workers 1: {one:.1f} s, --workers 2: {two:.1f} s: {one / two:.2f}x; JSON "
                  f"{'identical' if same else 'DIFFERENT'} apart from {', '.join(VOLATILE)}; load before {load:.2f}",
                  flush=True)
    finally:
        for path in set(eval_dir.iterdir()) - before if eval_dir.is_dir() else ():
            path.unlink()
    print(f"median speed-up {statistics.median(ratios):.2f}x over {len(ratios)} pairs")


if __name__ == "__main__":
    main()
