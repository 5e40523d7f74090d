"""Command-line options shared by several commands."""

from __future__ import annotations

import typer

from tscli.errors import TaskspaceError
from tscli.eval.settings import SEED_MAX


def check_seed(value: int) -> int:
    """A `--seed` value, or TaskspaceError (one line) naming the valid range."""
    if value is not None and not 0 <= value <= SEED_MAX:
        raise TaskspaceError(f"--seed {value}: out of range; fix: pass a seed from 0 to {SEED_MAX}")
    return value


def seed_option(default: int, help: str) -> int:
    """`--seed S`, checked to lie in 0 .. SEED_MAX (2^32 - 1) before the command runs."""
    return typer.Option(default, "--seed", callback=check_seed, help=f"{help} (0 to 2^32 - 1)")
