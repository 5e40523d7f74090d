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
"phases[1].until_step" works). `load_sweep` reads the file's tables as the dataclasses below
through `tscli.toml_reader` and reports every problem of the file at once, one line each in the
recipe's style (file: key: problem; fix: ...); `trial_recipes` builds and validates every
trial's recipe before anything runs.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal

from tscli.errors import RecipeError, TaskspaceError
from tscli.toml_reader import TomlReader, key, toml_value


class SweepError(TaskspaceError):
    """A sweep file or sweep folder that cannot be run; the message lists every problem, one per line."""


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

    robots: list[str] = key(factory=list, example='["crx10ia", "gofa5"]')
    episodes: int = 500
    seed: int = 1000
    metric: Literal[EVAL_METRICS] = key("success_rate", noun="per-robot eval figure")  # type: ignore[valid-type]
    mode: str = "max"


@dataclass
class SchedulerPart:
    """An early-stopping scheduler on the training figure `metric` (ASHA)."""

    kind: Literal[SCHEDULERS] = key("asha", noun="scheduler")  # type: ignore[valid-type]
    metric: Literal[TRAIN_METRICS] = key("success_rate", noun="training figure")  # type: ignore[valid-type]
    mode: str = "max"
    grace_period: int = 1
    reduction_factor: float = 2.0


@dataclass
class _Resources:
    """The [resources] table."""

    cpus_per_trial: float = 1.0
    max_concurrent: int = key(0, bound=">=0", example="0 (as many as fit) or a positive limit")


@dataclass
class _SweepFile:
    """A sweep file's keys as written (checked by `parse_sweep`)."""

    name: str | None = key(None, example='"lr"')
    recipe: str | None = key(None, example='"recipes/quickstart.toml" (relative to the sweep file)', nonempty=True)
    set: dict[str, Any] = field(default_factory=dict)
    search: dict[str, Any] | None = None
    eval: EvalPart = field(default_factory=EvalPart)
    resources: _Resources = field(default_factory=_Resources)
    scheduler: SchedulerPart | None = None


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


def _mode(r: TomlReader, part: EvalPart | SchedulerPart, raw: dict, prefix: str) -> None:
    """`part.mode`: as written ("max" or "min"), else max for success rates and min for the rest."""
    default = "max" if part.metric.endswith("success_rate") else "min"
    if "mode" not in raw:
        part.mode = default
    elif part.mode not in ("max", "min"):
        r.problem(f"{prefix}.mode", f"'{part.mode}' must be \"max\" or \"min\"", f"write mode = \"{default}\"")
        part.mode = default


def _eval(r: TomlReader, part: EvalPart, raw: dict, path: str) -> EvalPart:
    """[eval] past its types: robot ids not empty, episodes and seed in range, the mode."""
    if not all(part.robots):
        r.problem("eval.robots", f"has an empty robot id ({toml_value(raw['robots'])})",
                  'write e.g. robots = ["crx10ia", "gofa5"] (taskspace robots lists them)')
        part.robots = []
    for name, low in (("episodes", 1), ("seed", 0)):
        value = getattr(part, name)
        if value < low or (name == "seed" and value >= 2**32):
            top = " to 2^32 - 1" if name == "seed" else ""
            r.problem(f"eval.{name}", f"= {value} must be an integer from {low}{top}",
                      f"write e.g. {name} = {getattr(EvalPart, name)}")
            setattr(part, name, getattr(EvalPart, name))
    _mode(r, part, raw, "eval")
    return part


def _scheduler(r: TomlReader, part: SchedulerPart, raw: dict, path: str) -> SchedulerPart | None:
    """[scheduler] past its types (None when empty): kind given, the mode, grace period and reduction in range."""
    if not raw:
        return None
    if "kind" not in raw:
        r.missing("scheduler.kind", 'kind = "asha"',
                  "[scheduler] (or remove [scheduler] to run every trial to the end)")
    _mode(r, part, raw, "scheduler")
    if part.grace_period < 1:
        r.problem("scheduler.grace_period", f"= {part.grace_period} must be an integer >= 1 (iterations)",
                  "write e.g. grace_period = 10")
    if part.reduction_factor <= 1:
        r.problem("scheduler.reduction_factor", f"= {toml_value(raw['reduction_factor'])} must be a number > 1",
                  "write e.g. reduction_factor = 2")
    return part


def _resources(r: TomlReader, part: _Resources, raw: dict, path: str) -> _Resources:
    """[resources] past its types: cpus_per_trial > 0."""
    if part.cpus_per_trial <= 0:
        r.problem("resources.cpus_per_trial", f"= {toml_value(raw['cpus_per_trial'])} must be a number > 0",
                  "write e.g. cpus_per_trial = 1")
        part.cpus_per_trial = 1.0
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
    r = TomlReader(builders={EvalPart: _eval, SchedulerPart: _scheduler, _Resources: _resources})
    keys = r.table(doc, _SweepFile, "", "")
    recipe_path = Path()
    if keys.recipe is None:
        if "recipe" not in doc:
            r.missing("recipe", 'recipe = "recipes/quickstart.toml" (relative to the sweep file)', "")
    else:
        recipe_path = (path.parent / keys.recipe) if not Path(keys.recipe).is_absolute() else Path(keys.recipe)
        if not recipe_path.is_file():
            r.problem("recipe", f"{keys.recipe!r} is not a file ({recipe_path})",
                      "name an existing recipe, relative to the sweep file")
    name = path.stem if keys.name is None else keys.name
    if not name or any(c in name for c in "/\\") or name.startswith("."):
        r.problem("name", f"= {toml_value(name)} must be a folder-safe name", 'write e.g. name = "lr"')
        name = path.stem
    fixed, search = keys.set, keys.search
    if search is None:
        if "search" not in doc:
            r.problem("search", "missing", 'add a [search] table, e.g. "ppo.learning_rate" = [3e-4, 1e-3]')
        search = {}
    elif not search:
        r.problem("search", "is empty", 'list at least one key, e.g. "run.seed" = [0, 1]')
    for swept, values in search.items():
        if not isinstance(values, list) or not values:
            r.problem(f"search.{swept}", f"must be a non-empty list of values, got {toml_value(values)}",
                      f"write e.g. \"{swept}\" = [{toml_value(values) if not isinstance(values, list) else '...'}]")
        elif swept in fixed:
            r.problem(f"search.{swept}", "is also in [set]", "remove it from one of the two tables")
        elif len({toml_value(v) for v in values}) != len(values):
            r.problem(f"search.{swept}", f"lists a value twice ({toml_value(values)})", "list each value once")
    if r.problems:
        count = f"{len(r.problems)} problem" + ("s" if len(r.problems) > 1 else "")
        raise SweepError(f"invalid sweep file {path} ({count}):\n" + "\n".join(p.line(str(path)) for p in r.problems))
    return SweepSpec(path=path, name=name, recipe_path=recipe_path, fixed=dict(fixed),
                     search={k: list(v) for k, v in search.items()}, eval=keys.eval,
                     cpus_per_trial=float(keys.resources.cpus_per_trial),
                     max_concurrent=keys.resources.max_concurrent, scheduler=keys.scheduler, document=doc)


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
