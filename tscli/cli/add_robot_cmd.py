"""`taskspace add-robot URDF`: import a third-party URDF as a robot pack (thin CLI over importer)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table


console = Console()


def add_robot(
    urdf: Path = typer.Argument(..., help="The URDF file (expanded xacro)."),
    robot_id: Optional[str] = typer.Option(None, "--id", help="Pack id (default: the URDF's robot name)."),
    base_link: Optional[str] = typer.Option(None, "--base-link", help="First link of the chain (default: the root)."),
    tip_link: Optional[str] = typer.Option(
        None, "--tip-link", help="Tool link, end of the chain (default: end of the unique longest movable chain)."),
    out: Optional[Path] = typer.Option(
        None, "--out", help="Write DIR/<id> (default: the per-user pack folder); list it with --robot-path DIR."),
    force: bool = typer.Option(False, "--force", help="Replace an existing pack folder at the destination."),
    samples: int = typer.Option(5000, "--samples", help="Random configurations for the allowed-collision pairs."),
    max_faces: Optional[int] = typer.Option(
        None, "--max-faces", help="Face budget per link collision mesh (default 2000)."),
    vendor: Optional[str] = typer.Option(
        None, "--vendor", help="Vendor name for robot.toml (default: unknown); FANUC, ABB or \"Universal Robots\" "
                               "make `simulate --program auto` write that vendor's program."),
    j23_factor: Optional[int] = typer.Option(
        None, "--j23-factor", min=-1, max=1, metavar="-1|0|1",
        help="FANUC's J2/J3 interaction for robot.toml (controller J3 = J3_urdf - factor * J2_urdf; ROS-Industrial's "
             "J23_factor for the model): FANUC programs need it."),
    model: Optional[str] = typer.Option(None, "--model", help="Model name for robot.toml (default: robot name)."),
    robot_path: Optional[list[Path]] = typer.Option(
        None, "--robot-path", help="Extra pack folder(s) searched when checking that the id is new."),
    max_capsules: Optional[int] = typer.Option(None, "--max-capsules", help="Most capsules fitted to one link (default 6)."),
    check_samples: Optional[int] = typer.Option(
        None, "--check-samples", help="Random configurations for the capsule-vs-FCL check (default 2000; 0: skip it)."),
    srdf: Optional[Path] = typer.Option(
        None, "--srdf", help="MoveIt SRDF: planning group chain -> base/tip, group_state -> home, "
                             "disable_collisions -> the allowed pairs (instead of sampled ones)."),
    group: Optional[str] = typer.Option(None, "--group", help="SRDF planning group (default: the only one with a chain)."),
    home_state: Optional[str] = typer.Option(
        None, "--home-state", help="SRDF group_state used as home (default: the group's first)."),
    joint_limits: Optional[Path] = typer.Option(
        None, "--joint-limits", metavar="FILE",
        help="MoveIt joint_limits.yaml: acceleration (and jerk) limits for the pack; its velocity limits replace "
             "the URDF's."),
    collision_urdf: Optional[Path] = typer.Option(
        None, "--collision-urdf", metavar="FILE",
        help="A second URDF of the robot whose <collision> elements (spheres, boxes, cylinders, meshes) are the "
             "fast check's geometry instead of fitted capsules, grown to hold the meshes."),
) -> None:
    """Import a URDF as a robot pack: meshes, chain, limits, allowed pairs, reach and home pose."""
    from tscli.collision.capsule_fit import DEFAULT_MAX_CAPSULES  # heavy imports only when the command runs
    from tscli.output_paths import check_writable_folder
    from tscli.robots.describe import check_lines, joint_rows, limits_line
    from tscli.importer import DEFAULT_CHECK_SAMPLES, ImportOptions, import_robot
    from tscli.importer.simplify import DEFAULT_MAX_FACES
    from tscli.robots.registry import user_pack_dir

    if out is not None:
        check_writable_folder(out, f"--out {out}", fix="choose an --out folder you can write to")
    else:
        check_writable_folder(user_pack_dir(), f"the pack folder {user_pack_dir()}",
                              fix="pass --out DIR with a folder you can write to")
    max_faces = DEFAULT_MAX_FACES if max_faces is None else max_faces
    max_capsules = DEFAULT_MAX_CAPSULES if max_capsules is None else max_capsules
    check_samples = DEFAULT_CHECK_SAMPLES if check_samples is None else check_samples
    with console.status("importing, sampling collisions and reach..."):
        report = import_robot(ImportOptions(
            urdf=urdf, robot_id=robot_id, base_link=base_link, tip_link=tip_link, out_dir=out, force=force,
            acm_samples=samples, max_faces=max_faces, vendor=vendor, model=model,
            robot_paths=tuple(robot_path or ()), max_capsules=max_capsules, check_samples=check_samples,
            srdf=srdf, group=group, home_state=home_state, joint_limits=joint_limits, collision_urdf=collision_urdf,
            j23_factor=j23_factor,
        ))
    pack = report.pack
    reach = pack.datasheet.reach_measured_m
    console.print(f"[bold green]added[/] [bold]{pack.id}[/] ({pack.model}): {pack.dof} DOF, "
                  f"{pack.base_link} -> {pack.tool_link} (flange {pack.flange_link})", highlight=False)
    table = Table(title="Joints")
    header, rows = joint_rows(pack)
    for col in header:
        table.add_column(col)
    for row in rows:
        table.add_row(*row)
    console.print(table)
    console.print(limits_line(pack), highlight=False, markup=False)
    meshes = ", ".join(f"{link} {a}->{b}" for link, (a, b) in report.faces.items())
    console.print(f"collision meshes (faces read -> simplified): {meshes}", highlight=False)
    console.print(f"reach measured: {reach * 1000:.0f} mm" if reach else "reach measured: -", highlight=False)
    console.print(f"self-collision: {len(pack.allowed_pairs)} allowed pairs, {len(pack.checked_pairs())} checked"
                  + (f" ({len(pack.exact_pairs)} of them by the exact check only)" if pack.exact_pairs else ""),
                  highlight=False)
    if report.srdf_pairs is not None:
        _srdf_lines(report)
    capsules = ", ".join(f"{link.link} {len(link.capsules)}" for link in pack.links)
    console.print(f"capsules per link: {capsules}", highlight=False)
    if pack.exact_pairs and report.allowed is not None:
        pairs = ", ".join(f"{a}-{b} ({report.allowed.touch_comment((a, b))})" for a, b in sorted(pack.exact_pairs))
        console.print(f"[yellow]note:[/] left to the exact check (the capsule check skips them; the two-level verdict "
                      f"decides them on the meshes): {pairs}", highlight=False)
    if report.check is not None:
        for line, warn in check_lines(report.check, pack.exact_pairs):
            console.print(f"[yellow]warning:[/] {line}" if warn else line, highlight=False)
    for note in report.notes[2:]:
        console.print(f"[dim]note:[/] {note}", highlight=False)
    hint = f" (list it with: taskspace robots --robot-path {out})" if out is not None else ""
    console.print(f"written to {report.destination}{hint}", highlight=False, soft_wrap=True)


def _srdf_lines(report) -> None:
    """What the SRDF decided: home, allowed pairs against the sampled ones, capsule-hostile pairs."""
    from tscli.robots.pack import pair_key

    pack, allowed, sampled = report.pack, report.allowed, report.sampled
    if report.home_state and report.home_source == "given":
        console.print(f"home: the SRDF's group_state {report.home_state!r} (free on the meshes)", highlight=False)
    elif report.home_state:
        console.print(f"[yellow]warning:[/] the SRDF's group_state {report.home_state!r} collides on the meshes; "
                      f"home is the first free candidate instead", highlight=False)
    if sampled is not None:
        extra = sorted(sampled.pairs - allowed.pairs)
        fewer = sorted(allowed.pairs - sampled.pairs)
        console.print(f"allowed pairs from the SRDF (instead of sampled): {len(allowed.pairs)}; sampling would allow "
                      f"{len(sampled.pairs)}: {len(extra)} that the SRDF leaves checked"
                      + (f" ({', '.join(f'{a}-{b}' for a, b in extra)})" if extra else "")
                      + f", and it would check {len(fewer)} that the SRDF allows", highlight=False)
    checked = [pair for pair in (pair_key(a, b) for a, b in pack.checked_pairs())
               if allowed.capsule_fraction.get(pair, 0.0) >= 0.95 and pair not in pack.exact_pairs]
    if checked:
        pairs = ", ".join(f"{a}-{b} (capsules {100 * allowed.capsule_fraction[(a, b)]:.1f} %, meshes "
                          f"{100 * allowed.mesh_fraction.get((a, b), 0.0):.1f} %)" for a, b in checked)
        console.print(f"[yellow]note:[/] checked pairs whose capsules touch in nearly every configuration (the "
                      f"capsule check alone flags them; the meshes decide): {pairs}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("add-robot")(add_robot)
