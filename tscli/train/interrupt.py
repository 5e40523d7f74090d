"""Ctrl-C that a library cannot swallow: a SIGINT is remembered until training acts on it.

Python turns SIGINT into a KeyboardInterrupt wherever the main thread is; code that catches
BaseException (trimesh's optional imports do, `try: import x except BaseException`) swallows it,
and a run would train on to the end. Inside `sticky_interrupt()` the SIGINT handler raises the
same KeyboardInterrupt and also marks the interrupt pending:

    with sticky_interrupt():
        env = build_env(...)
        raise_if_interrupted()        # a SIGINT swallowed while the env was built ends the run here
        ...
        except KeyboardInterrupt:
            interrupt_handled()       # the run acted on it (wrote its checkpoint)

On leaving the outermost `sticky_interrupt()` with the interrupt still pending and no exception
on its way, it raises KeyboardInterrupt: a swallowed Ctrl-C ends the command at the latest there.

The handler is installed only in the main thread and only over Python's own SIGINT handler (a
SIGINT that is ignored, as in a shell's background job, or handled by a host such as Ray stays so).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

_pending = False
_depth = 0


def _on_sigint(signum, frame) -> None:
    global _pending
    _pending = True
    raise KeyboardInterrupt


def interrupt_pending() -> bool:
    """A SIGINT arrived inside `sticky_interrupt()` and nothing has acted on it yet."""
    return _pending


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt when a SIGINT is pending (it was swallowed where it landed)."""
    if _pending:
        raise KeyboardInterrupt


def interrupt_handled() -> None:
    """The pending SIGINT was acted on (the run stopped on it): it is no longer pending."""
    global _pending
    _pending = False


@contextlib.contextmanager
def sticky_interrupt() -> Iterator[None]:
    """Remember every SIGINT inside the block (see the module docstring); nests."""
    global _depth, _pending
    owner = (_depth == 0 and threading.current_thread() is threading.main_thread()
             and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if _depth == 0 and not owner:
        yield
        return
    if owner:
        _pending = False
        signal.signal(signal.SIGINT, _on_sigint)
    _depth += 1
    leaving_normally = False
    try:
        yield
        leaving_normally = True
    finally:
        _depth -= 1
        if owner:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            pending, _pending = _pending, False
            if pending and leaving_normally:
                raise KeyboardInterrupt
