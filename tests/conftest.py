"""Helpers shared by the test modules."""

from __future__ import annotations

import sys


def run_main(capsys, monkeypatch, *args) -> tuple[int, str, str]:
    """Run `taskspace ARGS` in-process through the console-script entry: (exit code, stdout, stderr)."""
    from tscli.cli.app import main

    monkeypatch.setattr(sys, "argv", ["taskspace", *map(str, args)])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    out = capsys.readouterr()
    return code, out.out, out.err
