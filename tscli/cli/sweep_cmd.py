"""`taskspace sweep SWEEP.toml [--address ADDR] [--resume DIR] [--dry-run] [--robot-path P]`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from tscli.cli.console import make_console
from tscli.errors import TaskspaceError

console = make_console()


LISTED_HEAD, LISTED_TAIL = 40, 5
"""A dry run lists the first LISTED_HEAD and the last LISTED_TAIL trials of a larger grid (one row
says how many are left out; every trial is still checked)."""


def _trial_table(spec, recipes) -> Table:
    from tscli.recipe.toml_text import toml_value
    from tscli.sweep.spec import grid

    table = Table(title=f"sweep {spec.name}: {len(recipes):,} trials of {spec.recipe_path}")
    table.add_column("trial")
    for key in spec.search:
        table.add_column(key, justify="right")
    table.add_column("steps", justify="right")
    table.add_column("iterations", justify="right")
    rows = list(zip(grid(spec), recipes))
    if len(rows) > LISTED_HEAD + LISTED_TAIL + 1:
        left_out = len(rows) - LISTED_HEAD - LISTED_TAIL
        rows = rows[:LISTED_HEAD] + [None] + rows[-LISTED_TAIL:]
    for row in rows:
        if row is None:
            table.add_row(f"… {left_out:,} more", *([""] * (len(spec.search) + 2)))
            continue
        trial, recipe = row
        table.add_row(trial.name, *(toml_value(v) for v in trial.values.values()), f"{recipe.total_steps:,}",
                      str(recipe.num_iterations))
    ev = spec.eval
    table.caption = (f"eval: {ev.metric} ({ev.mode}) over {', '.join(ev.robots) or 'the recipe robots'}, "
                     f"{ev.episodes} episodes, seed {ev.seed}; {spec.cpus_per_trial:g} CPU(s) per trial"
                     + (f", ASHA on training {spec.scheduler.metric}" if spec.scheduler else ""))
    return table


def sweep(
    sweep_file: Optional[Path] = typer.Argument(None, metavar="SWEEP.toml", help="Sweep file (see docs/sweeps-and-clusters.md)."),
    address: Optional[str] = typer.Option(None, "--address", metavar="ADDR",
                                          help="Run on the Ray cluster at ADDR (default: $RAY_ADDRESS; else a local Ray)."),
    resume: Optional[Path] = typer.Option(None, "--resume", metavar="DIR",
                                          help="Continue an interrupted sweep folder (finished trials are not run again)."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Check the sweep file and every trial's recipe, list the trials, exit."),
    output_dir: Path = typer.Option(Path("sweeps"), "--output-dir", metavar="DIR", help="Where new sweep folders go."),
    robot_path: Optional[list[Path]] = typer.Option(None, "--robot-path", help="Extra folder(s) to search for robot packs."),
) -> None:
    """Train a grid of recipe variants on Ray Tune, evaluate each, and rank them (results.csv, report.md)."""
    from tscli.cluster import ray_address, ray_session, worker_robot_paths
    from tscli.sweep.spec import load_sweep
    from tscli.sweep.tune_run import check_trials, load_plan, new_sweep_dir, prepare

    paths = tuple(worker_robot_paths(robot_path or ()))
    if resume is not None:
        plan = load_plan(resume, sweep_file, paths)
    elif sweep_file is None:
        raise TaskspaceError("no sweep file given; fix: taskspace sweep SWEEP.toml (or --resume sweeps/<name>-<time>)")
    else:
        from tscli.recipe.load import read_recipe_document
        from tscli.sweep.trial import SweepPlan

        spec = load_sweep(sweep_file)
        # the trials as they will run, validated before a sweep folder exists
        plan = SweepPlan(spec, read_recipe_document(spec.recipe_path), str(output_dir.absolute() / "<new>"), paths)
    recipes = check_trials(plan)
    if dry_run:
        console.print(f"[green]valid[/] sweep {escape(str(sweep_file or resume))}: {len(recipes):,} trials",
                      highlight=False)
        console.print(_trial_table(plan.spec, recipes))
        return
    address = ray_address(address)
    with ray_session(None, address):  # the cluster answers before a sweep folder exists
        if resume is None:
            plan = prepare(plan.spec, new_sweep_dir(plan.spec, output_dir), paths)
        _run(plan, recipes, address, resume is not None)


def _run(plan, recipes, address: str | None, resuming: bool) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from tscli.recipe.toml_text import toml_value
    from tscli.sweep.results import write_results
    from tscli.sweep.spec import grid
    from tscli.sweep.tune_run import resume_sweep, run_sweep

    where = f"the Ray cluster at {address}" if address else "a local Ray instance"
    verb = "resuming" if resuming else "sweep"
    console.print(f"{verb} {escape(plan.spec.name)}: {len(recipes)} trials on {escape(where)}, folder "
                  f"{escape(plan.sweep_dir)}", highlight=False)
    trials = grid(plan.spec)
    with Progress(TextColumn("{task.fields[label]}", markup=False), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.fields[status]}", markup=False), TimeElapsedColumn(), console=console) as progress:
        tasks = {t.index: progress.add_task("", total=r.num_iterations, label=f"{t.name} "
                                            + " ".join(f"{k}={toml_value(v)}" for k, v in t.values.items()),
                                            status="", start=False)
                 for t, r in zip(trials, recipes)}
        if resuming:  # the trials a resumed sweep does not run again, shown as they ended
            from tscli.sweep.trial import DONE, read_record

            for t in trials:
                record = read_record(plan.sweep_dir, t)
                if record.get("status") in DONE:
                    metric = record.get("metric")
                    progress.start_task(tasks[t.index])
                    progress.update(tasks[t.index], completed=progress.tasks[tasks[t.index]].total,
                                    status=f"{record['status']} earlier" + (f", {plan.spec.eval.metric} {metric:.4g}"
                                                                           if isinstance(metric, (int, float)) else ""))

        def on_event(kind: str, k: int, data: dict) -> None:
            task = tasks[k]
            if kind == "result":
                progress.start_task(task)
                if "eval_metric" in data:
                    progress.update(task, status=f"{plan.spec.eval.metric} {data['eval_metric']:.4g}")
                else:
                    it = int(data.get("iteration", 0))
                    progress.update(task, completed=it, status=f"train success {data.get('train_success_rate', 0):.2f}")
            elif kind == "complete":
                progress.update(task, completed=progress.tasks[task].total)
            elif kind == "error":
                progress.update(task, status=f"error: {data.get('error', '')}"[:80])

        outcome = (resume_sweep if resuming else run_sweep)(plan, address, on_event)
    doc = write_results(plan, outcome.wall_time_s)
    sweep_dir = Path(plan.sweep_dir)
    console.print(f"wrote {escape(str(sweep_dir / 'results.csv'))}, results.json, report.md", highlight=False)
    if doc["best"] is not None:
        b = doc["best"]
        console.print(f"best: trial{b['trial']:03d} ({', '.join(f'{k}={toml_value(v)}' for k, v in b['values'].items())}) "
                      f"{plan.spec.eval.metric} = {b['metric']:.4g}, run folder {escape(str(sweep_dir / 'best'))}",
                      highlight=False)
    failed = [t for t in doc["trials"] if t["status"] == "error"]
    for t in failed:
        console.print(f"[red]{t['name']} failed[/]: {escape(str(t.get('error') or ''))}", highlight=False, soft_wrap=True)
    if outcome.interrupted:
        console.print(f"[yellow]interrupted[/]: continue with [bold]taskspace sweep --resume {escape(str(sweep_dir))}[/]",
                      highlight=False)
        raise typer.Exit(130)
    if failed:
        console.print(f"{len(failed)} trial(s) failed; their errors are in {escape(str(sweep_dir / 'tune'))}/trial<k>/"
                      f"error.txt; taskspace sweep --resume {escape(str(sweep_dir))} runs them again", highlight=False)
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.command("sweep")(sweep)
