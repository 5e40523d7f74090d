"""Run a sweep's trials on Ray Tune: a new sweep folder, or `--resume` of an interrupted one.

    sweep_dir = new_sweep_dir(spec, Path("sweeps"))        # sweeps/<name>-<time>/
    outcome = run_sweep(spec, sweep_dir, address=None, on_event=print)
    outcome.interrupted                                    # Ctrl-C: resume with resume_sweep(...)

A sweep folder holds `sweep.json` (the sweep file and the recipe document it started with, so
a resumed sweep runs the same trials whatever happened to the files since), `runs/` (one run
folder per trial), `trials/` (one record per trial: written by the trial when its eval is done,
by this driver when Tune stopped it early or it failed), `tune/` (Tune's experiment state) and,
once the sweep ends, the results (`tscli.sweep.results`).

Tune runs the grid as `{"trial": tune.grid_search([0 .. n-1])}` (trial k = `grid(spec)[k]`),
each trial holding `cpus_per_trial` Ray CPUs; a worker that finished a trial takes the next (`reuse_actors`:
no new process, no second import of torch). Ctrl-C: Tune's own handler stops the trials and
saves the experiment state; `resume_sweep` restores it with `Tuner.restore`, which runs the
unfinished and failed trials again and leaves the finished ones.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from tscli.cluster import ray_session, warm_up
from tscli.sweep.spec import SweepError, SweepSpec, grid, parse_sweep, trial_recipes
from tscli.sweep.trial import SweepPlan, run_trial

TRIAL_MODULES = ["tscli.train.trainer", "tscli.eval.results"]
"""What a trial imports (torch, rsl-rl, the env): imported by every worker while Tune starts."""
SWEEP_FILE = "sweep.json"
TUNE_DIR = "tune"

EventCallback = Callable[[str, int, dict], None]
"""Called in the driver as (event, trial index, data): "result" (data: the trial's last
reported metrics), "complete", "error" (data: {"error": text})."""


@dataclass
class SweepOutcome:
    """How a `run_sweep` / `resume_sweep` call ended."""

    sweep_dir: Path
    interrupted: bool
    wall_time_s: float


def new_sweep_dir(spec: SweepSpec, sweeps_dir: Path) -> Path:
    """A fresh `<sweeps_dir>/<name>-<YYYYmmdd-HHMMSS>[-k]/`."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for k in range(1000):
        path = Path(sweeps_dir) / (f"{spec.name}-{stamp}" + (f"-{k}" if k else ""))
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
    raise SweepError(f"{sweeps_dir}: cannot create a sweep folder for {spec.name}; fix: remove old ones")


def prepare(spec: SweepSpec, sweep_dir: Path, robot_paths: tuple[str, ...] = ()) -> SweepPlan:
    """Read the recipe, validate every trial's recipe and write `sweep.json`; the plan of the sweep."""
    from tscli.recipe.load import read_recipe_document

    raw = read_recipe_document(spec.recipe_path)
    plan = SweepPlan(spec, raw, str(Path(sweep_dir).absolute()), tuple(robot_paths))
    check_trials(plan)
    from tscli.train.run_folder import atomic_write_text

    atomic_write_text(Path(sweep_dir) / SWEEP_FILE, json.dumps(
        {"sweep_file": str(spec.path), "sweep": spec.document, "recipe_file": str(spec.recipe_path),
         "recipe": raw}, indent=1) + "\n")
    return plan


def check_trials(plan: SweepPlan) -> list:
    """Every trial's recipe as the trial will build it, validated, and every robot it trains or is
    evaluated on found in the registry (SweepError listing the problems)."""
    from tscli.errors import RegistryError
    from tscli.robots.registry import discover

    recipes = trial_recipes(plan.spec, plan.raw, plan.run_overrides)
    registry = discover(plan.robot_paths)
    wanted = {r: "eval.robots" for r in plan.spec.eval.robots}
    for recipe in recipes:
        for r in recipe.env.robots:
            wanted.setdefault(r, "env.robots of a trial's recipe")
    for robot, where in wanted.items():
        try:
            registry.get(robot)
        except RegistryError as exc:
            raise SweepError(f"{plan.spec.path}: {where}: {exc}; fix: use a robot id that taskspace robots lists, "
                             "or add its pack folder with --robot-path") from None
    return recipes


