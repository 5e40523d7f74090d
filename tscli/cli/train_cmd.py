"""`taskspace train RECIPE [--set k=v ...] [--dry-run] [--name NAME] [--resume RUN]`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

from typing import TYPE_CHECKING

import typer
from rich.markup import escape
from rich.syntax import Syntax
from rich.table import Table

from tscli.cli.console import make_console
from tscli.errors import TaskspaceError

if TYPE_CHECKING:  # the recipe code imports torch and the env: loaded when a command runs
    from tscli.recipe import Recipe

console = make_console()

RUN_RECIPE_FILE = "recipe.toml"
"""The resolved recipe inside a run folder (what `--resume` continues with)."""


def _summary(recipe: Recipe) -> Table:
    table = Table(title=f"{recipe.run.name}: {recipe.total_steps:,} steps on {', '.join(recipe.env.robots)}")
    table.add_column("phase")
    table.add_column("max translation / step", justify="right")
    table.add_column("max rotation / step", justify="right")
    table.add_column("steps", justify="right")
    start = 0
    for phase in recipe.env.phases:
        table.add_row(phase.name, f"{phase.max_translation_m:g} m", f"{phase.max_rotation_deg:g}°",
                      f"{start:,} → {phase.until_step:,}")
        start = phase.until_step
    table.caption = (f"{recipe.env.num_envs} envs × {recipe.ppo.num_steps_per_env} steps = "
                     f"{recipe.steps_per_iteration:,} samples/iteration, {recipe.num_iterations} iterations, "
                     f"{recipe.ppo.num_mini_batches} mini-batches of {recipe.mini_batch_size:,}, "
                     f"{recipe.ppo.num_learning_epochs} epochs")
    return table


def _env_split(recipe: Recipe) -> str:
    """"id count, ..." as the env will split num_envs over the robots (empty if the env is absent)."""
    try:
        from tscli.env.reach_env import split_envs
    except ImportError:
        return ""
    counts = split_envs(recipe.env.num_envs, len(recipe.env.robots), list(recipe.env.robot_weights))
    return ", ".join(f"{robot} {count}" for robot, count in zip(recipe.env.robots, counts))


def _print_dry_run(recipe: Recipe, source: Path) -> None:
    from tscli.recipe import dump_recipe, to_rsl_rl_config

    console.print(f"[green]valid[/] recipe {escape(str(source))}", highlight=False)
    console.print(_summary(recipe))
    split = _env_split(recipe)
    if split:
        console.print(f"envs per robot: {split}", highlight=False)
    console.rule("resolved recipe")
    console.print(Syntax(dump_recipe(recipe), "toml", theme="ansi_dark", background_color="default"))
    console.rule("rsl-rl OnPolicyRunner config")
    console.print(Syntax(json.dumps(to_rsl_rl_config(recipe), indent=2), "json", theme="ansi_dark",
                         background_color="default"))


def train(
    recipe_path: Optional[Path] = typer.Argument(None, metavar="RECIPE",
                                                 help="Recipe TOML file, e.g. recipes/quickstart.toml."),
    set_: Optional[list[str]] = typer.Option(None, "--set", metavar="KEY=VALUE",
                                             help="Override a recipe key, value in TOML (repeatable), "
                                                  "e.g. --set ppo.learning_rate=1e-3 --set 'env.robots=[\"crx10ia\"]'."),
    dry_run: bool = typer.Option(False, "--dry-run",
                                 help="Validate, print the resolved recipe and its rsl-rl config, and exit."),
    name: Optional[str] = typer.Option(None, "--name", help="Run name (same as --set run.name=NAME)."),
    resume: Optional[Path] = typer.Option(None, "--resume", metavar="RUN",
                                          help="Continue an interrupted run folder with its own recipe."),
) -> None:
    """Train a policy with rsl-rl PPO from a recipe (see docs/recipes.md)."""
    from tscli.train.interrupt import sticky_interrupt

    with sticky_interrupt():  # before the heavy imports: a Ctrl-C that one of them swallows still ends the command
        _train(recipe_path, set_, dry_run, name, resume)


def _train(recipe_path: Optional[Path], set_: Optional[list[str]], dry_run: bool, name: Optional[str],
           resume: Optional[Path]) -> None:
    from tscli.recipe import load_recipe

    overrides = list(set_ or [])
    if name is not None:
        overrides.append(f"run.name={json.dumps(name)}")
    if resume is not None:
        if set_:
            raise TaskspaceError(f"--resume {resume}: a resumed run keeps its own recipe; fix: drop --set")
        source = resume / RUN_RECIPE_FILE
        if not source.is_file():
            raise TaskspaceError(f"{source}: no resolved recipe there; fix: pass a run folder (runs/<name>-<time>/)")
        recipe = load_recipe(source, [f"run.name={json.dumps(name)}"] if name else [])
    elif recipe_path is None:
        raise TaskspaceError("no recipe given; fix: taskspace train recipes/quickstart.toml (or --resume RUN)")
    else:
        source = recipe_path
        recipe = load_recipe(recipe_path, overrides)

    if dry_run:
        _print_dry_run(recipe, source)
        return

    from tscli.cli.train_progress import TrainProgress
    from tscli.train.resume import resume_point, resumed_progress
    from tscli.train.distributed import ranks_from_env
    from tscli.train.trainer import check_device, check_memory, check_run_folder_writable, train_run

    check_device(recipe.run.device, str(source))
    check_memory(recipe, str(source))
    point = resume_point(resume, recipe) if resume is not None else None
    if ranks_from_env().main:
        check_run_folder_writable(recipe, point, str(source))

    if not ranks_from_env().main:  # a torchrun rank > 0: rank 0 shows the progress and writes the run folder
        if train_run(recipe, source, name=name, resume=point).interrupted:
            raise typer.Exit(130)
        return
    first_phase = recipe.env.phases[0].name
    with TrainProgress(console, recipe.total_steps, first_phase, every=recipe.run.log_interval) as progress:
        if point is not None:
            progress.start_at(resumed_progress(point, recipe))
        result = train_run(recipe, source, name=name, resume=point, on_progress=progress.update)
    run_dir = getattr(result, "run_dir", None)
    if getattr(result, "interrupted", False):
        console.print(f"[yellow]interrupted[/]: checkpoint written; continue with "
                      f"[bold]taskspace train --resume {escape(str(run_dir))}[/]", highlight=False)
        raise typer.Exit(130)
    console.print(f"[green]done[/]: run folder {escape(str(run_dir))}", highlight=False)
    if progress.last:
        console.print(f"last iteration: {progress.summary()}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("train")(train)
