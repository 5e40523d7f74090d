"""The Tune callback of a sweep: trial events to the caller, records of trials that end without one.

Tune pickles its callbacks with the experiment (`tuner.pkl`) and unpickles them on restore, so
`Events` is a module-level class (pickled by reference) that looks the caller's event callback up
in `SINKS` (sweep folder → callback, set by `tscli.sweep.tune_run` around `fit`) instead of
holding it. Imported only when a sweep runs: it imports Ray Tune.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

from ray.tune import Callback

from tscli.sweep.spec import grid
from tscli.sweep.trial import INTERRUPTED, SweepPlan, record_path, trial_run_dirs, write_record

if TYPE_CHECKING:
    from tscli.sweep.tune_run import EventCallback

SINKS: dict[str, "EventCallback | None"] = {}
"""Sweep folder → the caller's event callback during `fit`."""


class Events(Callback):
    """Forwards trial events to the caller and records trials that end without their own record."""

    def __init__(self, plan: SweepPlan):
        self.plan = plan
        self.trials = grid(plan.spec)
        self.started: dict[int, float] = {}
        self.last: dict[int, dict] = {}

    @property
    def on_event(self) -> EventCallback | None:
        return SINKS.get(self.plan.sweep_dir)

    def _index(self, trial) -> int:
        return int(trial.config["trial"])

    def on_trial_start(self, iteration, trials, trial, **info):
        self.started.setdefault(self._index(trial), time.time())

    def on_trial_result(self, iteration, trials, trial, result, **info):
        k = self._index(trial)
        self.last[k] = dict(result)
        if self.on_event:
            self.on_event("result", k, dict(result))

    def on_trial_complete(self, iteration, trials, trial, **info):
        k = self._index(trial)
        if not record_path(self.plan.sweep_dir, self.trials[k]).is_file():
            last = self.last.get(k, {})
            write_record(self.plan.sweep_dir, self.trials[k], {
                "trial": k, "values": self.trials[k].values, "status": "stopped early",
                "metric": None, "run_dir": _run_dir_of(self.plan, k),
                "wall_time_s": time.time() - self.started.get(k, time.time()),
                "iterations": last.get("iteration"), "train_success_rate": last.get("train_success_rate")})
        if self.on_event:
            self.on_event("complete", k, {})

    def on_trial_error(self, iteration, trials, trial, **info):
        k = self._index(trial)
        error = _error_text(trial)
        if self.on_event:
            self.on_event("error", k, {"error": error})
        status = "interrupted" if INTERRUPTED in error else "error"
        write_record(self.plan.sweep_dir, self.trials[k], {
            "trial": k, "values": self.trials[k].values, "status": status, "error": error, "metric": None,
            "run_dir": _run_dir_of(self.plan, k),
            "wall_time_s": time.time() - self.started.get(k, time.time()),
            "iterations": self.last.get(k, {}).get("iteration")})


def _error_text(trial) -> str:
    path = getattr(trial, "error_file", None) or ""
    try:
        text = Path(path).read_text() if path else ""
    except OSError:
        text = ""
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else "the trial failed (see its error file under SWEEP/tune/)"


def _run_dir_of(plan: SweepPlan, k: int) -> str | None:
    dirs = trial_run_dirs(plan.sweep_dir, grid(plan.spec)[k])
    return str(dirs[-1].relative_to(plan.sweep_dir)) if dirs else None
