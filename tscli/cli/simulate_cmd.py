"""`taskspace simulate CELL.toml [--robot ID|all] [--controller policy|joint_path|planner|all] [-o OUT] ...`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from tscli.cli.console import make_console
from tscli.cli.fit_table import print_fit_table
from tscli.cli.options import seed_option

console = make_console()

CONTROLLER_CHOICES = ("policy", "joint_path", "planner")


def controller_list(value: str) -> list[str]:
    from tscli.simulate.setup import SimulationError

    if value == "all":
        return list(CONTROLLER_CHOICES)
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise SimulationError(f"--controller {value!r}: no controller given; fix: one or more of "
                              f"{', '.join(CONTROLLER_CHOICES)} (comma-separated) or all")
    for name in names:
        if name not in CONTROLLER_CHOICES:
            raise SimulationError(f"--controller {value}: unknown controller {name!r}; fix: one or more of "
                                  f"{', '.join(CONTROLLER_CHOICES)} (comma-separated) or all")
    return names


def check_timing(value: str) -> None:
    from tscli.simulate.setup import SimulationError
    from tscli.simulate.timing import TIMINGS

    if value not in TIMINGS:
        raise SimulationError(f"--timing {value}: unknown timing; fix: --timing {' or --timing '.join(TIMINGS)}")


def simulate_command(
    cell: Path = typer.Argument(..., metavar="CELL.toml", help="The process file (cell, robots, targets, tool)."),
    robot: Optional[str] = typer.Option(None, "--robot", metavar="ID|all",
                                        help=escape("Robot id(s), comma-separated, or 'all'; overrides the file's [[robots]] "
                                                    "(robots it does not list stand at the origin).")),
    controller: str = typer.Option("all", "--controller", metavar="policy|joint_path|planner|all",
                                   help="Controller(s), comma-separated, or 'all'."),
    run: Optional[Path] = typer.Option(None, "--run", metavar="RUN", help="Run folder whose policy drives the robots."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", metavar="PATH", help="A policy file instead."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", metavar="OUT",
                                       help="Output folder (default: simulations/NAME)."),
    json_out: Optional[Path] = typer.Option(None, "--json", metavar="FILE", help="Also write the results JSON to FILE."),
    gif: bool = typer.Option(False, "--gif", help="A GIF per robot in the report."),
    place: Optional[str] = typer.Option(None, "--place", metavar="X0,X1,Y0,Y1",
                                        help="Reachability map for one robot: base positions on a grid in this region."),
    grid: int = typer.Option(9, "--grid", metavar="M", min=2, help="Grid points per side for --place."),
    timing: str = typer.Option("retimed", "--timing", metavar="retimed|velocity",
                               help="Cycle time of the path retimed under the joint velocity, acceleration and jerk "
                                    "limits (retimed), or of each edge at the velocity limits (velocity: no "
                                    "acceleration, the older figure)."),
    program: str = typer.Option("auto", "--program", metavar="auto|fanuc|rapid|urscript|none",
                                help="Write a robot program per robot and completed controller run "
                                     "(OUT/ID-CONTROLLER.ls|.mod|.script): auto picks each robot's vendor format "
                                     "(FANUC, ABB, Universal Robots; others get none); none writes none."),
    program_deviation_mm: float = typer.Option(1.0, "--program-deviation-mm", metavar="MM", min=0.001,
                                               help="How far (TCP, mm) the program's joint interpolation between its "
                                                    "points may stray from the simulated path."),
    planner_time: float = typer.Option(2.0, "--planner-time", min=0.0001, help="RRT-Connect time budget per segment (s)."),
    seed: int = seed_option(0, "Seed of the IK restarts and the planner."),
    force: bool = typer.Option(False, "--force", help="Replace an existing OUT folder / --json file."),
    no_report: bool = typer.Option(False, "--no-report", help="Skip report.md (CSVs and results.json only)."),
    no_replay: bool = typer.Option(False, "--no-replay", help="Skip replay.html (the interactive 3-D replay)."),
    flag_clearance: float = typer.Option(0.01, "--flag-clearance", metavar="M", min=0.0,
                                         help="replay.html marks the steps whose clearance to the obstacles is "
                                              "below M metres (magenta; collisions: red)."),
    robot_path: Optional[list[Path]] = typer.Option(None, "--robot-path", help="Extra folder(s) to search for robot packs."),
    workers: int = typer.Option(1, "--workers", "-w", min=1,
                                help="Run the (robot, controller) tasks on a local Ray instance with N workers "
                                     "(same results as 1)."),
    address: Optional[str] = typer.Option(None, "--address", metavar="ADDR",
                                          help="Run on the Ray cluster at ADDR (default: $RAY_ADDRESS if set)."),
) -> None:
    """Simulate a process (your cell, your targets) on each robot with the policy, a joint-path
    controller and an RRT-Connect planner, side by side."""
    from tscli.cluster import ray_address, ray_session, warm_up
    from tscli.simulate.setup import SimulationError

    address = ray_address(address)
    check_timing(timing)
    from tscli.programs.formats import CHOICES, ProgramError
    if program not in CHOICES:
        raise ProgramError(f"--program {program}: unknown format; fix: one of {', '.join(CHOICES)}")
    args = dict(cell=cell, robot=robot, controller=controller, run=run, checkpoint=checkpoint, out=out,
                program=program, program_tolerance_m=program_deviation_mm / 1000.0, json_out=json_out, gif=gif,
                place=place, grid=grid, timing=timing, planner_time=planner_time, seed=seed,
                force=force, no_report=no_report, robot_path=robot_path, workers=workers, address=address,
                replay=None if no_replay else flag_clearance)
    if workers == 1 and not address:
        _simulate(**args)
        return
    if place is not None:
        raise SimulationError(f"--place with {'--address' if address else '--workers'}: the reachability map runs in "
                              f"one process; fix: drop {'--address (and RAY_ADDRESS)' if address else '--workers'} "
                              f"or --place")
    with ray_session(workers, address) as ray:
        warm_up(ray, ["tscli.simulate.sharded", "tscli.simulate.planner", "tscli.simulate.cell_env"])
        _simulate(**args)


def _simulate(cell, robot, controller, run, checkpoint, out, json_out, gif, place, grid, timing, planner_time, seed,
              force, no_report, robot_path, workers, address, replay, program="auto",
              program_tolerance_m=0.001) -> None:
    import torch

    from tscli.cli.eval_cmd import describe_choice
    from tscli.output_paths import check_output_file
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.robots.registry import discover
    from tscli.simulate.outputs import check_output_folder, write_json, write_outputs
    from tscli.simulate.process import load_process
    from tscli.simulate.runner import simulate
    from tscli.simulate.setup import build_setups, check_starts, placement_packs, placements

    torch.set_num_threads(1)
    controllers = controller_list(controller)
    process = load_process(cell)
    out = out or Path("simulations") / process.name
    check_output_folder(out, force)
    if json_out is not None:
        check_output_file(json_out, "--json", force, example="simulation.json")
    registry = discover(robot_path or ())
    chosen = placements(process, robot, list(registry.packs))
    if robot == "all" or (robot is None and not process.robots):  # every robot of the registry
        from tscli.cli.robots_cmd import print_broken
        print_broken(console, registry, "skipped broken pack")
    packs = placement_packs(process, chosen, registry, robot)
    from tscli.programs.formats import check_program_choice
    from tscli.programs.write import program_writer
    formats = check_program_choice(packs, program)  # before anything runs: a format a robot cannot take
    for _, note in formats.values():
        if note:
            console.print(f"note: {escape(note)}", highlight=False)
    programs = program_writer({rid: fmt for rid, (fmt, _) in formats.items()}, program_tolerance_m)
    if run is None and checkpoint is None:
        run = SHARED_POLICY_DIR
    choice = choose_policy(run, checkpoint)
    console.print(escape(describe_choice(choice)), highlight=False)
    recipe = eval_recipe(choice.policy.recipe_path)
    from tscli.simulate.planner import PlannerConfig
    planner_cfg = PlannerConfig(time_budget_s=planner_time, seed=seed)
    if place is not None:
        from tscli.cli.simulate_place import place_command_part
        place_command_part(console, process, chosen, packs, recipe, choice.policy, controllers, place, grid, seed,
                           out, force, json_out, planner_cfg, gif, not no_report, replay, timing, programs)
        return
    setups = build_setups(process, packs, chosen, recipe.env)
    check_starts(process, setups, chosen)
    total = len(setups) * len(controllers)
    with Progress(TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, transient=True) as progress:
        task = progress.add_task(f"simulating {process.name}", total=total)

        def on_progress(robot_id: str, name: str) -> None:
            progress.update(task, advance=1, description=f"{robot_id} / {name} done")

        if workers == 1 and not address:
            result = simulate(process, setups, controllers, choice.policy, recipe, planner_cfg, seed, on_progress,
                              timing=timing)
        else:
            from tscli.cluster import worker_robot_paths
            from tscli.simulate.sharded import simulate_on_ray

            where = f"the Ray cluster at {address}" if address else f"a local Ray instance, {workers} workers"
            console.print(f"on {escape(where)}", highlight=False)
            result = simulate_on_ray(process, setups, chosen, controllers, choice.policy, recipe, planner_cfg, seed,
                                     workers, address, worker_robot_paths(robot_path or ()), on_progress, timing)
    report = None
    if not no_report:
        from tscli.simulate.report import write_report
        report = lambda res, folder, doc: write_report(res, folder, doc, gif=gif)  # noqa: E731
    from tscli.replay.simulation import replay_writer

    doc = write_outputs(result, out, force, report, replay=replay_writer(replay), programs=programs)
    print_fit_table(console, doc)
    written = [c["program"]["file"] for r in doc["robots"].values() for c in r["controllers"].values()
               if c.get("program")]
    console.print(f"wrote {escape(str(out))}/ (results.json, one CSV per robot and controller"
                  f"{', replay.html' if replay is not None else ''}{', report.md' if report else ''}"
                  f"{', programs: ' + ', '.join(written) if written else ''})", highlight=False)
    for r in doc["robots"].values():
        for name, c in r["controllers"].items():
            entry = c.get("program")
            if entry and not entry["collision_free"]:
                console.print(f"[yellow]warning:[/] {escape(entry['file'])}: the program's path collides "
                              f"({entry['collisions']} edges) where the simulated one did not; lower "
                              f"--program-deviation-mm", highlight=False)
    if json_out is not None:
        write_json(doc, json_out)
        console.print(f"wrote {escape(str(json_out))}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate_command)
