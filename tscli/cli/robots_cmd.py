"""`taskspace robots` and `taskspace robots show ID`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from tscli.cli.console import make_console
from tscli.robots.describe import check_lines, joint_rows, limits_line, pack_details, pack_summary
from tscli.robots.registry import discover

console = make_console()
RobotPathOption = typer.Option(None, "--robot-path", help="Extra folder(s) to search for robot packs.")


def _registry(robot_path: Optional[list[Path]]):
    return discover(robot_path or ())


def list_robots(
    ctx: typer.Context,
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document instead of a table."),
    robot_path: Optional[list[Path]] = RobotPathOption,
) -> None:
    """List the robots that packs provide (built-in, plugins, pack folders)."""
    if ctx.invoked_subcommand is not None:
        return
    registry = _registry(robot_path)
    if as_json:
        doc = {"robots": [pack_summary(p) for p in registry.packs.values()],
               "broken": [{"source": s, "reason": r} for s, r in registry.broken]}
        print(json.dumps(doc, indent=2))
        return
    table = Table(title="Robots")
    for col in ("id", "model", "DOF", "reach data sheet", "reach measured", "payload", "repeatability", "source"):
        table.add_column(col, justify="right" if col in ("DOF",) else "left")
    for p in registry.packs.values():
        measured = p.datasheet.reach_measured_m
        table.add_row(p.id, p.model, str(p.dof), f"{p.datasheet.reach_m * 1000:.0f} mm",
                      f"{measured * 1000:.0f} mm" if measured else "-", f"{p.datasheet.payload_kg:g} kg",
                      f"±{p.datasheet.repeatability_mm:g} mm", p.source.split(" (")[0])
    console.print(table)
    print_broken(console, registry, "broken pack")


def print_broken(out, registry, label: str) -> None:
    """One yellow line per pack the registry could not load: `label (source): reason`."""
    for source, reason in registry.broken:
        out.print(f"[yellow]{label}[/] ({escape(source)}): {escape(reason)}", highlight=False, soft_wrap=True)


def show_robot(
    robot_id: str = typer.Argument(..., help="Robot id, as listed by `taskspace robots`."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document instead of tables."),
    robot_path: Optional[list[Path]] = RobotPathOption,
) -> None:
    """Joints with limits, frames, collision model and home pose of one robot."""
    pack = _registry(robot_path).get(robot_id)
    if as_json:
        print(json.dumps(pack_details(pack), indent=2))
        return
    console.print(f"[bold]{pack.model}[/] ({pack.id}, {pack.vendor}) — {pack.dof} DOF, from {pack.source}")
    console.print(f"URDF: {pack.urdf}")
    console.print(f"frames: base {pack.base_link}, flange {pack.flange_link}, tool {pack.tool_link}")
    if pack.root_frame != pack.base_link:
        xyz = ", ".join(f"{v:.4f}" for v in pack.root_to_base_xyz_m)
        quat = ", ".join(f"{v:.4f}" for v in pack.root_to_base_quat_xyzw)
        console.print(f"URDF root: {pack.root_frame}; base at [{xyz}] m, quat xyzw [{quat}] in it", highlight=False)
    joints = Table(title="Joints")
    header, rows = joint_rows(pack)
    for col in header:
        joints.add_column(col)
    for row in rows:
        joints.add_row(*row)
    console.print(joints)
    console.print(escape(limits_line(pack)), highlight=False)
    links = Table(title="Collision model (capsules in link frames)")
    for col in ("link", "capsules", "radius (mm)", "mesh"):
        links.add_column(col)
    for link in pack.links:
        links.add_row(link.link, str(len(link.capsules)),
                      ", ".join(f"{c.radius * 1000:.0f}" for c in link.capsules), link.mesh.name)
    console.print(links)
    pairs = pack.checked_pairs()
    console.print(f"self-collision: {len(pairs)} checked pairs, {len(pack.allowed_pairs)} allowed"
                  + (f"; left to the exact check: {', '.join(f'{a}-{b}' for a, b in sorted(pack.exact_pairs))}"
                     if pack.exact_pairs else ""), highlight=False)
    if pack.fcl_check is None:
        console.print("capsules vs FCL: not recorded in this pack (taskspace add-robot records it)")
    else:
        for line, warn in check_lines(pack.fcl_check, pack.exact_pairs):
            console.print(f"[yellow]warning:[/] {line}" if warn else line, highlight=False)


def register(app: typer.Typer) -> None:
    robots = typer.Typer(help="List and inspect robot packs.", invoke_without_command=True)
    robots.callback()(list_robots)
    robots.command("show")(show_robot)
    app.add_typer(robots, name="robots")
