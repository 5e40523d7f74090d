"""Optional wall-clock accounting of the env's stages, for `taskspace bench env`."""

from __future__ import annotations

import time
from contextlib import contextmanager


class StageTimes:
    """Seconds spent per named stage while `enabled`; a no-op context otherwise.

    Attributes:
        enabled: whether `stage()` measures.
        seconds: stage name → accumulated seconds.
        calls: stage name → number of timed calls.
    """

    def __init__(self, enabled: bool = False):
        self.enabled = enabled
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}

    @contextmanager
    def stage(self, name: str):
        if not self.enabled:
            yield
            return
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start
            self.calls[name] = self.calls.get(name, 0) + 1

    def reset(self) -> None:
        self.seconds.clear()
        self.calls.clear()
