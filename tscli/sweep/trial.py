"""One sweep trial, as Ray Tune runs it: a normal `train` into its own run folder, then an `eval`.

`run_trial(config, plan)` is the Tune function trainable (config = {"trial": k}). It

1. builds trial k's recipe from the sweep's recipe document (`trial_recipe`: the grid values,
   then `run.output_dir = SWEEP/runs`, `run.name = "trial<k>"`);
2. trains with `tscli.train.trainer.train_run`, reporting each iteration to Tune
   (`iteration`, `train_success_rate`, `train_final_distance_m`, `train_final_angle_deg`), so
   that a scheduler can stop it early; a trial restarted after an interrupted sweep resumes its
   run folder from its newest checkpoint (`tscli.train.resume`), and one whose training had
   finished goes straight to the eval;
3. evaluates the exported policy on the sweep's robots (in this worker, one process), saves the
   eval files in the run folder, writes its record `SWEEP/trials/trial<k>.json`
   (`trial_record`) and reports the eval metric (`eval_metric`, mean over the robots) to Tune.

Everything a trial needs comes in `SweepPlan` (no files but the robot packs are read on the
worker); paths in it are absolute.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from tscli.errors import TaskspaceError
from tscli.sweep.spec import SweepSpec, Trial, grid

RUNS_DIR = "runs"
TRIALS_DIR = "trials"
DONE = ("finished", "stopped early")
"""Record statuses of trials that a resumed sweep does not run again."""
INTERRUPTED = "training interrupted"
"""What the error of a trial whose training was interrupted (Ctrl-C in its worker) says."""


@dataclass
class SweepPlan:
    """What every trial of a sweep needs.

    Attributes:
        spec: the sweep. raw: the recipe document (`read_recipe_document`, `extends` resolved).
        sweep_dir: the sweep folder (absolute). robot_paths: pack folders the workers search.
    """

    spec: SweepSpec
    raw: dict
    sweep_dir: str
    robot_paths: tuple[str, ...] = ()

    def run_overrides(self, trial: Trial) -> tuple[str, ...]:
        """The overrides after the grid's: the trial's run folder under SWEEP/runs."""
        return (f"run.output_dir={json.dumps(str(Path(self.sweep_dir) / RUNS_DIR))}", f'run.name="{trial.name}"')


def trial_recipe(plan: SweepPlan, trial: Trial):
    """Trial's validated Recipe."""
    from tscli.recipe.load import recipe_from_dict

    return recipe_from_dict(plan.raw, str(plan.spec.recipe_path), trial.overrides + plan.run_overrides(trial),
                            default_name=plan.spec.recipe_path.stem)


def record_path(sweep_dir: str | Path, trial: Trial) -> Path:
    """SWEEP/trials/trial<k>.json."""
    return Path(sweep_dir) / TRIALS_DIR / f"{trial.name}.json"


def trial_run_dirs(sweep_dir: str | Path, trial: Trial) -> list[Path]:
    """The trial's run folders under SWEEP/runs (normally one), oldest first."""
    runs = Path(sweep_dir) / RUNS_DIR
    return sorted(p for p in runs.glob(f"{trial.name}-*") if p.is_dir()) if runs.is_dir() else []


def metric_value(doc: dict, robots: list[str], metric: str) -> tuple[float, dict[str, float]]:
    """The sweep metric: the mean over `robots` of the per-robot figure `metric` (a dotted path
    into the eval JSON's robot entry), and the per-robot values (NaN where missing)."""
    per = {}
    for robot in robots:
        node = doc["robots"].get(robot, {})
        for part in metric.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        per[robot] = float(node) if isinstance(node, (int, float)) else math.nan
    values = [v for v in per.values() if math.isfinite(v)]
    return (sum(values) / len(values) if values else math.nan), per


