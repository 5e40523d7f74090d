"""`taskspace bench ...`: benchmark sub-commands (each prints a rich table, or one JSON object)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from tscli.cli.console import make_console
from tscli.cli.options import seed_option

console = make_console()
bench_app = typer.Typer(help="Benchmarks, each against a baseline measured in the same run.", no_args_is_help=True)


@bench_app.command("ik")
def bench_ik(
    batch: int = typer.Option(1024, "--batch", min=3, help="Incremental IK batch (mixed over the built-in robots)."),
    poses: int = typer.Option(1000, "--poses", min=1, help="Global IK: random reachable poses per robot."),
    baseline_poses: int = typer.Option(200, "--baseline-poses", min=0, help="Global IK baseline poses per robot (0: skip)."),
    seed: int = seed_option(0, "Seed of the random problems"),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Incremental and global IK vs pytorch-kinematics' PseudoInverseIK, global IK vs TRAC-IK (if installed)."""
    from tscli.bench.ik_bench import run_ik_bench

    r = run_ik_bench(batch=batch, global_poses=poses, baseline_global_poses=baseline_poses, seed=seed)
    if as_json:
        print(json.dumps(r, indent=2))
        return
    inc, base, glo = r["incremental"], r["baseline_pseudoinverse"], r["global"]
    t = Table(title=f"bench ik ({', '.join(inc['robots'])}; tolerance 1e-4 m / 1e-3 rad; {r['threads']} thread(s))")
    for col in ("solver", "problems", "converged / solved", "time", "throughput"):
        t.add_column(col)
    t.add_row("incremental (ours)", f"{inc['batch']} steps ≤ 3 cm / 5°", f"{inc['converged_rate']:.4%}",
              f"{inc['ms_per_batch']:.2f} ms / batch", f"{inc['batch'] / inc['ms_per_batch'] * 1e3:,.0f} /s")
    t.add_row("PseudoInverseIK seeded", "same", f"{base['converged_rate']:.4%}",
              f"{base['ms_per_batch']:.2f} ms / batch", f"{inc['batch'] / base['ms_per_batch'] * 1e3:,.0f} /s")
    t.add_row("global (ours)", f"{glo['poses_per_robot']} poses x {len(glo['per_robot'])} robots",
              f"{glo['solve_rate']:.4%}", f"{glo['limit_violations']} limit violations",
              f"{glo['solves_per_s']:,.0f} solves/s")
    if "baseline_global_pseudoinverse" in r:
        b = r["baseline_global_pseudoinverse"]
        t.add_row("PseudoInverseIK global (10 restarts)", f"{b['poses']} poses", f"{b['solve_rate']:.4%}", "",
                  f"{b['solves_per_s']:,.0f} solves/s")
    console.print(t)
    console.print(f"incremental speedup vs PseudoInverseIK: [bold]{r['speedup_vs_pseudoinverse']:.1f}x[/]")
    _print_tracik(r)


def _num(value, fmt: str, none: str = "-") -> str:
    return none if value is None else format(value, fmt)


