"""ABB RAPID `.mod`: one module with the program's positions and `PROC main()`.

    MODULE NAME
        PERS tooldata tcp_tool := [TRUE,[[x,y,z],[q1,q2,q3,q4]],[0.001,[0,0,0.001],[1,0,0,0],0,0,0]];
        CONST jointtarget j1 := [[a1,...,a6],[9E9,9E9,9E9,9E9,9E9,9E9]];
        CONST robtarget p3 := [[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],[9E9,...]];
        PROC main()
            ConfL\\Off;
            MoveAbsJ j1\\NoEOffs, v100, fine, tcp_tool;
            MoveAbsJ j2\\NoEOffs, [v_tcp,v_ori,5000,1000], z1, tcp_tool;
            MoveL p3, [v_tcp,v_ori,5000,1000], fine, tcp_tool\\WObj:=wobj0;
            WaitTime 0.3;
        ENDPROC
    ENDMODULE

Every point is a `jointtarget` (axis angles in degrees, 4 decimals; unused external axes 9E9);
joint moves are `MoveAbsJ` to it. A linear move is `MoveL` to a `robtarget` too: the TCP pose
from FK in the robot's base frame (mm, quaternion w x y z as RAPID orders it), `wobj0` (the
base frame is the world frame), confdata's cf1, cf4, cf6 the quadrants of axes 1, 4, 6 and cfx
0 (not computed: `ConfL\\Off` leaves the configuration to the controller, which starts each line
from the previous point's joints). Speeds are inline speeddata [v_tcp mm/s, v_ori °/s, 5000,
1000] from the retimed move (`tscli.programs.moves`); zones per `tscli.programs.zones`. The tool
is the TCP on the flange (tool0), with tool0's own load: set the real tool's mass and centre of
gravity before running (the simulation has no payload).
"""

from __future__ import annotations

import numpy as np

from tscli.kinematics.rotations_np import matrix_to_quat
from tscli.programs.joints import quadrant, to_controller
from tscli.programs.model import LINEAR, Program
from tscli.programs.names import identifier
from tscli.programs.zones import rapid_zone

NAME_LIMIT = 32
UNUSED = "9E9"
APPROACH_SPEED = "v100"
"""The first move (to the start joints): RAPID's predefined 100 mm/s."""


def _num(v: float, digits: int = 4) -> str:
    text = f"{v:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _wxyz(rot: np.ndarray) -> list[float]:
    x, y, z, w = matrix_to_quat(rot)
    return [w, x, y, z] if w >= 0 else [-w, -x, -y, -z]


def _axes(values: np.ndarray) -> tuple[str, str]:
    """(robax, extax) of joint values in degrees: six robot axes, a seventh as external axis a."""
    robax = [_num(v) for v in values[:6]] + [UNUSED] * max(0, 6 - len(values))
    extax = [_num(v) for v in values[6:]] + [UNUSED] * (6 - len(values[6:]))
    return "[" + ",".join(robax) + "]", "[" + ",".join(extax) + "]"


def write_rapid(program: Program) -> str:
    """The `.mod` text of a program (module docstring)."""
    name = identifier(program.name, NAME_LIMIT)
    t = program.tcp_flange
    tool = "tcp_tool"
    frame = ("[[" + ",".join(_num(1000.0 * v) for v in t[:3, 3]) + "],["
             + ",".join(_num(v, 6) for v in _wxyz(t[:3, :3])) + "]]")
    lines = [f"MODULE {name}"]
    lines += [f"    ! {line}" for line in program.comments]
    lines += ["    ! tool: the TCP on tool0, with tool0's load; set the real tool's mass and centre of gravity",
              f"    PERS tooldata {tool} := [TRUE,{frame},[0.001,[0,0,0.001],[1,0,0,0],0,0,0]];"]
    linear = {m.point for m in program.moves if m.motion == LINEAR}
    for i, point in enumerate(program.points):
        values = to_controller("rapid", point.joints_rad)
        robax, extax = _axes(values)
        note = f"  ! {point.target}" if point.target else ""
        lines.append(f"    CONST jointtarget j{i + 1} := [{robax},{extax}];{note}")
        if i in linear:
            pose = point.tcp_base
            q = point.joints_rad
            conf = [quadrant(q[0]), quadrant(q[3]) if q.size > 3 else 0, quadrant(q[5]) if q.size > 5 else 0, 0]
            lines.append(f"    CONST robtarget p{i + 1} := [[" + ",".join(_num(1000.0 * v) for v in pose[:3, 3]) + "],["
                         + ",".join(_num(v, 6) for v in _wxyz(pose[:3, :3])) + "],["
                         + ",".join(str(c) for c in conf) + f"],[{','.join([UNUSED] * 6)}]];")
    lines += ["    PROC main()", "        ConfL\\Off;"]
    for k, move in enumerate(program.moves):
        i = move.point
        zone = rapid_zone(move.zone_m)
        speed = APPROACH_SPEED if k == 0 else (f"[{_num(max(1.0, move.tcp_speed_mm_s), 1)},"
                                               f"{_num(max(1.0, move.orientation_speed_deg_s), 1)},5000,1000]")
        if move.motion == LINEAR:
            lines.append(f"        MoveL p{i + 1}, {speed}, {zone}, {tool}\\WObj:=wobj0;")
        else:
            lines.append(f"        MoveAbsJ j{i + 1}\\NoEOffs, {speed}, {zone}, {tool};")
        if move.dwell_s > 0:
            lines.append(f"        WaitTime {_num(move.dwell_s, 3)};")
    lines += ["    ENDPROC", "ENDMODULE"]
    return "\n".join(lines) + "\n"
