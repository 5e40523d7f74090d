"""What `train --resume RUN` checks before it continues a run, and how it repairs the metrics log.

A run is resumable when its `run.json` reads, it has not finished, its newest checkpoint
(`checkpoints/latest.pt`, or a newer `model_<N>.pt` when the run was killed between the two)
loads, and the recipe in `RUN/recipe.toml` trains what the checkpoint was trained with (the
checkpoint stores its resolved recipe). A damaged checkpoint is never skipped silently: the
error names every damaged one newer than the newest readable one, and what to do. Keys that do not change the training (`run.name`,
`run.output_dir`, `run.log_interval`) may differ.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from tscli.errors import TaskspaceError
from tscli.recipe.dump import recipe_to_dict
from tscli.recipe.schema import Recipe
from tscli.recipe.toml_text import toml_value
from tscli.train.run_folder import (CHECKPOINT_DIR, LATEST_CHECKPOINT, METRICS_FILE, RECIPE_FILE, RUN_FILE,
                                    atomic_write_text, read_json_object)

UNTRAINED_KEYS = ("run.name", "run.output_dir", "run.log_interval")
"""Recipe keys a resumed run may change: they name or log the run and do not change what it learns."""


@dataclass
class ResumePoint:
    """A run folder ready to continue.

    Attributes:
        run_dir: the run folder.
        info: its run.json.
        state: the loaded newest checkpoint (runner, env and RNG state).
        iteration: the iteration the checkpoint was written after.
        source: the file it was loaded from (`latest.pt`, or a newer `model_<N>.pt`).
    """

    run_dir: Path
    info: dict
    state: dict
    iteration: int
    source: Path


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """{"ppo": {"gamma": 0.99}, "phases": [{...}]} → {"ppo.gamma": 0.99, "phases[0].name": ...}."""
    if isinstance(tree, dict):
        out: dict[str, Any] = {}
        for key, value in tree.items():
            out.update(flatten(value, f"{prefix}.{key}" if prefix else key))
        return out
    if isinstance(tree, list) and tree and all(isinstance(v, dict) for v in tree):
        out = {}
        for i, value in enumerate(tree):
            out.update(flatten(value, f"{prefix}[{i}]"))
        return out
    return {prefix: tree}


def recipe_changes(trained: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """ "key: old → new" for every key whose value differs between two resolved recipe dicts."""
    a, b = flatten(trained), flatten(now)
    changes = []
    for key in sorted(set(a) | set(b)):
        if key in UNTRAINED_KEYS or a.get(key) == b.get(key):
            continue
        old = toml_value(a[key]) if key in a else "(absent)"
        new = toml_value(b[key]) if key in b else "(absent)"
        changes.append(f"{key}: {old} → {new}")
    return changes


def numbered_checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    """(N, path) of every `model_<N>.pt`, the largest N first."""
    numbered = []
    for path in (run_dir / CHECKPOINT_DIR).glob("model_*.pt"):
        match = re.fullmatch(r"model_(\d+)\.pt", path.name)
        if match:
            numbered.append((int(match.group(1)), path))
    return sorted(numbered, reverse=True)


def newest_numbered_checkpoint(run_dir: Path) -> tuple[int, Path] | None:
    """(N, path) of the `model_<N>.pt` with the largest N, or None."""
    numbered = numbered_checkpoints(run_dir)
    return numbered[0] if numbered else None


class UnreadableCheckpoint(TaskspaceError):
    """A checkpoint file that torch cannot load (truncated, overwritten, not a torch file).

    Attributes:
        path: the file. reason: the exception's class name.
    """

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"{path}: not a readable checkpoint ({reason})")
        self.path, self.reason = path, reason


def load_checkpoint(path: Path) -> dict:
    """A checkpoint written by the trainer.

    Raises:
        UnreadableCheckpoint: torch cannot load the file.
        TaskspaceError: it loads but is not a training checkpoint of `taskspace train`.
    """
    try:
        state = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as exc:  # torch raises UnpicklingError, RuntimeError, EOFError, OSError ... on damage
        raise UnreadableCheckpoint(path, type(exc).__name__) from None
    infos = state.get("infos") if isinstance(state, dict) else None
    extra = infos.get("taskspace") if isinstance(infos, dict) else None
    if not isinstance(extra, dict) or "iteration" not in extra:
        raise TaskspaceError(f"{path}: not a taskspace training checkpoint (no env state); fix: pass a run folder "
                             "written by `taskspace train`")
    return state


def newest_checkpoint(run_dir: Path) -> tuple[dict, Path]:
    """The newest checkpoint of a run folder and its file: `latest.pt`, or a `model_<N>.pt` of a
    later iteration (a run killed between writing the two).

    Raises:
        TaskspaceError: one line, when a checkpoint that would be newer than the newest readable
            one cannot be read (all such files named, with the fix: remove them to resume from the
            newest readable one, or, where none is readable, start the run again).
    """
    latest = run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT
    damaged: list[UnreadableCheckpoint] = []
    state, source = None, None
    if latest.is_file():
        try:
            state, source = load_checkpoint(latest), latest
        except UnreadableCheckpoint as exc:
            damaged.append(exc)
    for n, path in numbered_checkpoints(run_dir):
        if state is not None and n <= int(state["infos"]["taskspace"]["iteration"]):
            break
        try:
            state, source = load_checkpoint(path), path
            break
        except UnreadableCheckpoint as exc:
            damaged.append(exc)
    if damaged:
        names = ", ".join(exc.path.name for exc in damaged[1:])
        also = f"; nor {'are' if len(damaged) > 2 else 'is'} {names}" if names else ""
        if state is None:
            fix = (f"no checkpoint of this run is readable, so it cannot be continued; start it again: "
                   f"taskspace train {run_dir / RECIPE_FILE}")
        else:
            fix = (f"remove the damaged file{'s' if len(damaged) > 1 else ''} "
                   f"(rm {' '.join(str(exc.path) for exc in damaged)}); the run then resumes from {source.name} "
                   f"(iteration {int(state['infos']['taskspace']['iteration'])})")
        raise TaskspaceError(f"{damaged[0]}{also}; fix: {fix}")
    assert state is not None and source is not None  # resume_point checked that a checkpoint exists
    return state, source


def read_run_info(run_dir: Path) -> dict:
    """`RUN/run.json`, or a one-line TaskspaceError when it is missing or damaged."""
    path = run_dir / RUN_FILE
    if not path.is_file():
        raise TaskspaceError(f"{path}: not found; fix: pass a run folder written by `taskspace train` "
                             "(runs/<name>-<time>/)")
    return read_json_object(path, f"fix: restore it from a backup, or start a new run from {run_dir / RECIPE_FILE}")


def resume_point(run_dir: Path, recipe: Recipe) -> ResumePoint:
    """Check that `run_dir` can be continued with `recipe` (its own recipe.toml, as loaded).

    Raises:
        TaskspaceError: the run finished, its files are damaged, or the recipe was changed in a
            key that changes the training (all such keys named, with old and new values).
    """
    run_dir = Path(run_dir)
    info = read_run_info(run_dir)
    checkpoint = run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT
    if info.get("status") == "finished":
        steps = info.get("steps", info.get("total_steps", "?"))
        steps = f"{steps:,}" if isinstance(steps, int) else steps
        raise TaskspaceError(
            f"{run_dir}: finished at {steps} steps; nothing to resume; fix: to train longer, start a new run "
            f"from its recipe with a larger last until_step, e.g. taskspace train {run_dir / RECIPE_FILE} "
            f"--set 'phases[{len(recipe.env.phases) - 1}].until_step={2 * recipe.total_steps}'")
    if not checkpoint.is_file() and newest_numbered_checkpoint(run_dir) is None:
        raise TaskspaceError(f"{checkpoint}: no checkpoint to resume from (the run stopped before its first "
                             f"checkpoint); fix: start it again: taskspace train {run_dir / RECIPE_FILE}")
    state, source = newest_checkpoint(run_dir)
    extra = state["infos"]["taskspace"]
    iteration = int(extra["iteration"])
    if iteration > recipe.num_iterations:
        raise TaskspaceError(
            f"{run_dir}: its checkpoint is at iteration {iteration} of {recipe.num_iterations}; nothing to resume; "
            f"fix: to train longer, start a new run with a larger last until_step")
    # at the last iteration but not finished (killed before the export): resuming exports and finishes
    trained = extra.get("recipe")
    if trained is not None:
        changes = recipe_changes(trained, recipe_to_dict(recipe))
        if changes:
            raise TaskspaceError(
                f"{run_dir / RECIPE_FILE}: differs from the recipe its checkpoint was trained with ("
                + "; ".join(changes) + "); fix: put those values back to resume, or start a new run from the "
                f"edited recipe: taskspace train {run_dir / RECIPE_FILE}")
    return ResumePoint(run_dir, info, state, iteration, source)


def trim_metrics(path: Path, iteration: int) -> int:
    """Cut `metrics.jsonl` back to the records of iterations 1..`iteration` (atomically).

    A run killed between checkpoints logged iterations that the resumed run trains again, and a
    kill during a write leaves half a line; both go. Returns the number of lines dropped.
    """
    if not path.is_file():
        return 0
    data = path.read_bytes()
    kept, dropped = [], 0
    for line in data.decode("utf-8", errors="replace").splitlines():
        try:
            record = json.loads(line)
            keep = isinstance(record, dict) and int(record.get("iteration", 0)) <= iteration
        except (json.JSONDecodeError, TypeError, ValueError):
            keep = False
        if keep:
            kept.append(line)
        else:
            dropped += 1
    if dropped or not data.endswith(b"\n") and kept:
        atomic_write_text(path, "".join(line + "\n" for line in kept))
    return dropped


def logged_iterations(path: Path, iteration: int) -> list[dict]:
    """The records of `metrics.jsonl` for iterations 1..`iteration`, in file order (unreadable
    lines and a missing file: none)."""
    if not path.is_file():
        return []
    records = []
    for line in path.read_bytes().decode("utf-8", errors="replace").splitlines():
        try:
            record = json.loads(line)
            if isinstance(record, dict) and 1 <= int(record.get("iteration", 0)) <= iteration:
                records.append(record)
        except (json.JSONDecodeError, TypeError, ValueError):
            continue
    return records


def last_logged_metrics(path: Path, iteration: int) -> dict:
    """The per-robot metrics of the last of iterations 1..`iteration` in `metrics.jsonl` that
    finished episodes (what the runner's `last_metrics` held after that iteration), or {}."""
    for record in reversed(logged_iterations(path, iteration)):
        if isinstance(record.get("robots"), dict) and record["robots"]:
            return record["robots"]
    return {}


def resumed_progress(point: ResumePoint, recipe: Recipe) -> dict:
    """The progress dict (as the runner's `on_progress` gets it) of the iteration `point` resumes
    after: its `metrics.jsonl` record, or the checkpoint's step and iteration where none is logged."""
    records = [r for r in logged_iterations(point.run_dir / METRICS_FILE, point.iteration)
               if int(r["iteration"]) == point.iteration]
    record = records[-1] if records else {}
    step = int(point.state["infos"]["taskspace"]["env"].get("total_steps", point.iteration * recipe.steps_per_iteration))
    phases = recipe.env.phases
    phase = next((p.name for p in phases if step < p.until_step), phases[-1].name if phases else "")
    info = {key: record.get(key) for key in ("fps", "success_rate", "final_distance_m", "final_angle_deg")}
    info.update({"phase": record.get("phase") or phase, "iteration": point.iteration, "step": step,
                 "total_steps": recipe.total_steps, "iterations": recipe.num_iterations})
    return info


def remove_partial_writes(run_dir: Path) -> None:
    """Delete the temporary files that a killed atomic write leaves (`.latest.pt.k3j_x9ab`)."""
    names = re.compile(r"\.(run\.json|recipe\.toml|metrics\.jsonl|latest\.pt|model_\d+\.pt)\.[A-Za-z0-9_]{8}")
    for folder in (run_dir, run_dir / CHECKPOINT_DIR):
        for tmp in folder.glob(".*"):
            if tmp.is_file() and names.fullmatch(tmp.name):
                tmp.unlink(missing_ok=True)


__all__ = ["ResumePoint", "resume_point", "trim_metrics", "remove_partial_writes", "recipe_changes",
           "logged_iterations", "last_logged_metrics", "resumed_progress",
           "load_checkpoint", "newest_checkpoint", "read_run_info", "UnreadableCheckpoint", "METRICS_FILE"]