def _print_tracik(r: dict) -> None:
    """The global IK vs TRAC-IK table of `bench ik`, or one line saying why TRAC-IK did not run."""
    trac, glo, hs = r["tracik"], r["global"], r["hard_subset"]
    if not trac["available"]:
        console.print(f"TRAC-IK: not run: {trac['reason']}", markup=False, highlight=False, soft_wrap=True)
        return
    t = Table(title=f"global IK vs TRAC-IK {trac['version']} ({glo['poses_per_robot']} uniform poses per robot, "
                    f"from zeros, 1 thread; TRAC-IK {trac['solve_type']}, timeout {trac['timeout_s'] * 1e3:g} ms, "
                    f"eps {trac['eps']:g}; solved: our FK within 1e-4 m / 1e-3 rad, inside the limits)")
    for col in ("robot", "solver", "solved", "solves/s", "median ms", "p99 ms", "hard poses", "hard solved",
                "hard solves/s", "speedup"):
        t.add_column(col, justify="right")
    for name, ours in glo["per_robot"].items():
        tr = trac["per_robot"][name]
        oh, th = ours["hard"], tr["hard"]
        t.add_row(name, "ours (batch)", f"{ours['solve_rate']:.2%}", f"{ours['solves_per_s']:,.0f}",
                  f"{ours['ms_per_solve']:.3f} (mean)", "n/a", str(oh["poses"]), _num(oh["solve_rate"], ".2%"),
                  _num(oh.get("solves_per_s_alone"), ",.0f") + " (alone)", f"{tr['speedup_vs_tracik']:.2f}x")
        t.add_row("", "TRAC-IK", f"{tr['solve_rate']:.2%}", f"{tr['solves_per_s']:,.0f}", _num(tr["median_ms"], ".3f"),
                  _num(tr["p99_ms"], ".3f"), str(th["poses"]), _num(th["solve_rate"], ".2%"),
                  _num(th["solves_per_s"], ",.0f"), _num(tr["hard_speedup_vs_tracik"], ".2f", "-") + "x hard")
    console.print(t)
    console.print(f"hard: a joint within {hs['joint_limit_margin_deg']:g}° of a limit, J4/J6 axes within "
                  f"{hs['wrist_axes_within_deg']:.3g}° of parallel (wrist), or the J4/J5 wrist point within "
                  f"{hs['shoulder_radius_m'] * 100:g} cm of the J1 axis (shoulder); ours per pose is batch time / "
                  f"poses (a pose's own time is not observable), 'alone': the hard poses as their own batch",
                  highlight=False)
    console.print(f"global speedup vs TRAC-IK: [bold]{r['speedup_vs_tracik']:.2f}x[/] wall clock, "
                  f"{_num(r['cpu_speedup_vs_tracik'], '.2f')}x process CPU time (1-min load average "
                  f"{r['load_average_1min']:.1f}; TRAC-IK's 5 ms timeout is wall clock)")


