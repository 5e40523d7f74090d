"""`taskspace report [RUN] [-o FILE.md] [--force]`: markdown report with PNG figures next to it."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape

from tscli.cli.console import make_console
from tscli.cli.options import seed_option
from tscli.eval.settings import DEFAULT_SEED

console = make_console()


def report_command(
    run: Optional[Path] = typer.Argument(None, metavar="RUN", help="Run folder (default: the newest finished run under runs/)."),
    out: Optional[Path] = typer.Option(None, "-o", "--output", metavar="FILE.md", help="Report file (default RUN/report.md)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing report and its figure folder."),
    episodes: int = typer.Option(100, "--episodes", min=1,
                                 help="Episodes of the short eval run for trained robots that have no RUN/eval/ file."),
    seed: int = seed_option(DEFAULT_SEED, "Seed of that short eval."),
) -> None:
    """Write a markdown report of a run: provenance, Table-4-style results, feasibility, Figs. 6-7, renders."""
    from tscli.errors import TaskspaceError
    from tscli.policy.source import DEFAULT_RUNS_DIR, newest_run
    from tscli.report.build import write_report

    if run is None:
        run, skipped = newest_run(DEFAULT_RUNS_DIR)
        if run is None:
            raise TaskspaceError(f"no finished run under {DEFAULT_RUNS_DIR}/ (none has export/policy.pt); "
                                 f"fix: pass RUN, or train one with taskspace train recipes/quickstart.toml")
        note = f" (skipped {len(skipped)} newer unfinished run(s))" if skipped else ""
        console.print(f"run: newest under {DEFAULT_RUNS_DIR}/: {escape(str(run))}{note}", highlight=False)
    with console.status("writing the report") as status:
        result = write_report(run, out, force=force, seed=seed, short_eval_episodes=episodes,
                              on_status=lambda msg: status.update(msg))
    for warning in result.warnings:
        console.print(f"[yellow]warning:[/] {escape(warning)}", highlight=False, soft_wrap=True)
    if result.ran_eval:
        console.print(f"no eval file for {', '.join(result.ran_eval)}: ran a {episodes}-episode eval and saved it "
                      f"in {escape(str(Path(run) / 'eval'))}/", highlight=False)
    for rid, path in result.eval_files.items():
        console.print(f"  {rid}: {escape(str(path))}", highlight=False)
    console.print(f"wrote {escape(str(result.path))} and {len(result.figures)} figures in "
                  f"{escape(str(result.figures[0].parent))}/", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("report")(report_command)
