"""The `taskspace` typer application: registers every command module and maps errors to exits."""

from __future__ import annotations

import sys

import typer

from tscli.cli.console import make_console, plain
from tscli.errors import TaskspaceError

app = typer.Typer(
    name="taskspace",
    help="Train one task-space RL policy and run it on many industrial robots.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
err_console = make_console(stderr=True)


def _register_commands() -> None:
    # Each module adds its commands; they import the heavy libraries inside the commands, so
    # `taskspace --help` stays fast.
    from tscli.cli import (add_robot_cmd, bench_cmd, eval_cmd, ik_cmd, render_cmd, report_cmd, robots_cmd,
                           simulate_cmd, sweep_cmd, train_cmd)

    for module in (robots_cmd, add_robot_cmd, ik_cmd, bench_cmd, train_cmd, sweep_cmd, eval_cmd, simulate_cmd,
                   report_cmd, render_cmd):
        module.register(app)


_register_commands()


INTERRUPTED_EXIT = 130
"""Exit code after Ctrl-C (128 + SIGINT), also when a command stops cleanly on it (`train`)."""


def main() -> None:
    """Console-script entry: run the app, turning TaskspaceError into one red line and exit 2.

    With `standalone_mode=False` click *returns* the code of a `typer.Exit(code)` instead of
    exiting, so the return value is the exit code; and it turns Ctrl-C into `Abort` (its cause
    is the KeyboardInterrupt), which exits 130 like a Ctrl-C outside click.
    """
    try:
        code = app(prog_name="taskspace", standalone_mode=False)
    except TaskspaceError as exc:
        err_console.print(f"[bold red]error:[/] {plain(exc)}", highlight=False, soft_wrap=True)
        sys.exit(2)
    except KeyboardInterrupt:
        err_console.print("[yellow]interrupted[/]", highlight=False)
        sys.exit(INTERRUPTED_EXIT)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort as exc:
        if isinstance(exc.__cause__, KeyboardInterrupt) or isinstance(exc.__context__, KeyboardInterrupt):
            err_console.print("[yellow]interrupted[/]", highlight=False)
            sys.exit(INTERRUPTED_EXIT)
        err_console.print("[yellow]aborted[/]", highlight=False)
        sys.exit(1)
    except Exception as exc:  # click usage errors carry their own exit code
        if isinstance(exc, _click_exception()):
            if type(exc).__name__ == "NoArgsIsHelpError":  # `taskspace bench`: the help is the message
                exc.show()
            else:
                err_console.print(f"[bold red]error:[/] {plain(usage_error_line(exc))}", highlight=False,
                                  soft_wrap=True)
            sys.exit(exc.exit_code)
        raise
    if isinstance(code, int) and code:
        sys.exit(code)


def usage_error_line(exc: Exception) -> str:
    """A click error (unknown option, value out of range, missing argument) as one line, e.g.
    "taskspace eval: Invalid value for '--workers': 0 is not in the range x>=1; fix: see taskspace eval --help"."""
    message = " ".join(exc.format_message().split()).rstrip(".")
    ctx = getattr(exc, "ctx", None)
    if ctx is None:
        return message
    return f"{ctx.command_path}: {message}; fix: see {ctx.command_path} --help"


def _click_exception() -> tuple[type, ...]:
    """Click's usage-error base classes: typer's vendored copy (typer >= 0.2x ships `typer._click`)
    and click itself where it is installed (another package, e.g. ray, may bring it in, and typer
    still raises its own)."""
    classes = []
    try:
        from typer._click import ClickException
        classes.append(ClickException)
    except ImportError:
        pass
    try:
        import click
        classes.append(click.ClickException)
    except ImportError:
        pass
    return tuple(classes)
