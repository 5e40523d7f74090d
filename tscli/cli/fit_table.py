"""The robot-fit table that `taskspace simulate` prints (also after `--place`)."""

from __future__ import annotations

from rich import box
from rich.console import Console
from rich.table import Table


def fit_table(doc: dict) -> Table:
    """The robot-fit table: robots ranked by targets reached, then cycle time, per controller."""
    from tscli.simulate.report import fit_header, ranked_rows

    table = Table(title=f"robot fit: {doc['cell']['name']}", title_justify="left", box=box.SIMPLE_HEAD,
                  pad_edge=False)
    for col in fit_header(doc):
        table.add_column(col, justify="left" if col in ("controller", "robot") else "right", no_wrap=True)
    for row in ranked_rows(doc):
        table.add_row(*row)
    return table


def print_fit_table(console: Console, doc: dict) -> None:
    """The robot-fit table, 140 columns wide where the output is not a terminal (a log, a pipe)."""
    wide = console if console.is_terminal else Console(emoji=False, width=max(console.width, 140))
    wide.print(fit_table(doc))
