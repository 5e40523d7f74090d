"""`taskspace bench ...`: benchmark sub-commands (each prints a rich table, or one JSON object)."""

from __future__ import annotations

import json

import typer
from rich.console import Console
from rich.table import Table

console = Console()
bench_app = typer.Typer(help="Benchmarks, each against a baseline measured in the same run.", no_args_is_help=True)


@bench_app.command("ik")
def bench_ik(
    batch: int = typer.Option(1024, "--batch", min=3, help="Incremental IK batch (mixed over the built-in robots)."),
    poses: int = typer.Option(1000, "--poses", min=1, help="Global IK: random reachable poses per robot."),
    baseline_poses: int = typer.Option(200, "--baseline-poses", min=0, help="Global IK baseline poses per robot (0: skip)."),
    seed: int = typer.Option(0, "--seed"),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Incremental and global IK vs pytorch-kinematics' PseudoInverseIK."""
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


def register(app: typer.Typer) -> None:
    app.add_typer(bench_app, name="bench")
