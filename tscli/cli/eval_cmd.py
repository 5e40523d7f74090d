"""`taskspace eval --robot ID|all [--run RUN | --checkpoint PATH] [--episodes N] [--seed S] [--json OUT]
[--workers N | --address ADDR]`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from tscli.cli.console import make_console
from tscli.cli.eval_table import robot_table
from tscli.cli.options import seed_option
from tscli.cli.robots_cmd import print_broken
from tscli.eval.settings import DEFAULT_SEED, EvalSettings
from tscli.robots.registry import discover, robot_ids

console = make_console()


def robot_list(robot: str, registry) -> list[str]:
    """`all` → every robot of the registry; else the comma-separated ids (each checked); RegistryError
    when the value names none."""
    ids = robot_ids(robot, registry.packs)
    for robot_id in ids:
        registry.get(robot_id)
    return ids


def describe_choice(choice) -> str:
    p = choice.policy
    where = {"run": "run", "checkpoint": f"checkpoint ({p.kind})", "newest run": "newest run under runs/",
             "shared policy": "the shared policy shipped with taskspace"}[choice.how]
    text = f"policy: {where}: {p.source}"
    if choice.skipped:
        text += f" (skipped {len(choice.skipped)} newer run(s) without export/policy.pt)"
    return text


def eval_command(
    robot: str = typer.Option(..., "--robot", metavar="ID|all", help="Robot id, comma-separated ids, or 'all' (every robot in the registry)."),
    run: Optional[Path] = typer.Option(None, "--run", metavar="RUN", help="Run folder whose export/policy.pt to evaluate."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", metavar="PATH",
                                              help="A TorchScript export (.pt) or an rsl-rl checkpoint (RUN/checkpoints/model_<i>.pt)."),
    episodes: int = typer.Option(100, "--episodes", "-n", min=1, help="Episodes per robot."),
    seed: int = seed_option(DEFAULT_SEED, "Scene seed (start pool, targets, obstacles)."),
    json_out: Optional[Path] = typer.Option(None, "--json", metavar="OUT", help="Also write the results as JSON to OUT."),
    set_: Optional[list[str]] = typer.Option(None, "--set", metavar="KEY=VALUE",
                                             help="Override a key of the policy's recipe (repeatable), e.g. --set env.episode_length=200."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing --json file."),
    robot_path: Optional[list[Path]] = typer.Option(None, "--robot-path", help="Extra folder(s) to search for robot packs."),
    workers: int = typer.Option(1, "--workers", "-w", min=1,
                                help="Run the chunks of 500 episodes on a local Ray instance with N workers (same JSON as 1)."),
    address: Optional[str] = typer.Option(None, "--address", metavar="ADDR",
                                          help="Run on the Ray cluster at ADDR (default: $RAY_ADDRESS if set)."),
) -> None:
    """Evaluate the deterministic policy on N fresh seeded scenes per robot (any robot in the registry)."""
    from tscli.cluster import ray_address, ray_session, warm_up
    from tscli.output_paths import check_output_file

    if json_out is not None:  # every output is checked before the evaluation starts
        check_output_file(json_out, "--json", force, example="eval.json")
    registry = discover(robot_path or ())
    robots = robot_list(robot, registry)
    if robot == "all":
        print_broken(console, registry, "skipped broken pack")
    address = ray_address(address)
    args = (run, checkpoint, episodes, seed, json_out, set_, force, robot_path, workers, address, registry, robots)
    if workers == 1 and not address:
        _evaluate(*args)
        return
    with ray_session(workers, address) as ray:
        warm_up(ray, ["tscli.eval.sharded"])  # the workers import torch and the env while this process loads the policy
        _evaluate(*args)


def _evaluate(run, checkpoint, episodes, seed, json_out, set_, force, robot_path, workers, address, registry,
              robots) -> None:
    from tscli.cluster import worker_robot_paths
    from tscli.output_paths import check_writable_folder
    from tscli.policy.recipe import eval_recipe
    from tscli.eval.results import EVAL_DIR, evaluate, save_in_run, write_eval_json  # torch, the env: on use
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy

    choice = choose_policy(run, checkpoint)
    run_dir = choice.policy.run_dir
    save_run = run_dir is not None and Path(run_dir).resolve() != SHARED_POLICY_DIR
    if save_run:
        check_writable_folder(Path(run_dir) / EVAL_DIR, f"the eval is saved in {Path(run_dir) / EVAL_DIR}",
                              "make the run folder writable, or evaluate a copy of it")
    console.print(escape(describe_choice(choice)), highlight=False)
    if address:
        console.print(f"on the Ray cluster at {escape(address)}", highlight=False)
    elif workers > 1:
        console.print(f"on a local Ray instance, {workers} workers", highlight=False)
    settings = EvalSettings(episodes=episodes, seed=seed, overrides=list(set_ or []))
    recipe = eval_recipe(choice.policy.recipe_path, settings.overrides)
    with Progress(TextColumn("{task.fields[robot]}", style="bold", markup=False), BarColumn(), MofNCompleteColumn(),
                  TextColumn("episodes"), TimeElapsedColumn(), TimeRemainingColumn(), console=console,
                  transient=True) as progress:
        tasks: dict[str, int] = {}

        def on_robot(robot_id: str) -> None:
            tasks[robot_id] = progress.add_task("", total=episodes, robot=robot_id)

        def on_progress(robot_id: str, done: int, total: int) -> None:
            progress.update(tasks[robot_id], completed=done)

        def on_result(result) -> None:
            progress.update(tasks[result.robot_id], completed=episodes)
            progress.console.print(robot_table(result.robot_id, {**result.metrics}))
            progress.console.print(f"  {result.wall_time_s:.1f} s, {result.env_steps:,} env steps", style="dim")

        doc = evaluate(choice.policy, robots, settings, registry, on_robot, on_progress, on_result, recipe,
                       workers=workers, address=address, robot_paths=worker_robot_paths(robot_path or ()))
    if save_run:
        for path in save_in_run(doc, run_dir):
            console.print(f"saved {escape(str(path))}", highlight=False)
    if json_out is not None:
        write_eval_json(doc, json_out, force=force)
        console.print(f"wrote {escape(str(json_out))}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_command)
