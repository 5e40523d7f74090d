"""Rich consoles for the commands: user data (paths, ids, error text) is printed as it is.

    from tscli.cli.console import make_console
    console = make_console()              # stdout
    err_console = make_console(stderr=True)

Rich would turn `:fire:` in a file name or an error message into an emoji (and shift the text
after it); `emoji=False` stops that for every print of the console, tables included. Markup is
still on for the commands' own styling (`[green]done[/]`): pass user text through
`rich.markup.escape` (or `plain(...)`) when it goes into a markup string.
"""

from __future__ import annotations

from rich.console import Console
from rich.markup import escape


def make_console(stderr: bool = False) -> Console:
    """A Console that never replaces `:name:` with an emoji."""
    return Console(stderr=stderr, emoji=False)


def plain(text: object) -> str:
    """`str(text)` escaped for a rich markup string (brackets printed, not parsed as styles)."""
    return escape(str(text))
