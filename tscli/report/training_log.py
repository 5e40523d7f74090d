"""Read a run's metrics.jsonl (one JSON object per PPO iteration) into per-robot series."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tscli.eval.errors import EvalError


@dataclass
class TrainingLog:
    """Per-iteration training metrics.

    Attributes:
        steps: (I,) total env steps after each iteration.
        phases: (I,) phase name in force at each iteration.
        robots: robot id → metric name → (I,) values (NaN where the robot finished no episode).
    """

    steps: np.ndarray
    phases: list[str]
    robots: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def phase_changes(self) -> list[tuple[float, str]]:
        """(step, new phase name) where the phase changes between iterations."""
        return [(float(self.steps[i]), self.phases[i]) for i in range(1, len(self.phases))
                if self.phases[i] != self.phases[i - 1]]


def read_training_log(path: Path) -> TrainingLog:
    """Parse metrics.jsonl; EvalError naming the file and line if a line is not JSON."""
    rows = []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise EvalError(f"{path}: cannot read the training log ({exc})") from None
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if i == len(lines):  # a run killed mid-write leaves half a last line: ignore it
                break
            raise EvalError(f"{path}:{i}: not JSON ({exc}); fix: delete that line") from None
    steps = np.array([float(r.get("steps", np.nan)) for r in rows])
    phases = [str(r.get("phase", "")) for r in rows]
    ids: list[str] = []
    for r in rows:
        ids += [k for k in r.get("robots", {}) if k not in ids]
    robots = {}
    for rid in ids:
        keys = sorted({k for r in rows for k in r.get("robots", {}).get(rid, {})})
        robots[rid] = {k: np.array([_num(r.get("robots", {}).get(rid, {}).get(k)) for r in rows]) for k in keys}
    return TrainingLog(steps=steps, phases=phases, robots=robots)


def _num(x) -> float:
    return float(x) if isinstance(x, (int, float)) else float("nan")