def finite(x):
    """JSON has no NaN: non-finite floats → None, recursively through dicts and lists."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    return x


def read_record(sweep_dir: str | Path, trial: Trial) -> dict:
    """A trial's record ({} when there is none or it cannot be read)."""
    try:
        return json.loads(record_path(sweep_dir, trial).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def write_record(sweep_dir: str | Path, trial: Trial, record: dict) -> Path:
    """Write a trial's record atomically (JSON, NaN as null)."""
    from tscli.train.run_folder import atomic_write_text

    path = record_path(sweep_dir, trial)
    atomic_write_text(path, json.dumps(finite(record), indent=1, allow_nan=False) + "\n")
    return path


def _resumable(plan: SweepPlan, trial: Trial, recipe):
    """(run folder, ResumePoint or None, finished) of the trial's newest run folder, or (None, None, False)."""
    from tscli.policy.loaded import POLICY_FILE
    from tscli.train.resume import resume_point
    from tscli.train.run_folder import RUN_FILE

    for run_dir in reversed(trial_run_dirs(plan.sweep_dir, trial)):
        try:
            status = json.loads((run_dir / RUN_FILE).read_text()).get("status")
        except (OSError, ValueError):
            status = None
        if status == "finished" and (run_dir / POLICY_FILE).is_file():
            return run_dir, None, True
        try:
            return run_dir, resume_point(run_dir, recipe), False
        except TaskspaceError:
            continue  # nothing to resume from (killed before its first checkpoint): start afresh
    return None, None, False


def _train_wall(run_dir: Path, fallback: float) -> float:
    """The run's training wall time over all its attempts (run.json), else `fallback`."""
    from tscli.train.run_folder import RUN_FILE

    try:
        return float(json.loads((Path(run_dir) / RUN_FILE).read_text())["wall_time_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return fallback


def run_trial(config: dict, plan: SweepPlan) -> None:
    """The Tune trainable (see the module docstring)."""
    from ray import tune

    from tscli.policy.loaded import load_run
    from tscli.eval.results import evaluate, save_in_run
    from tscli.eval.settings import EvalSettings
    from tscli.robots.registry import discover
    from tscli.train.trainer import train_run

    started = time.time()
    trial = grid(plan.spec)[int(config["trial"])]
    done = read_record(plan.sweep_dir, trial)
    if done.get("status") == "finished":  # its eval ended before Tune saw the trial end: report it again
        def number(x) -> float:
            return math.nan if x is None else float(x)

        tune.report({"iteration": int(done.get("iterations") or 0), "eval_metric": number(done.get("metric")),
                     "train_success_rate": number(done.get("train_success_rate")),
                     "train_final_distance_m": math.nan, "train_final_angle_deg": math.nan})
        return
    recipe = trial_recipe(plan, trial)
    last: dict = {}

    def on_progress(p: dict) -> None:
        def number(x) -> float:  # None: no episode finished in the iteration
            return math.nan if x is None else float(x)

        last.update({"iteration": int(p["iteration"]), "train_success_rate": number(p["success_rate"]),
                     "train_final_distance_m": number(p["final_distance_m"]),
                     "train_final_angle_deg": number(p["final_angle_deg"]), "step": int(p["step"])})
        tune.report(dict(last))

    run_dir, point, finished = _resumable(plan, trial, recipe)
    if not finished:
        result = train_run(recipe, plan.spec.recipe_path, name=trial.name, resume=point, on_progress=on_progress,
                           robot_path=plan.robot_paths)
        if result.interrupted:  # an error, so that a resumed sweep runs the trial again
            raise TaskspaceError(f"{trial.name}: {INTERRUPTED} at iteration {result.iterations}")
        run_dir = result.run_dir
    eval_started = time.time()
    ev = plan.spec.eval
    robots = ev.robots or list(recipe.env.robots)
    doc = evaluate(load_run(run_dir), robots, EvalSettings(episodes=ev.episodes, seed=ev.seed),
                   registry=discover(plan.robot_paths))
    save_in_run(doc, run_dir)
    metric, per_robot = metric_value(doc, robots, ev.metric)
    success = {r: float(doc["robots"][r]["success_rate"]) for r in robots}
    record = {"trial": trial.index, "values": trial.values, "status": "finished", "metric": metric,
              "metric_name": ev.metric, "per_robot": per_robot, "success": success,
              "run_dir": str(Path(run_dir).relative_to(plan.sweep_dir)),
              "wall_time_s": _train_wall(run_dir, time.time() - started) + time.time() - eval_started,
              "iterations": recipe.num_iterations, "train_success_rate": last.get("train_success_rate")}
    write_record(plan.sweep_dir, trial, record)
    final = {**last, "iteration": recipe.num_iterations, "eval_metric": metric,
             **{f"eval_{r}": v for r, v in per_robot.items()}}
    if "train_success_rate" not in final:  # training had finished before: the scheduler's metric
        final.update({"train_success_rate": math.nan, "train_final_distance_m": math.nan,
                      "train_final_angle_deg": math.nan})
    tune.report(final)
