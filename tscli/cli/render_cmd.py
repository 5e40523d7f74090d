"""`taskspace render --robot ID [--run RUN | --checkpoint PATH] [--seed S] -o episode.gif`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape

from tscli.cli.console import make_console
from tscli.cli.eval_cmd import describe_choice
from tscli.cli.options import seed_option
from tscli.eval.settings import DEFAULT_SEED

console = make_console()


def render_command(
    robot: str = typer.Option(..., "--robot", metavar="ID", help="Robot id (any robot in the registry)."),
    out: Path = typer.Option(..., "-o", "--output", metavar="FILE.gif", help="Animated GIF to write."),
    run: Optional[Path] = typer.Option(None, "--run", metavar="RUN", help="Run folder whose export/policy.pt to use."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", metavar="PATH",
                                              help="A TorchScript export or an rsl-rl checkpoint."),
    seed: int = seed_option(DEFAULT_SEED, "Scene seed."),
    set_: Optional[list[str]] = typer.Option(None, "--set", metavar="KEY=VALUE", help="Override a recipe key (repeatable)."),
    fps: float = typer.Option(10.0, "--fps", min=0.5, help="GIF frames per second."),
    every: int = typer.Option(1, "--every", min=1, help="Keep every k-th step as a frame."),
    size: str = typer.Option("480x360", "--size", metavar="WxH", help="Frame size in pixels, each side 16 to 4096."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output file."),
    robot_path: Optional[list[Path]] = typer.Option(None, "--robot-path", help="Extra folder(s) to search for robot packs."),
) -> None:
    """Render one evaluation episode (robot, obstacles, target frame, tool path) as an animated GIF."""
    from tscli.policy.source import choose_policy
    from tscli.report.gif import check_gif_path, parse_size, render_episode_gif
    from tscli.robots.registry import discover

    width, height = parse_size(size)
    check_gif_path(out, force)  # before the episode runs
    registry = discover(robot_path or ())
    registry.get(robot)
    choice = choose_policy(run, checkpoint)
    console.print(escape(describe_choice(choice)), highlight=False)
    with console.status(f"running and rendering one {escape(robot)} episode (seed {seed})"):
        result = render_episode_gif(choice.policy, robot, registry, out, seed, list(set_ or []), force,
                                    width, height, fps, every)
    o = result.trajectory.outcome
    verdict = "success" if o.get("success") else "no success"
    console.print(f"{escape(robot)}: {verdict} after {result.trajectory.steps} steps, final distance "
                  f"{o.get('final_distance_m', float('nan')):.4f} m, angle {o.get('final_angle_deg', float('nan')):.2f}°",
                  highlight=False)
    console.print(f"wrote {escape(str(out))} ({result.frames} frames)", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("render")(render_command)
