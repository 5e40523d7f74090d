"""Silence PyBullet's C-level prints (URDF warnings go straight to file descriptors 1 and 2)."""

from __future__ import annotations

import contextlib
import os
import sys
from typing import Iterator


@contextlib.contextmanager
def quiet_fds() -> Iterator[None]:
    """Redirect the process's stdout and stderr file descriptors to /dev/null inside the block.

    Python-level streams are flushed first, so nothing written before the block is lost. If the
    descriptors cannot be duplicated (unusual embedding), the block runs unsilenced.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError):
            pass
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [devnull]:
            os.close(fd)
