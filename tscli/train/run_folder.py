"""The run folder: what a training run leaves on disk, and atomic writes into it.

    runs/<name>-<YYYYmmdd-HHMMSS>/
        recipe.toml          the resolved recipe (after --set overrides)
        run.json             versions, seed, git commit, machine, wall time, status
        metrics.jsonl        one JSON line per PPO iteration (per-robot metrics)
        tensorboard/         TensorBoard events (rsl-rl's logger)
        checkpoints/         model_<iteration>.pt, latest.pt (atomic)
        export/              policy.pt (TorchScript), policy.onnx (dynamic batch), policy.json
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

from tscli.errors import TaskspaceError

RECIPE_FILE = "recipe.toml"
RUN_FILE = "run.json"
METRICS_FILE = "metrics.jsonl"
CHECKPOINT_DIR = "checkpoints"
LATEST_CHECKPOINT = "latest.pt"
EXPORT_DIR = "export"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_torch_save(obj: Any, path: Path) -> None:
    """torch.save through a temporary file and a rename (a crash never leaves half a checkpoint)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        torch.save(obj, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def git_commit(start: Path) -> str | None:
    """The commit of the git checkout containing `start` (with '+dirty' if modified), or None."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=start, capture_output=True, text=True, timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=start,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return head.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(seed: int) -> dict[str, Any]:
    """Versions, machine and commit for run.json."""
    from importlib.metadata import PackageNotFoundError, version

    def ver(name: str) -> str | None:
        try:
            return version(name)
        except PackageNotFoundError:
            return None

    return {
        "seed": seed,
        "versions": {"taskspace": ver("taskspace"), "torch": torch.__version__, "rsl-rl-lib": ver("rsl-rl-lib"),
                     "pytorch-kinematics": ver("pytorch-kinematics"), "python": sys.version.split()[0]},
        "git_commit": git_commit(Path(__file__).resolve().parent),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads()},
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def check_output_dir(output_dir: str | Path, source: str = "the recipe") -> None:
    """A one-line error naming `source` and `run.output_dir` unless run folders can be created in
    `output_dir` (a file in the way, no write permission, a read-only file system); creates nothing
    there (`tscli.eval.output.check_writable_folder` probes with a temporary file)."""
    from tscli.output_paths import check_writable_folder

    check_writable_folder(Path(output_dir), f"{source}: run.output_dir = {str(output_dir)!r}",
                          "name a folder you can write in (it is created if missing), e.g. --set run.output_dir=runs")


def new_run_dir(output_dir: Path, name: str) -> Path:
    """A fresh `output_dir/<name>-<time>` folder (a suffix is added if it exists).

    Raises:
        TaskspaceError: the folder cannot be created (one line; `check_output_dir` says why first).
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = output_dir / f"{name}-{stamp}"
    n = 1
    while path.exists():
        path = output_dir / f"{name}-{stamp}-{n}"
        n += 1
    try:
        path.mkdir(parents=True)
    except OSError as exc:
        raise TaskspaceError(f"{path}: cannot create the run folder ({exc.strerror or exc}); fix: name a folder "
                             "you can write in as run.output_dir, e.g. --set run.output_dir=runs") from None
    return path


def write_json(path: Path, data: dict) -> None:
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def read_json_object(path: Path, fix: str, error: type[Exception] = TaskspaceError) -> dict:
    """The JSON object in `path`, or `error` naming the file, what is wrong and `fix` ("fix: ...")."""
    try:
        data = json.loads(Path(path).read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"{path}: unreadable ({exc}); {fix}") from None
    if not isinstance(data, dict):
        raise error(f"{path}: expected a JSON object, got {type(data).__name__}; {fix}")
    return data
