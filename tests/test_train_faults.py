"""Training survives SIGKILL: at random points of an iteration and in the middle of a checkpoint write.

Each case trains a tiny recipe in a child process and kills it with SIGKILL; the run folder must
stay loadable, `train --resume` must continue it, `metrics.jsonl` must then hold each iteration
once and in order, and the resumed weights must equal those of a run that was never killed.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from test_train import tiny_recipe
from tscli.errors import TaskspaceError
from tscli.train.resume import resume_point
from tscli.train.run_folder import CHECKPOINT_DIR, LATEST_CHECKPOINT, METRICS_FILE
from tscli.train.trainer import train_run

TESTS = Path(__file__).resolve().parent
ITERATIONS = 8
TOTAL = 48 * 16 * ITERATIONS

DRIVER = """
import os, signal, sys
sys.path.insert(0, {tests!r})
from test_train import tiny_recipe
from tscli.train.trainer import train_run

kill_at_save = int(os.environ.get("KILL_AT_SAVE", "0"))
if kill_at_save:
    import torch
    real_save = torch.save
    calls = [0]

    def save_then_die(obj, f, *args, **kwargs):
        calls[0] += isinstance(f, (str, os.PathLike))  # files only, not the in-memory deep copies
        if calls[0] == kill_at_save and isinstance(f, (str, os.PathLike)):  # half the bytes reach the temporary file, then the process dies
            real_save(obj, f, *args, **kwargs)
            with open(f, "r+b") as fh:
                fh.truncate(os.path.getsize(f) // 2)
            os.kill(os.getpid(), signal.SIGKILL)
        return real_save(obj, f, *args, **kwargs)

    torch.save = save_then_die
train_run(tiny_recipe({out!r}, {total}), name="killed")
"""


def _start(out: Path, kill_at_save: int = 0) -> subprocess.Popen:
    env = {**os.environ, "KILL_AT_SAVE": str(kill_at_save), "OMP_NUM_THREADS": "1"}
    code = DRIVER.format(tests=str(TESTS), out=str(out), total=TOTAL)
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """Weights of the same recipe trained without a kill."""
    run = train_run(tiny_recipe(tmp_path_factory.mktemp("straight"), TOTAL), name="straight")
    return torch.load(run.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT, weights_only=False)


def _resume_and_check(out: Path, straight: dict) -> None:
    (run_dir,) = out.glob("killed-*")
    json.loads((run_dir / "run.json").read_text())  # written atomically: never half a file
    try:
        resume_point(run_dir, tiny_recipe(out, TOTAL))
    except TaskspaceError as exc:
        assert "no checkpoint to resume from" in str(exc), exc  # killed before the first checkpoint
        return
    resumed = train_run(tiny_recipe(out, TOTAL), resume=run_dir)
    assert resumed.iterations == ITERATIONS
    lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["iteration"] for line in lines] == list(range(1, ITERATIONS + 1))
    assert not [p.name for p in (run_dir / CHECKPOINT_DIR).iterdir() if p.name.startswith(".")]
    final = torch.load(run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT, weights_only=False)
    for key in ("actor_state_dict", "critic_state_dict"):
        for name, tensor in straight[key].items():
            assert torch.equal(tensor, final[key][name]), (key, name)


@pytest.mark.parametrize("seed", [0, 1])
def test_sigkill_at_a_random_point_then_resume_matches_a_straight_run(tmp_path, straight, seed):
    # first checkpoint at iteration 5; kill at a random point of iteration 7 or 8, timed from how
    # long iteration 6 took, so that the kill lands before the run's end on any machine
    child = _start(tmp_path)
    rng = random.Random(seed)
    after, fraction = rng.choice([6, 7]), rng.uniform(0.0, 0.9)
    seen: dict[int, float] = {}
    deadline = time.time() + 120
    while time.time() < deadline and child.poll() is None and after not in seen:
        metrics = next(tmp_path.glob(f"killed-*/{METRICS_FILE}"), None)
        if next(tmp_path.glob(f"killed-*/{CHECKPOINT_DIR}/{LATEST_CHECKPOINT}"), None) is not None:
            seen.setdefault(len(metrics.read_text().splitlines()), time.time())
        time.sleep(0.005)
    assert after in seen and 5 in seen, child.stderr.read().decode()[-2000:]
    time.sleep(fraction * (seen[6] - seen[5]))
    assert child.poll() is None  # still in iteration after + 1 <= 8
    child.send_signal(signal.SIGKILL)
    child.wait(30)
    _resume_and_check(tmp_path, straight)


@pytest.mark.parametrize("save_call", [2, 3])
def test_sigkill_during_a_checkpoint_write_then_resume_matches_a_straight_run(tmp_path, straight, save_call):
    # torch.save calls of the tiny run: 1 model_5.pt, 2 latest.pt at 5, 3 model_8.pt, 4 latest.pt at 8
    child = _start(tmp_path, kill_at_save=save_call)
    child.wait(120)
    assert child.returncode == -signal.SIGKILL, child.stderr.read().decode()[-2000:]
    half_written = list(tmp_path.glob(f"killed-*/{CHECKPOINT_DIR}/.*.pt.*"))
    assert len(half_written) == 1 and half_written[0].stat().st_size > 0
    _resume_and_check(tmp_path, straight)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2, 10))
def test_sigkill_at_more_random_points(tmp_path, straight, seed):
    test_sigkill_at_a_random_point_then_resume_matches_a_straight_run(tmp_path, straight, seed)


@pytest.mark.slow
@pytest.mark.parametrize("save_call", [1, 4])
def test_sigkill_during_the_other_checkpoint_writes(tmp_path, straight, save_call):
    test_sigkill_during_a_checkpoint_write_then_resume_matches_a_straight_run(tmp_path, straight, save_call)
