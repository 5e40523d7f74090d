"""Issue 28, row 21: every command's `--help` prints its brackets (`[[robots]]`, `[x, y, z]`) as written,
none of them taken for rich markup and dropped."""

from __future__ import annotations

import re

import pytest
import typer

from conftest import run_main
from tscli.cli.app import app


def _commands(command, path: tuple[str, ...] = ()):
    """(path, click command) of every command and sub-command of the app."""
    yield path, command
    for name, sub in sorted(getattr(command, "commands", {}).items()):
        yield from _commands(sub, (*path, name))


COMMANDS = list(_commands(typer.main.get_command(app)))
INNER_BRACKETS = re.compile(r"\[[^\[\]]*\]")


def _written_brackets(command) -> list[str]:
    """The innermost `[...]` of the command's help text and of its options' help, as written."""
    texts = [command.help or ""] + [getattr(p, "help", None) or "" for p in command.params]
    plain = [re.sub(r"\\\[", "[", " ".join(t.split())) for t in texts]  # an escaped \[ prints as [
    return [m for t in plain for m in INNER_BRACKETS.findall(t)]


def test_the_help_texts_do_have_brackets_to_check():
    found = {path: _written_brackets(c) for path, c in COMMANDS}
    assert "[robots]" in found[("simulate",)] and "[x, y, z]" in found[("ik",)]


@pytest.mark.parametrize("path", [p for p, c in COMMANDS if _written_brackets(c)], ids=" ".join)
def test_help_prints_every_bracket_as_written(path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")  # no wrapping inside a bracket
    code, out, err = run_main(capsys, monkeypatch, *path, "--help")
    assert code == 0, err
    shown = " ".join(re.sub(r"[│╭╮╰╯─]", " ", out).split())
    command = dict(COMMANDS)[path]
    for bracket in _written_brackets(command):
        assert bracket in shown, f"{' '.join(path)} --help: {bracket!r} not printed"
    if path == ("simulate",):
        assert "overrides the file's [[robots]]" in shown
