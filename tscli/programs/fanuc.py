"""FANUC `.LS`: the text form of a teach-pendant program (FANUC's MakeTP turns it into a `.TP`).

    /PROG  NAME
    /ATTR  (owner, comment, ..., DEFAULT_GROUP = 1,*,*,*,*;)
    /MN    numbered lines: `J P[1] 10% FINE ;`, `L P[2:"pick"] 250mm/sec CNT20 ;`, `WAIT 0.30(sec) ;`
    /POS   every P in joint representation: `P[1]{ GP1: UF : 0, UT : 1, J1= 0.000 deg, ... };`
    /END

Joint moves take their speed as a share of the joints' maximum speed (`k%`, the move's
`joint_speed_fraction`), linear moves in mm/sec; zones per `tscli.programs.zones`. Joints are
in the controller's convention (`tscli.programs.joints`: J3 with the J2/J3 interaction), degrees,
3 decimals. The tool is UTOOL 1 (set it to the TCP the remarks state), user frame 0; remarks are
short (FANUC's 32 characters).
"""

from __future__ import annotations

import math
import textwrap
import time

from scipy.spatial.transform import Rotation

from tscli.programs.joints import to_controller
from tscli.programs.model import LINEAR, Program
from tscli.programs.names import identifier
from tscli.programs.zones import fanuc_zone

NAME_LIMIT = 36
COMMENT_LIMIT = 16
REMARK_LIMIT = 32
"""FANUC's limits for a program name, a position or program comment, and a remark (`!...`) line."""


def remarks(program: Program) -> list[str]:
    """The remark lines (each at most REMARK_LIMIT characters): UTOOL 1's values, x y z (mm) and
    w p r (deg, FANUC's fixed-axis x y z angles) of the TCP; where the program comes from; its
    deviation bound and re-check; that no controller ran it."""
    t = program.tcp_flange
    w, p, r = Rotation.from_matrix(t[:3, :3]).as_euler("xyz", degrees=True)
    x, y, z = (1000.0 * v for v in t[:3, 3])
    figures = program.deviation
    lines = [f"UTOOL1 xyz mm {x:.1f},{y:.1f},{z:.1f}", f"UTOOL1 wpr deg {w:.1f},{p:.1f},{r:.1f}",
             f"taskspace {program.controller}", f"robot {program.robot}"]
    if figures:
        lines.append(f"within {figures['deviation_bound_mm']:g} mm, {figures['collisions']} hits")
    lines.append("not run on a FANUC controller")
    return [part for line in lines for part in textwrap.wrap(line, REMARK_LIMIT)]


def write_fanuc(program: Program, now: float | None = None) -> str:
    """The `.LS` text of a program (module docstring); `now`: the CREATE/MODIFIED time (epoch s)."""
    name = identifier(program.name, NAME_LIMIT, upper=True)
    stamp = time.strftime("DATE %y-%m-%d  TIME %H:%M:%S", time.gmtime(time.time() if now is None else now))
    body = ["UFRAME_NUM=0", "UTOOL_NUM=1"]
    body += [f"!{line}" for line in remarks(program)]
    for move in program.moves:
        point = program.points[move.point]
        label = f'P[{move.point + 1}:"{point.target[:COMMENT_LIMIT]}"]' if point.target else f"P[{move.point + 1}]"
        zone = fanuc_zone(move.zone_m, program.points, move.point)
        if move.motion == LINEAR:
            body.append(f"L {label} {max(1, int(round(move.tcp_speed_mm_s)))}mm/sec {zone}")
        else:
            body.append(f"J {label} {max(1, min(100, int(math.ceil(100.0 * move.joint_speed_fraction - 1e-9))))}% "
                        f"{zone}")
        if move.dwell_s > 0:
            body.append(f"WAIT {move.dwell_s:6.2f}(sec)")
    lines = [f"/PROG  {name}", "/ATTR", "OWNER\t\t= MNEDITOR;", f'COMMENT\t\t= "{"taskspace"[:COMMENT_LIMIT]}";',
             "PROG_SIZE\t= 0;", f"CREATE\t\t= {stamp};", f"MODIFIED\t= {stamp};", "FILE_NAME\t= ;", "VERSION\t\t= 0;",
             f"LINE_COUNT\t= {len(body)};", "MEMORY_SIZE\t= 0;", "PROTECT\t\t= READ_WRITE;",
             "TCD:  STACK_SIZE\t= 0,", "      TASK_PRIORITY\t= 50,", "      TIME_SLICE\t= 0,",
             "      BUSY_LAMP_OFF\t= 0,", "      ABORT_REQUEST\t= 0,", "      PAUSE_REQUEST\t= 0;",
             "DEFAULT_GROUP\t= 1,*,*,*,*;", "CONTROL_CODE\t= 00000000 00000000;", "/MN"]
    for i, text in enumerate(body, 1):
        motion = text[:2] in ("J ", "L ")
        lines.append(f"{i:4d}:{'' if motion else '  '}{text} ;")
    lines.append("/POS")
    for i, point in enumerate(program.points):
        values = to_controller("fanuc", point.joints_rad, program.j23_factor)
        label = f'P[{i + 1}:"{point.target[:COMMENT_LIMIT]}"]' if point.target else f"P[{i + 1}]"
        joints = [f"J{j + 1}= {round(v, 3) + 0.0:9.3f} deg" for j, v in enumerate(values)]
        rows = [",\t".join(joints[k:k + 3]) for k in range(0, len(joints), 3)]
        lines += [f"{label}{{", "   GP1:", "\tUF : 0, UT : 1,\t", "\t" + ",\n\t".join(rows), "};"]
    lines.append("/END")
    return "\n".join(lines) + "\n"