@bench_app.command("collision")
def bench_collision(
    batch: int = typer.Option(1024, "--batch", min=1, help="Configurations per robot (one random scene each)."),
    obstacles: int = typer.Option(8, "--obstacles", min=0, help="Obstacles per scene (mixed boxes, spheres, cylinders)."),
    robot: list[str] = typer.Option(None, "--robot", help="Robot id(s) in the registry (repeatable); default: the three built-in ones."),
    robot_path: Optional[list[Path]] = typer.Option(
        None, "--robot-path", help="Extra pack folder(s) to find --robot ids in (e.g. add-robot's --out)."),
    threads: int = typer.Option(0, "--threads", min=0, help="Torch threads; 0 = measure 1 and 2, use the faster."),
    repeats: int = typer.Option(20, "--repeats", min=1, help="Timed calls per robot (median)."),
    seed: int = seed_option(0, "Seed of the configurations and scenes"),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Batched capsule feasibility (torch) and the full two-level verdict vs FCL on the collision
    meshes, same scenes."""
    from tscli.bench.collision_bench import run_collision_bench

    r = run_collision_bench(batch=batch, obstacles=obstacles, robots=robot or None, repeats=repeats,
                            threads=threads or None, seed=seed, robot_path=tuple(robot_path or ()))
    if as_json:
        print(json.dumps(r, indent=2))
        return
    t = Table(title=f"bench collision (batch {r['batch']}, self + {r['obstacles']} obstacles + tool + floor + "
                    f"workspace; {r['threads']} thread(s))")
    cats = ("self_collision", "obstacle_collision", "tool_collision", "floor_violation")
    for col in ("robot", "torch configs/s", "with FK", "FCL configs/s", "speedup", "missed",
                "false alarms: self", "obstacle", "tool", "floor"):
        t.add_column(col, justify="right")
    for rid, rr in r["robots"].items():
        t.add_row(rid, f"{rr['configs_per_s']:,.0f}", f"{rr['configs_per_s_with_fk']:,.0f}",
                  f"{rr['fcl_configs_per_s']:,.0f}", f"{rr['configs_per_s'] / rr['fcl_configs_per_s']:.0f}x",
                  str(rr["missed_vs_fcl"]), *(f"{rr['categories'][c]['false_alarm_rate']:.2%}" for c in cats))
    t.add_row("all", f"{r['configs_per_s']:,.0f}", f"{r['configs_per_s_with_fk']:,.0f}", f"{r['fcl_configs_per_s']:,.0f}",
              f"{r['speedup_vs_fcl']:.0f}x", str(r["missed_vs_fcl"]),
              *(f"{r['false_alarm_rate_by_category'][c]:.2%}" for c in cats), style="bold")
    console.print(t)
    console.print(f"torch check in process CPU time: {r['configs_per_cpu_s']:,.0f} configs/s "
                  f"(wall-clock figures above; 1-min load average {r['load_average_1min']:.1f} on this machine)")
    if r["threads_measured"]:
        console.print("threads measured: " + ", ".join(f"{k}: {v:,.0f} configs/s" for k, v in r["threads_measured"].items()))
    v = Table(title="full verdict (capsules, then FCL on the pairs they flag) vs FCL alone, same process")
    for col in ("robot", "set", "configs", "capsules configs/s", "full verdict configs/s", "FCL configs/s",
                "full / FCL", "missed", "false alarms"):
        v.add_column(col, justify="right")
    for rid, rr in r["robots"].items():
        v.add_row(rid, "random", str(r["batch"]), f"{rr['configs_per_s']:,.0f}", f"{rr['exact_configs_per_s']:,.0f}",
                  f"{rr['fcl_configs_per_s']:,.0f}", f"{rr['exact_configs_per_s'] / rr['fcl_configs_per_s']:.1f}x",
                  str(rr["exact_missed_vs_fcl"]), str(rr["exact_false_alarms_vs_fcl"]))
        near = rr["near_contact"]
        if near["configs"]:
            v.add_row(rid, "near contact", str(near["configs"]), f"{near['configs_per_s']:,.0f}",
                      f"{near['exact_configs_per_s']:,.0f}", f"{near['fcl_configs_per_s']:,.0f}",
                      f"{near['exact_speedup_vs_fcl']:.1f}x", str(near["exact_missed_vs_fcl"]),
                      str(near["exact_false_alarms_vs_fcl"]))
    console.print(v)


@bench_app.command("env")
def bench_env_cmd(
    envs: list[int] = typer.Option([25, 256, 1024], "--envs", min=1, help="Env counts to measure (repeatable)."),
    steps: int = typer.Option(200, "--steps", min=1, help="Timed env steps per env count."),
    baseline_steps: int = typer.Option(50, "--baseline-steps", min=1,
                                       help="Steps of each naive PyBullet loop (minimal and matched work)."),
    threads: int = typer.Option(0, "--threads", min=0, help="Torch threads; 0 = 1 (see env_bench.default_threads)."),
    verify: int = typer.Option(0, "--verify", min=0, help="Envs cross-checked in PyBullet every step."),
    seed: int = seed_option(0, "Seed of the env and the baselines"),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object (a list under 'runs' for several --envs)."),
) -> None:
    """End-to-end env steps/s (policy, IK, feasibility, reward, resets, observation) vs two naive PyBullet loops:
    a minimal one (IK + motors + step + contacts) and one doing our step's work (see tscli.bench.env_bench)."""
    from tscli.bench.env_bench import bench_env, check_env_count

    for n in envs:  # every count, before the first is measured
        check_env_count(n)
    runs = [bench_env(n, steps=steps, threads=threads or None, verify=verify, baseline_steps=baseline_steps, seed=seed)
            for n in envs]
    if as_json:
        print(json.dumps(runs[0] if len(runs) == 1 else {"runs": runs}, indent=2))
        return
    t = Table(title="bench env (3 built-in robots, kinematic mode, resets from pre-sampled pools)")
    for col in ("envs", "threads", "env-steps/s", "naive loop: minimal", "speedup", "naive loop: matched work",
                "speedup"):
        t.add_column(col, justify="right")
    for r in runs:
        t.add_row(str(r["envs"]), str(r["threads"]), f"{r['steps_per_s']:,.0f}", f"{r['baseline_steps_per_s']:,.0f}",
                  f"{r['speedup_vs_baseline']:.1f}x", f"{r['matched_baseline_steps_per_s']:,.0f}",
                  f"{r['speedup_vs_matched_baseline']:.1f}x")
    console.print(t)
    console.print("minimal: per env IK + motors, one physics step, contacts (no policy, self-collision, workspace, "
                  "observation or reward); matched work: per env observation, policy, IK, joints, obstacle / floor / "
                  "self / tool contacts, workspace and joint limits, reward (no resets)")
    stages = list(dict.fromkeys(k for r in runs for k in r["stage_ms"]))
    s = Table(title="ms per batched step, by stage")
    s.add_column("stage")
    for r in runs:
        s.add_column(f"{r['envs']} envs", justify="right")
    for stage in stages:
        s.add_row(stage, *(f"{r['stage_ms'].get(stage, 0.0):.2f}" for r in runs))
    console.print(s)
    for key, title in (("baseline_stage_ms", "minimal loop"), ("matched_baseline_stage_ms", "matched-work loop")):
        b = Table(title=f"{title}: ms / step")
        b.add_column("stage")
        for r in runs:
            b.add_column(f"{r['envs']} envs", justify="right")
        for stage in dict.fromkeys(k for r in runs for k in r[key]):
            b.add_row(stage, *(f"{r[key].get(stage, 0.0):.2f}" for r in runs))
        console.print(b)


def register(app: typer.Typer) -> None:
    app.add_typer(bench_app, name="bench")


@bench_app.command("motion")
def bench_motion(
    folder: Path = typer.Argument(..., metavar="DIR", help="Folder of scenario folders (sceneNNNN.yaml + requestNNNN.yaml)."),
    robot: str = typer.Option(..., "--robot", metavar="ID", help="The robot the problems were written for."),
    robot_path: Optional[list[Path]] = typer.Option(None, "--robot-path", help="Extra folder(s) to search for robot packs."),
    controller: str = typer.Option("all", "--controller", metavar="policy,planner,joint_path|all",
                                   help="Controller(s), comma-separated, or 'all'."),
    scenarios: Optional[str] = typer.Option(None, "--scenarios", metavar="S,..",
                                            help="Scenario folders to run (comma-separated; default: all)."),
    problems: Optional[str] = typer.Option(None, "--problems", metavar="A-B", help="Problem numbers to run (inclusive)."),
    tolerance_m: float = typer.Option(0.01, "--tolerance-m", min=1e-6, help="TCP position tolerance (m)."),
    tolerance_deg: float = typer.Option(5.0, "--tolerance-deg", min=1e-6, help="TCP orientation tolerance (deg)."),
    planner_time: float = typer.Option(2.0, "--planner-time", min=0.0001, help="RRT-Connect time budget per try (s)."),
    timing: str = typer.Option("retimed", "--timing", metavar="retimed|velocity",
                               help="Check and time each path retimed under the joint velocity and acceleration "
                                    "limits (retimed), or the controller's own rows at the velocity limits "
                                    "(velocity)."),
    run: Optional[Path] = typer.Option(None, "--run", metavar="RUN", help="Run folder whose policy drives the robot."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", metavar="PATH", help="A policy file instead."),
    rollouts: int = typer.Option(1, "--rollouts", "-k", min=1, max=64,
                                 help="Policy rollouts per problem in its one batch: the policy's own, then K-1 with "
                                      "action noise (and, with --rollout-branches, other IK branches of the goal); a "
                                      "problem is solved when the rollout kept by the policy's own step verdicts is."),
    rollout_noise: float = typer.Option(0.3, "--rollout-noise", min=0.0, max=2.0,
                                        help="Std of the action noise of rollouts 2..K (in the policy's action units)."),
    rollout_branches: bool = typer.Option(False, "--rollout-branches",
                                          help="Rollout k aims its joint path at the goal's k-th quickest collision-free "
                                               "IK solution (another branch) instead of the quickest."),
    rollout_approach: float = typer.Option(0.3, "--rollout-approach", metavar="M", min=0.0, max=1.0,
                                           help="The policy goes first to approach poses back from the goal along a "
                                                "TCP axis, every 0.1 m up to M metres (the tool's own axis first; "
                                                "rollout k its k-th that has one), then in along them; 0: straight."),
    seed: int = seed_option(0, "Seed of the IK restarts, the planner and the rollouts' noise"),
    workers: int = typer.Option(1, "--workers", "-w", min=1,
                                help="Run the planner and joint_path per problem (and the policy's batch) on a local "
                                     "Ray instance with N workers."),
    address: Optional[str] = typer.Option(None, "--address", metavar="ADDR",
                                          help="Run on the Ray cluster at ADDR (default: $RAY_ADDRESS if set)."),
    json_out: Optional[Path] = typer.Option(None, "--json", metavar="FILE", help="Also write the results JSON to FILE."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --json file (and --html files)."),
    html: Optional[Path] = typer.Option(None, "--html", metavar="DIR",
                                        help="Write a 3-D replay of each problem that ran: DIR/SCENARIO-NNNN.html."),
) -> None:
    """MotionBenchMaker-style problems (MoveIt scene + request YAML) with the policy, an RRT-Connect
    planner and the joint line, one checker for all; a table per scenario."""
    import torch
    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from tscli.bench.motion import BenchSettings, find_problems, parse_range, run_motion_bench
    from tscli.cli.eval_cmd import describe_choice
    from tscli.cli.simulate_cmd import check_timing, controller_list
    from tscli.cluster import ray_address, worker_robot_paths
    from tscli.output_paths import check_output_file
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.robots.registry import discover

    torch.set_num_threads(1)
    controllers = controller_list(controller)
    check_timing(timing)
    first, last = parse_range(problems) if problems is not None else (None, None)
    names = [s.strip() for s in scenarios.split(",") if s.strip()] if scenarios is not None else None
    found = find_problems(folder, names, first, last)
    if json_out is not None:
        check_output_file(json_out, "--json", force, example="motion.json")
    if html is not None:
        from tscli.bench.motion import check_html_folder
        check_html_folder(html, found, force)
    pack = discover(robot_path or ()).get(robot)
    choice = choose_policy(run or (SHARED_POLICY_DIR if checkpoint is None else None), checkpoint)
    recipe = eval_recipe(choice.policy.recipe_path)
    address = ray_address(address)
    settings = BenchSettings(tolerance_m, tolerance_deg, planner_time, seed, workers, address,
                             tuple(worker_robot_paths(robot_path or ())), timing, rollouts, rollout_noise, rollout_branches,
                             rollout_approach)
    console.print(escape(describe_choice(choice)), highlight=False)
    where = (f"; on the Ray cluster at {address}" if address else
             f"; on a local Ray instance, {workers} workers" if workers > 1 else "")
    console.print(f"{len(found)} problems in {len({p.scenario for p in found})} scenarios, robot {escape(robot)}, "
                  f"controllers {', '.join(controllers)}{escape(where)}", highlight=False)
    with Progress(TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, transient=True) as progress:
        task = progress.add_task("bench motion", total=len(found) * (1 + len(controllers)))

        def on_progress(problem, stage: str) -> None:
            progress.update(task, advance=1, description=f"{problem.label} {stage}")

        doc = run_motion_bench(found, pack, controllers, choice.policy, recipe, settings, on_progress, html_dir=html)
    _print_motion_table(doc, controllers)
    if html is not None:
        ran = sum(1 for p in doc["problems"] if p["start_valid"] and p["goal_valid"] is not False)
        console.print(f"wrote {ran} replays to {escape(str(html))}/", highlight=False)
    if json_out is not None:
        from tscli.simulate.outputs import write_json
        write_json(doc, json_out)
        console.print(f"wrote {escape(str(json_out))}", highlight=False)


def _print_motion_table(doc: dict, controllers: list[str]) -> None:
    """Per scenario (and all): problems, valid ones, per controller solved / valid and the median
    wall time per problem."""
    t = Table(title=f"bench motion: {doc['robot']}; solved: TCP within {doc['tolerance_m']:g} m / "
                    f"{doc['tolerance_deg']:g}°, no collision or joint-limit violation; planner budget "
                    f"{doc['planner_time_s']:g} s")
    t.add_column("scenario")
    t.add_column("problems", justify="right")
    t.add_column("valid", justify="right")
    for name in controllers:
        t.add_column(f"{name}: solved, median wall", justify="right")
    counts: dict[str, int] = {}
    for p in doc["problems"]:
        counts[p["scenario"]] = counts.get(p["scenario"], 0) + 1
    counts["all"] = len(doc["problems"])
    for scenario, per in doc["summary"].items():
        valid = next(iter(per.values()))["valid"] if per else 0
        cells = []
        for name in controllers:
            s = per[name]
            if s["success_rate"] is None:
                cells.append("-")
            else:
                cells.append(f"{s['solved']}/{s['valid']} ({s['success_rate']:.0%}), {s['median_wall_time_s']:.3g} s")
        t.add_row(scenario, str(counts[scenario]), str(valid), *cells, style="bold" if scenario == "all" else None)
    console.print(t)
    branches = ", each at another IK branch of the goal" if doc.get("rollout_branches") else ""
    rollouts = (f" ({doc['rollouts']} rollouts per problem in it, action noise {doc['rollout_noise']:g} on all but "
                f"the first{branches})" if doc.get("rollouts", 1) > 1 else "")
    if doc.get("rollout_approach_m"):
        rollouts += f"; through an approach pose {doc['rollout_approach_m']:g} m back from the goal"
    console.print("valid: start and goal free by the two-level verdict (self, obstacles, floor, joint limits); the "
                  f"policy's wall time per problem is its one batch's divided by the problems{rollouts}",
                  highlight=False)
