"""Checks of output paths, done before a command (train, eval, simulate, render, report, add-robot)
starts its work.

`check_output_file(path, "--json", force)` refuses a path that is a folder, an existing file
(without force), or one whose folder cannot be written (read-only, a file in the way), with a
one-line `OutputPathError`, so that a long run does not end in a traceback on its last write.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from tscli.errors import TaskspaceError


class OutputPathError(TaskspaceError):
    """An output path cannot or must not be written (a folder, an existing file, a read-only place)."""


def nearest_existing(folder: Path) -> Path:
    """`folder` or its nearest ancestor that exists (`.` for a relative path with none)."""
    folder = Path(folder)
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def check_writable_folder(folder: Path, what: str, fix: str = "choose a folder you can write to") -> None:
    """OutputPathError unless files can be created in `folder` (or in its nearest existing ancestor, the
    folders in between being created on write).

    The test creates and removes a temporary file: permission bits alone do not tell (root, a
    read-only mount).
    """
    existing = nearest_existing(folder)
    if not existing.is_dir():
        raise OutputPathError(f"{what}: {existing} is a file, not a folder; fix: {fix}")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".taskspace-write-check-", dir=existing)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise OutputPathError(f"{what}: cannot write in {existing} ({exc.strerror or exc}); "
                        f"fix: {fix}") from None


def check_output_file(path: Path, option: str, force: bool, example: str = "out.json") -> Path:
    """OutputPathError if `path` (given with command-line `option`) cannot or must not be written.

    Args:
        example: a file name suggested when `path` is a folder.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{option} {path}: {path} is a folder; fix: name a file, e.g. {option} {path / example}")
    if path.exists() and not force:
        raise OutputPathError(f"{path} exists; fix: pass --force to overwrite it, or choose another {option} path")
    check_writable_folder(path.parent, f"{option} {path}")
    return path
