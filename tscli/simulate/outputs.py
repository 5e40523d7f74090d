"""What `taskspace simulate` writes: OUT/ID-CONTROLLER.csv, OUT/results.json, OUT/report.md.

Everything is written into a temporary folder next to OUT and moved into place at the end, so a
failure leaves no half-written OUT, and an existing OUT is replaced only with `force`.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

from tscli.output_paths import check_writable_folder
from tscli.simulate.runner import SimulationResult, trajectory_text
from tscli.simulate.setup import SimulationError

RESULTS_FILE = "results.json"


def csv_name(robot_id: str, controller: str) -> str:
    return f"{robot_id}-{controller}.csv"


def check_output_folder(out: Path, force: bool) -> None:
    """SimulationError if OUT is a file, or a non-empty folder without `force`; EvalError if OUT's
    folder cannot take it (read-only, a file in the path): OUT is written next to itself first
    and moved into place (the module docstring), so its parent folder must be writable."""
    out = Path(out)
    if out.is_file():
        raise SimulationError(f"-o {out}: is a file; fix: name a folder for the simulation's outputs")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise SimulationError(f"-o {out}: the folder exists and is not empty; fix: pass --force to replace it, "
                              f"or choose another -o folder")
    check_writable_folder(out.absolute().parent, f"-o {out}", "choose an -o folder in a place you can write to")


def write_outputs(result: SimulationResult, out: Path, force: bool = False, report=None,
                  extra: dict | None = None) -> dict:
    """Write the CSVs, results.json and (with `report`, a callable (result, folder, document)) the
    report into OUT; the JSON document (CSV paths relative to OUT, `extra` keys added)."""
    out = Path(out)
    check_output_folder(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        names = {}
        for rid, robot in result.robots.items():
            for name, c in robot.controllers.items():
                names[(rid, name)] = csv_name(rid, name)
                (tmp / names[(rid, name)]).write_text(trajectory_text(robot.setup, c))
        doc = {**result.document(names), **(extra or {})}
        (tmp / RESULTS_FILE).write_text(json.dumps(doc, indent=1) + "\n")
        if report is not None:
            report(result, tmp, doc)
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}-old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return doc


def write_json(doc: dict, path: Path) -> None:
    """The JSON document to `path`, atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    os.replace(tmp, path)