def load_plan(sweep_dir: Path, spec_path: Path | None = None, robot_paths: tuple[str, ...] = ()) -> SweepPlan:
    """The plan stored in a sweep folder; with `spec_path`, SweepError unless that sweep file still
    describes the same sweep."""
    sweep_dir = Path(sweep_dir)
    stored = sweep_dir / SWEEP_FILE
    if not stored.is_file() or not (sweep_dir / TUNE_DIR).is_dir():
        raise SweepError(f"--resume {sweep_dir}: not a sweep folder (no {SWEEP_FILE} and {TUNE_DIR}/); fix: pass "
                         f"a folder that taskspace sweep created, e.g. sweeps/<name>-<time>")
    try:
        data = json.loads(stored.read_text(encoding="utf-8"))
        spec = parse_sweep(data["sweep"], Path(data["sweep_file"]))
    except (OSError, ValueError, KeyError) as exc:
        raise SweepError(f"{stored}: unreadable ({exc}); fix: start a new sweep") from None
    if spec_path is not None:
        from tscli.sweep.spec import read_sweep_document

        if read_sweep_document(Path(spec_path)) != data["sweep"]:
            raise SweepError(f"{spec_path}: differs from the sweep {sweep_dir} was started with ({stored}); fix: "
                             f"resume without the file (taskspace sweep --resume {sweep_dir}), or start a new sweep")
    return SweepPlan(spec, data["recipe"], str(sweep_dir.absolute()), tuple(robot_paths))


def _trainable(plan: SweepPlan):
    from ray import tune

    return tune.with_resources(tune.with_parameters(run_trial, plan=plan), {"cpu": plan.spec.cpus_per_trial})


def _tune_config(plan: SweepPlan):
    from ray import tune

    spec = plan.spec
    scheduler = None
    if spec.scheduler is not None:
        from ray.tune.schedulers import ASHAScheduler

        s = spec.scheduler
        longest = max(r.num_iterations for r in check_trials(plan))
        # max_t past the last iteration: ASHA stops a trial that reaches max_t, and a trial that
        # trained to its end must still run its eval
        scheduler = ASHAScheduler(time_attr="iteration", metric=f"train_{s.metric}", mode=s.mode, max_t=longest + 1,
                                  grace_period=min(s.grace_period, longest), reduction_factor=s.reduction_factor)
    return tune.TuneConfig(scheduler=scheduler, max_concurrent_trials=spec.max_concurrent or None, reuse_actors=True,
                           trial_name_creator=lambda t: f"trial{int(t.config['trial']):03d}",
                           trial_dirname_creator=lambda t: f"trial{int(t.config['trial']):03d}")


def _run_config(plan: SweepPlan):
    from ray import tune

    from tscli.sweep.tune_events import Events

    return tune.RunConfig(name=TUNE_DIR, storage_path=plan.sweep_dir, verbose=0,
                          failure_config=tune.FailureConfig(max_failures=0), callbacks=[Events(plan)])


def _fit(tuner, plan: SweepPlan, started: float, on_event: EventCallback | None) -> SweepOutcome:
    import logging

    from tscli.sweep.tune_events import SINKS

    SINKS[plan.sweep_dir] = on_event
    tune_logger = logging.getLogger("ray.tune")
    level = tune_logger.level
    tune_logger.setLevel(logging.CRITICAL)  # trial errors are in the records and SWEEP/tune/trial<k>/error.txt
    try:
        tuner.fit()
    finally:
        tune_logger.setLevel(level)
        SINKS.pop(plan.sweep_dir, None)
    from tscli.sweep.trial import DONE, read_record

    statuses = [read_record(plan.sweep_dir, t).get("status") for t in grid(plan.spec)]
    interrupted = any(s not in DONE and s != "error" for s in statuses)
    return SweepOutcome(Path(plan.sweep_dir), interrupted, time.time() - started)


def run_sweep(plan: SweepPlan, address: str | None = None, on_event: EventCallback | None = None) -> SweepOutcome:
    """Run every trial of a prepared sweep (`prepare`) on Ray Tune (local Ray, or the cluster at `address`)."""
    os.environ.setdefault("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS", "1")
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    started = time.time()
    with ray_session(None, address) as ray:
        warm_up(ray, TRIAL_MODULES)
        from ray import tune

        tuner = tune.Tuner(_trainable(plan), param_space={"trial": tune.grid_search(list(range(len(grid(plan.spec)))))},
                           tune_config=_tune_config(plan), run_config=_run_config(plan))
        return _fit(tuner, plan, started, on_event)


def resume_sweep(plan: SweepPlan, address: str | None = None, on_event: EventCallback | None = None) -> SweepOutcome:
    """Continue an interrupted sweep (`load_plan`): Tune restores its experiment and runs the trials
    that had not finished (or failed); finished trials are not run again."""
    os.environ.setdefault("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS", "1")
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    started = time.time()
    with ray_session(None, address) as ray:
        warm_up(ray, TRIAL_MODULES)
        from ray import tune

        path = str(Path(plan.sweep_dir) / TUNE_DIR)
        if not tune.Tuner.can_restore(path):
            raise SweepError(f"--resume {plan.sweep_dir}: Tune's experiment state in {path} cannot be restored; "
                             f"fix: start a new sweep")
        tuner = tune.Tuner.restore(path, _trainable(plan), resume_unfinished=True, resume_errored=True)
        return _fit(tuner, plan, started, on_event)
