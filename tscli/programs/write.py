"""OUT/ID-CONTROLLER.ls|.mod|.script: the program of every robot and controller that completed.

    writer = program_writer({"crx10ia": "fanuc", "gofa5": "rapid"}, tolerance_m=0.001)
    entries = writer(result, folder)      # {(robot label, controller): results.json's "program" entry}

`tscli.simulate.outputs.write_outputs` calls it on its temporary folder; each entry is
{"file", "format", "points", "moves", "deviation_bound_mm", "max_deviation_mm",
"max_joint_deviation_deg", "collisions", "collision_free", "min_clearance_m"}
(`tscli.programs.build`). A run that did not complete gets no program (entry None).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from tscli.programs.build import build_program
from tscli.programs.fanuc import write_fanuc
from tscli.programs.formats import EXTENSIONS
from tscli.programs.rapid import write_rapid
from tscli.programs.urscript import write_urscript
from tscli.simulate.waypoints import DEFAULT_TOLERANCE_M

WRITERS = {"fanuc": write_fanuc, "rapid": write_rapid, "urscript": write_urscript}


def program_name(label: str, controller: str, fmt: str) -> str:
    return f"{label}-{controller}.{EXTENSIONS[fmt]}"


def program_writer(formats: dict[str, str | None], tolerance_m: float = DEFAULT_TOLERANCE_M
                   ) -> Callable[[object, Path], dict]:
    """The `write_outputs` callable writing programs in the format of each pack id (None: none)."""

    def write(result, folder: Path) -> dict:
        entries = {}
        for label, robot in result.robots.items():
            fmt = formats.get(robot.setup.pack.id)
            for name, c in robot.controllers.items():
                if fmt is None or not c.summary.get("completed"):
                    entries[(label, name)] = None
                    continue
                program, check = build_program(robot.setup, c, result.process, name, tolerance_m)
                file = program_name(label, name, fmt)
                (Path(folder) / file).write_text(WRITERS[fmt](program))
                entries[(label, name)] = {"file": file, "format": fmt, **check}
        return entries

    return write
