"""`taskspace ik`: global IK for target poses given on the command line or in a JSON file."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from tscli.cli.console import make_console
from tscli.cli.options import seed_option
from tscli.errors import TaskspaceError
from tscli.robots.registry import get_pack

console = make_console()

UNSOLVED_EXIT = 1
"""Exit code when a pose is not solved (unless --allow-unsolved)."""


def ik_command(
    robot: str = typer.Option(..., "--robot", help="Robot id, as listed by `taskspace robots`."),
    pose: Optional[tuple[float, float, float, float, float, float, float]] = typer.Option(
        None, "--pose", help="One target: X Y Z QX QY QZ QW (m, unit quaternion) in the robot base frame."
    ),
    poses: Optional[Path] = typer.Option(
        None, "--poses", help=escape('JSON file: a list of {"position": [x, y, z], "quat_xyzw": [qx, qy, qz, qw]}.')
    ),
    link: Optional[str] = typer.Option(None, "--link", help="Frame the poses are for (default: the pack's tool link)."),
    seed: int = seed_option(0, "Random seed of the restarts."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list, one entry per pose, in order."),
    allow_unsolved: bool = typer.Option(False, "--allow-unsolved",
                                        help="Exit 0 even if a pose is not solved (default: exit 1)."),
    robot_path: Optional[list[Path]] = typer.Option(None, "--robot-path", help="Extra folder(s) to search for robot packs."),
) -> None:
    """Solve inverse kinematics (random restarts, joint limits enforced) for target poses.

    The poses are solved as one batch on one torch thread. Exits 1 when a pose is not solved (the
    results are printed all the same), unless --allow-unsolved.
    """
    from tscli.ik.user_poses import check_pose, read_pose_file

    if (pose is None) == (poses is None):
        raise TaskspaceError("give exactly one of --pose X Y Z QX QY QZ QW or --poses FILE.json")
    if pose is not None:
        p, q = check_pose(pose[:3], pose[3:], "--pose")
        positions, quats = [p], [q]
    else:
        positions, quats = read_pose_file(poses)
    pack = get_pack(robot, robot_path or ())
    solutions = _solve_one_thread(pack, positions, quats, link, seed)
    failed = sum(not s.converged for s in solutions)
    if as_json:
        print(json.dumps([s.to_json() for s in solutions], indent=2))
        if failed and not allow_unsolved:
            raise typer.Exit(UNSOLVED_EXIT)
        return
    frame = link or pack.tool_link
    table = Table(title=escape(f"IK for {pack.id} ({frame} in {pack.base_link})"))
    table.add_column("#", justify="right")
    table.add_column("converged")
    table.add_column("joints (deg, " + " ".join(pack.joint_names) + ")")
    table.add_column("pos err (mm)", justify="right")
    table.add_column("angle err (deg)", justify="right")
    table.add_column("flags")
    for i, s in enumerate(solutions):
        flags = [name for name, on in (("joint limit", s.limited_by_joint_limit), ("singular", s.singular)) if on]
        table.add_row(
            str(i),
            "[green]yes[/]" if s.converged else "[red]no[/]",
            " ".join(f"{math.degrees(v):.2f}" for v in s.joints),
            f"{s.position_error_m * 1000:.4f}",
            f"{math.degrees(s.angle_error_rad):.4f}",
            ", ".join(flags) or "-",
        )
    console.print(table)
    if failed:
        console.print(f"[yellow]{failed} of {len(solutions)} poses not solved[/] (unreachable, or out of joint limits)"
                      + ("" if allow_unsolved else "; exit code 1 (--allow-unsolved: 0)"), highlight=False)
        if not allow_unsolved:
            raise typer.Exit(UNSOLVED_EXIT)


def _solve_one_thread(pack, positions, quats, link, seed):
    """`solve_poses` at 1 torch thread (the caller's thread count restored after).

    The batched solve is hundreds of small torch ops, whose cost is per-op overhead: a second
    thread only adds synchronisation, and with another job on the second core of the 2-core
    development machine 1 000 poses took 4.2-4.9 s at 2 threads against 1.1-1.5 s at 1.
    """
    import torch

    from tscli.ik.user_poses import solve_poses

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return solve_poses(pack, positions, quats, link=link, seed=seed)
    finally:
        torch.set_num_threads(previous)


def register(app: typer.Typer) -> None:
    app.command("ik")(ik_command)
