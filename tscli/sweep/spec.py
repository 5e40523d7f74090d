"""The sweep file: a grid over recipe keys, the eval that scores each trial, resources, a scheduler.

    name = "lr"                                # default: the file's stem
    recipe = "recipes/quickstart.toml"         # relative to the sweep file
    [set]                                      # optional: recipe keys every trial overrides
    "env.num_envs" = 128
    [search]                                   # the grid: key → list of values
    "ppo.learning_rate" = [3e-4, 5e-4, 1e-3]
    "run.seed" = [0, 1]
    [eval]
    robots = ["lrmate200id4s", "crx10ia", "gofa5"]   # default: the recipe's env.robots
    episodes = 500                             # per robot (default 500)
    seed = 1000                                # scene seed (default 1000)
    metric = "success_rate"                    # per-robot eval figure, mean over the robots
    mode = "max"                               # default: max for success rates, else min
    [resources]
    cpus_per_trial = 1                         # Ray CPUs a trial holds (default 1)
    max_concurrent = 0                         # 0: as many trials at once as the CPUs allow
    [scheduler]                                # optional: stop bad trials early
    kind = "asha"
    metric = "success_rate"                    # training figure of each iteration
    grace_period = 10                          # iterations every trial runs
    reduction_factor = 2

Trials are the cartesian product of the [search] lists, in file order with the last key varying
fastest; trial k's overrides are the [set] entries then its grid values (`--set` syntax, so
"phases[1].until_step" works). `load_sweep` reports every problem of the file at once, one line
each in the recipe's style (file: key: problem; fix: ...); `trial_recipes` builds and validates
every trial's recipe before anything runs.
"""

from __future__ import annotations

import difflib
import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from tscli.errors import RecipeError, TaskspaceError
from tscli.recipe.problem import Problem
from tscli.recipe.toml_text import toml_value


class SweepError(TaskspaceError):
    """A sweep file or sweep folder that cannot be run; the message lists every problem, one per line."""


TOP_KEYS = ("name", "recipe", "set", "search", "eval", "resources", "scheduler")
EVAL_KEYS = ("robots", "episodes", "seed", "metric", "mode")
RESOURCE_KEYS = ("cpus_per_trial", "max_concurrent")
SCHEDULER_KEYS = ("kind", "metric", "mode", "grace_period", "reduction_factor")
SCHEDULERS = ("asha",)

EVAL_METRICS = (
    "success_rate", "collision_rate", "self_collision_rate", "obstacle_collision_rate", "tool_collision_rate",
    "ik_failure_rate", "workspace_violation_rate", "joint_limit_rate", "time_out_rate", "safety_filter_rate",
    "stall_handover_rate", "episode_length_mean", "path_length_mean_m",
    "final_distance_m.mean", "final_distance_m.median", "final_distance_m.p95",
    "final_angle_deg.mean", "final_angle_deg.median", "final_angle_deg.p95",
    "cycle_time_s.mean_success", "cycle_time_s.median_success", "cycle_time_s.mean_all",
)
"""Per-robot figures of the eval JSON (`tscli.eval.metrics.robot_metrics`) a sweep can score by."""

TRAIN_METRICS = ("success_rate", "final_distance_m", "final_angle_deg")
"""Per-iteration training figures (`train_run`'s progress dict) a scheduler can compare."""


@dataclass
class EvalPart:
    """The eval that scores a trial (see the module docstring)."""

    robots: list[str] = field(default_factory=list)
    episodes: int = 500
    seed: int = 1000
    metric: str = "success_rate"
    mode: str = "max"


@dataclass
class SchedulerPart:
    """An early-stopping scheduler on the training figure `metric` (ASHA)."""

    kind: str = "asha"
    metric: str = "success_rate"
    mode: str = "max"
    grace_period: int = 1
    reduction_factor: float = 2.0


@dataclass
class SweepSpec:
    """A parsed, checked sweep file.

    Attributes:
        path: the sweep file. name: the sweep's name. recipe_path: the recipe, resolved.
        fixed: recipe key → value every trial sets. search: recipe key → the values of the grid.
        eval: `EvalPart`. cpus_per_trial, max_concurrent: resources. scheduler: or None.
        document: the parsed file (stored in the sweep folder, compared on --resume).
    """

    path: Path
    name: str
    recipe_path: Path
    fixed: dict[str, Any]
    search: dict[str, list[Any]]
    eval: EvalPart
    cpus_per_trial: float = 1.0
    max_concurrent: int = 0
    scheduler: SchedulerPart | None = None
    document: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Trial:
    """One grid point: its index, the swept values (key → value) and its `--set` overrides."""

    index: int
    values: dict
    overrides: tuple[str, ...]

    @property
    def name(self) -> str:
        """The trial's run name, `trial<index>` (3 digits)."""
        return f"trial{self.index:03d}"


