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
        warnings: what was tolerated while reading (a cut-short last line), one sentence each.
    """

    steps: np.ndarray
    phases: list[str]
    robots: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def phase_changes(self) -> list[tuple[float, str]]:
        """(step, new phase name) where the phase changes between iterations."""
        return [(float(self.steps[i]), self.phases[i]) for i in range(1, len(self.phases))
                if self.phases[i] != self.phases[i - 1]]


def read_training_log(path: Path) -> TrainingLog:
    """Parse metrics.jsonl; EvalError naming the file and line if a line is not a JSON object.

    A last line that is not JSON is what a run killed mid-write leaves: it is skipped and named
    in `TrainingLog.warnings`. A log with no iteration at all is an error.
    """
    rows = []
    warnings = []
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise EvalError(f"{path}: cannot read the training log ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise EvalError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}); fix: restore the file "
                        f"from a backup") from None
    lines = text.splitlines()
    last = max((i for i, line in enumerate(lines, 1) if line.strip()), default=0)
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            if i == last and not text.endswith("\n"):  # a run killed mid-write leaves half a last line
                warnings.append(f"{path}:{i}: the last line is cut short (a run stopped while writing it); "
                                f"skipped it")
                break
            raise EvalError(f"{path}:{i}: not JSON ({exc}); fix: delete that line") from None
        robots = row.get("robots", {}) if isinstance(row, dict) else None
        if not isinstance(robots, dict) or not all(isinstance(m, dict) for m in robots.values()):
            raise EvalError(f"{path}:{i}: not a training-log entry (a JSON object with a \"robots\" object of "
                            f"per-robot metrics); fix: delete that line")
        rows.append(row)
    if not rows:
        raise EvalError(f"{path}: no training iteration logged in it (empty or cut short); fix: restore it "
                        f"from a backup, or report another run")
    steps = np.array([_num(r.get("steps")) for r in rows])
    phases = [str(r.get("phase", "")) for r in rows]
    ids: list[str] = []
    for r in rows:
        ids += [k for k in r.get("robots", {}) if k not in ids]
    robots = {}
    for rid in ids:
        keys = sorted({k for r in rows for k in r.get("robots", {}).get(rid, {})})
        robots[rid] = {k: np.array([_num(r.get("robots", {}).get(rid, {}).get(k)) for r in rows]) for k in keys}
    return TrainingLog(steps=steps, phases=phases, robots=robots, warnings=warnings)


def _num(x) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else float("nan")
