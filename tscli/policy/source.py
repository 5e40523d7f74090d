"""Which policy an evaluation uses when none is named: the newest finished run, else the shared one.

Order: `--run RUN` or `--checkpoint PATH` when given; otherwise the newest run folder under
`./runs` that has `export/policy.pt` (newest by run.json's "started" time, folder mtime when
run.json lacks it); otherwise the shared policy shipped inside the package, `tscli/data/policy/`
(laid out like a run folder: recipe.toml, run.json, export/).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import tscli
from tscli.policy.errors import PolicyError
from tscli.policy.loaded import POLICY_FILE, LoadedPolicy, load_checkpoint, load_run
from tscli.train.run_folder import RUN_FILE

SHARED_POLICY_DIR = Path(tscli.__file__).resolve().parent / "data" / "policy"
"""Where a shared policy ships inside the package (same layout as a run folder)."""

DEFAULT_RUNS_DIR = Path("runs")


@dataclass
class PolicyChoice:
    """The policy picked and why.

    Attributes:
        policy: the loaded policy.
        how: "run", "checkpoint", "newest run" or "shared policy".
        skipped: newer run folders passed over because they have no export/policy.pt.
    """

    policy: LoadedPolicy
    how: str
    skipped: list[Path] = field(default_factory=list)


def run_start_time(run_dir: Path) -> float:
    """Seconds since the epoch at which a run started: run.json "started", else the folder's mtime."""
    try:
        started = json.loads((run_dir / RUN_FILE).read_text()).get("started")
        return time.mktime(time.strptime(started, "%Y-%m-%dT%H:%M:%S%z"))
    except (OSError, ValueError, TypeError, AttributeError, json.JSONDecodeError):
        return run_dir.stat().st_mtime


def run_folders(runs_dir: Path) -> list[Path]:
    """Run folders (holding run.json) directly under `runs_dir`, newest first."""
    if not runs_dir.is_dir():
        return []
    runs = [p for p in runs_dir.iterdir() if p.is_dir() and (p / RUN_FILE).is_file()]
    return sorted(runs, key=lambda p: (run_start_time(p), p.stat().st_mtime, p.name), reverse=True)


def newest_run(runs_dir: Path = DEFAULT_RUNS_DIR, need: str = POLICY_FILE) -> tuple[Path | None, list[Path]]:
    """(newest run folder under runs_dir holding `need`, newer folders skipped for lacking it)."""
    skipped = []
    for run in run_folders(runs_dir):
        if (run / need).is_file():
            return run, skipped
        skipped.append(run)
    return None, skipped


def choose_policy(run: Path | None = None, checkpoint: Path | None = None,
                  runs_dir: Path = DEFAULT_RUNS_DIR, shared_dir: Path = SHARED_POLICY_DIR) -> PolicyChoice:
    """Load the policy named, or the newest run's, or the shared one; PolicyError if there is none."""
    if run is not None and checkpoint is not None:
        raise PolicyError("give either --run or --checkpoint, not both")
    if run is not None:
        return PolicyChoice(load_run(Path(run)), "run")
    if checkpoint is not None:
        return PolicyChoice(load_checkpoint(Path(checkpoint)), "checkpoint")
    newest, skipped = newest_run(Path(runs_dir))
    if newest is not None:
        return PolicyChoice(load_run(newest), "newest run", skipped)
    if (shared_dir / POLICY_FILE).is_file():
        return PolicyChoice(load_run(shared_dir), "shared policy", skipped)
    why = (f"no run under {runs_dir}/ has {POLICY_FILE}" + (f" ({len(skipped)} unfinished)" if skipped else "")
           if Path(runs_dir).is_dir() else f"there is no {runs_dir}/ folder here")
    raise PolicyError(f"no policy to evaluate: {why}, and this build ships no shared policy ({shared_dir} does not "
                    f"exist); fix: pass --run RUN or --checkpoint PATH, or train one with "
                    f"taskspace train recipes/quickstart.toml")
