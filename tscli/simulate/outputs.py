"""What `taskspace simulate` writes: OUT/ID-CONTROLLER.csv and .json (a JointTrajectory), the
robot programs (OUT/ID-CONTROLLER.ls|.mod|.script, by a callable from `tscli.programs`),
OUT/results.json, OUT/replay.html, OUT/report.md.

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
from tscli.simulate.trajectory import joint_trajectory

RESULTS_FILE = "results.json"
REPLAY_FILE = "replay.html"


def csv_name(robot_id: str, controller: str) -> str:
    return f"{robot_id}-{controller}.csv"


def trajectory_json_name(robot_id: str, controller: str) -> str:
    return f"{robot_id}-{controller}.json"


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
                  extra: dict | None = None, replay=None, programs=None) -> dict:
    """Write the CSVs, the JointTrajectory JSONs, (with `programs`, a callable (result, folder) →
    {(robot, controller): entry or None} that writes robot programs into the folder) the programs,
    results.json, (with `replay`, a callable (result) → HTML text) replay.html and (with `report`, a
    callable (result, folder, document)) the report into OUT; the JSON document (CSV and JSON paths
    relative to OUT, each controller's `program` entry where `programs` is given, `extra` keys added)."""
    out = Path(out)
    check_output_folder(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        names, json_names = {}, {}
        for rid, robot in result.robots.items():
            for name, c in robot.controllers.items():
                names[(rid, name)] = csv_name(rid, name)
                (tmp / names[(rid, name)]).write_text(trajectory_text(robot.setup, c))
                json_names[(rid, name)] = trajectory_json_name(rid, name)
                msg = joint_trajectory(robot.setup.pack.joint_names, c.times, c.rows, c.velocities, c.accelerations)
                (tmp / json_names[(rid, name)]).write_text(json.dumps(msg) + "\n")
        doc = {**result.document(names, json_names), **(extra or {})}
        if programs is not None:
            for (rid, name), entry in programs(result, tmp).items():
                doc["robots"][rid]["controllers"][name]["program"] = entry
        (tmp / RESULTS_FILE).write_text(json.dumps(doc, indent=1) + "\n")
        if replay is not None:
            (tmp / REPLAY_FILE).write_text(replay(result), encoding="utf-8")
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