def _did_you_mean(key: str, known: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(key, known, n=1)
    return f"did you mean {close[0]!r}? " if close else ""


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _unknown(problems: list[Problem], table: dict, known: tuple[str, ...], prefix: str) -> None:
    for key in table:
        if key not in known:
            problems.append(Problem(f"{prefix}{key}", "unknown key",
                                    f"{_did_you_mean(key, known)}known keys: {', '.join(known)}"))


def _table(problems: list[Problem], doc: dict, key: str) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        problems.append(Problem(key, f"must be a table, got {value!r}", f"write it as [{key}] with key = value lines"))
        return {}
    return value


def _parse_eval(problems: list[Problem], table: dict) -> EvalPart:
    _unknown(problems, table, EVAL_KEYS, "eval.")
    part = EvalPart()
    robots = table.get("robots", [])
    if not (isinstance(robots, list) and all(isinstance(r, str) and r for r in robots)):
        problems.append(Problem("eval.robots", f"must be a list of robot ids, got {robots!r}",
                                'write e.g. robots = ["crx10ia", "gofa5"] (taskspace robots lists them)'))
    else:
        part.robots = list(robots)
    for key, low in (("episodes", 1), ("seed", 0)):
        value = table.get(key, getattr(part, key))
        if not isinstance(value, int) or isinstance(value, bool) or value < low or (key == "seed" and value >= 2**32):
            problems.append(Problem(f"eval.{key}", f"= {value!r} must be an integer from {low}"
                                    + (" to 2^32 - 1" if key == "seed" else ""), f"write e.g. {key} = {getattr(part, key)}"))
        else:
            setattr(part, key, value)
    metric = table.get("metric", part.metric)
    if metric not in EVAL_METRICS:
        problems.append(Problem("eval.metric", f"{metric!r} is not a per-robot eval figure",
                                f"{_did_you_mean(str(metric), EVAL_METRICS)}use one of {', '.join(EVAL_METRICS)}"))
    else:
        part.metric = metric
    part.mode = _mode(problems, table, "eval", part.metric)
    return part


def _mode(problems: list[Problem], table: dict, prefix: str, metric: str) -> str:
    default = "max" if metric.endswith("success_rate") else "min"
    mode = table.get("mode", default)
    if mode not in ("max", "min"):
        problems.append(Problem(f"{prefix}.mode", f"{mode!r} must be \"max\" or \"min\"",
                                f"write mode = \"{default}\""))
        return default
    return mode


def _parse_scheduler(problems: list[Problem], table: dict) -> SchedulerPart | None:
    if not table:
        return None
    _unknown(problems, table, SCHEDULER_KEYS, "scheduler.")
    part = SchedulerPart()
    kind = table.get("kind")
    if kind not in SCHEDULERS:
        problems.append(Problem("scheduler.kind", f"{kind!r} is not a scheduler", 'write kind = "asha" '
                                "(or remove [scheduler] to run every trial to the end)"))
    metric = table.get("metric", part.metric)
    if metric not in TRAIN_METRICS:
        problems.append(Problem("scheduler.metric", f"{metric!r} is not a training figure",
                                f"{_did_you_mean(str(metric), TRAIN_METRICS)}use one of {', '.join(TRAIN_METRICS)}"))
    else:
        part.metric = metric
    part.mode = _mode(problems, table, "scheduler", part.metric)
    grace = table.get("grace_period", part.grace_period)
    if not isinstance(grace, int) or isinstance(grace, bool) or grace < 1:
        problems.append(Problem("scheduler.grace_period", f"= {grace!r} must be an integer >= 1 (iterations)",
                                "write e.g. grace_period = 10"))
    else:
        part.grace_period = grace
    factor = table.get("reduction_factor", part.reduction_factor)
    if not _is_number(factor) or factor <= 1:
        problems.append(Problem("scheduler.reduction_factor", f"= {factor!r} must be a number > 1",
                                "write e.g. reduction_factor = 2"))
    else:
        part.reduction_factor = float(factor)
    return part


def read_sweep_document(path: Path) -> dict:
    """The parsed TOML of a sweep file (SweepError if it is missing or not TOML)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepError(f"{path}: sweep file not found; fix: check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"{path}: cannot read the sweep file ({exc}); fix: pass a readable UTF-8 TOML file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: not valid TOML ({exc}); fix: correct the syntax at that line") from None


def parse_sweep(doc: dict, path: Path) -> SweepSpec:
    """A `SweepSpec` from a parsed sweep document (`path` names it in messages and anchors `recipe`)."""
    path = Path(path)
    problems: list[Problem] = []
    _unknown(problems, doc, TOP_KEYS, "")
    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\") or name.startswith("."):
        problems.append(Problem("name", f"= {name!r} must be a folder-safe name", 'write e.g. name = "lr"'))
        name = path.stem
    recipe = doc.get("recipe")
    recipe_path = Path()
    if not isinstance(recipe, str) or not recipe:
        problems.append(Problem("recipe", "missing" if recipe is None else f"must be a path, got {recipe!r}",
                                'write e.g. recipe = "recipes/quickstart.toml" (relative to the sweep file)'))
    else:
        recipe_path = (path.parent / recipe) if not Path(recipe).is_absolute() else Path(recipe)
        if not recipe_path.is_file():
            problems.append(Problem("recipe", f"{recipe!r} is not a file ({recipe_path})",
                                    "name an existing recipe, relative to the sweep file"))
    fixed = _table(problems, doc, "set")
    search = _table(problems, doc, "search")
    if "search" in doc and not search and isinstance(doc.get("search"), dict):
        problems.append(Problem("search", "is empty", 'list at least one key, e.g. "run.seed" = [0, 1]'))
    if "search" not in doc:
        problems.append(Problem("search", "missing", 'add a [search] table, e.g. "ppo.learning_rate" = [3e-4, 1e-3]'))
    for key, values in search.items():
        if not isinstance(values, list) or not values:
            problems.append(Problem(f"search.{key}", f"must be a non-empty list of values, got {values!r}",
                                    f"write e.g. \"{key}\" = [{toml_value(values) if not isinstance(values, list) else '...'}]"))
        elif key in fixed:
            problems.append(Problem(f"search.{key}", "is also in [set]", "remove it from one of the two tables"))
        elif len({toml_value(v) for v in values}) != len(values):
            problems.append(Problem(f"search.{key}", f"lists a value twice ({toml_value(values)})",
                                    "list each value once"))
    part = _parse_eval(problems, _table(problems, doc, "eval"))
    resources = _table(problems, doc, "resources")
    _unknown(problems, resources, RESOURCE_KEYS, "resources.")
    cpus = resources.get("cpus_per_trial", 1)
    if not _is_number(cpus) or cpus <= 0:
        problems.append(Problem("resources.cpus_per_trial", f"= {cpus!r} must be a number > 0",
                                "write e.g. cpus_per_trial = 1"))
        cpus = 1
    concurrent = resources.get("max_concurrent", 0)
    if not isinstance(concurrent, int) or isinstance(concurrent, bool) or concurrent < 0:
        problems.append(Problem("resources.max_concurrent", f"= {concurrent!r} must be an integer >= 0",
                                "write max_concurrent = 0 (as many as fit) or a positive limit"))
        concurrent = 0
    scheduler = _parse_scheduler(problems, _table(problems, doc, "scheduler"))
    if problems:
        count = f"{len(problems)} problem" + ("s" if len(problems) > 1 else "")
        raise SweepError(f"invalid sweep file {path} ({count}):\n" + "\n".join(p.line(str(path)) for p in problems))
    return SweepSpec(path=path, name=name, recipe_path=recipe_path, fixed=dict(fixed),
                     search={k: list(v) for k, v in search.items()}, eval=part, cpus_per_trial=float(cpus),
                     max_concurrent=concurrent, scheduler=scheduler, document=doc)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (SweepError listing every problem)."""
    path = Path(path)
    return parse_sweep(read_sweep_document(path), path)


def grid(spec: SweepSpec) -> list[Trial]:
    """The trials: the cartesian product of the [search] lists (last key fastest)."""
    keys = list(spec.search)
    fixed = tuple(f"{k}={toml_value(v)}" for k, v in spec.fixed.items())
    out = []
    for index, combo in enumerate(itertools.product(*(spec.search[k] for k in keys))):
        values = dict(zip(keys, combo))
        out.append(Trial(index, values, fixed + tuple(f"{k}={toml_value(v)}" for k, v in values.items())))
    return out


def trial_recipes(spec: SweepSpec, raw: dict, run_overrides: Callable[[Trial], tuple[str, ...]] | None = None) -> list:
    """Every trial's validated Recipe (from the recipe document `raw`; `run_overrides(trial)` after
    the grid's), or one SweepError listing the problems of every trial that has some (each line
    naming the trial and its values)."""
    from tscli.recipe.load import recipe_from_dict

    recipes, lines = [], []
    for trial in grid(spec):
        try:
            extra = run_overrides(trial) if run_overrides else ()
            recipes.append(recipe_from_dict(raw, str(spec.recipe_path), trial.overrides + extra,
                                            default_name=spec.recipe_path.stem))
        except RecipeError as exc:
            what = ", ".join(f"{k}={toml_value(v)}" for k, v in trial.values.items())
            for line in exc.problems:
                lines.append(f"{spec.path}: {trial.name} ({what}): {line}")
    if lines:
        unique = list(dict.fromkeys(lines))
        raise SweepError(f"invalid sweep {spec.path}: {len(unique)} problem(s) in the trials' recipes:\n"
                         + "\n".join(unique))
    return recipes
