"""URScript `.script`: one function with the program's moves.

    def name():
      set_tcp(p[x, y, z, rx, ry, rz])
      movej([q1, ..., q6], a=a, v=v, r=r)
      movel([q1, ..., q6], a=a, v=v, r=r)
      sleep(0.3)
    end

Joints in radians (6 decimals); `movej`'s v and a are the leading joint's peak velocity (rad/s) and
acceleration (rad/s²) on the retimed move, `movel`'s the TCP's (m/s, m/s²; v the target's
`speed_mm_s` where given). `movel` takes the joint positions too (URScript computes their pose by
forward kinematics) and moves the TCP on a straight line to it. `r` is the blend radius (m) per
`tscli.programs.zones`. set_tcp: the TCP on the flange (x y z m, rotation vector rad).
"""

from __future__ import annotations

from scipy.spatial.transform import Rotation

from tscli.programs.joints import to_controller
from tscli.programs.model import LINEAR, Program
from tscli.programs.names import identifier
from tscli.programs.zones import urscript_blend

NAME_LIMIT = 60


def _f(v: float, digits: int = 6) -> str:
    text = f"{v:.{digits}f}"
    return f"{0.0:.{digits}f}" if float(text) == 0 else text


def write_urscript(program: Program) -> str:
    """The `.script` text of a program (module docstring)."""
    name = identifier(program.name, NAME_LIMIT).lower()
    t = program.tcp_flange
    rv = Rotation.from_matrix(t[:3, :3]).as_rotvec()
    lines = [f"def {name}():"]
    lines += [f"  # {line}" for line in program.comments]
    lines.append("  set_tcp(p[" + ", ".join(_f(v) for v in [*t[:3, 3], *rv]) + "])")
    for move in program.moves:
        q = to_controller("urscript", program.points[move.point].joints_rad)
        joints = "[" + ", ".join(_f(v) for v in q) + "]"
        r = urscript_blend(move.zone_m, program.points, move.point)
        if move.motion == LINEAR:
            v, a = move.tcp_speed_mm_s / 1000.0, move.tcp_acceleration_mm_s2 / 1000.0
            call = "movel"
        else:
            v, a = move.joint_velocity_rad_s, move.joint_acceleration_rad_s2
            call = "movej"
        v, a = max(v, 1e-3), max(a, 1e-3)
        target = program.points[move.point].target
        note = f"  # {target}" if target else ""
        lines.append(f"  {call}({joints}, a={_f(a, 4)}, v={_f(v, 4)}, r={_f(r, 4)}){note}")
        if move.dwell_s > 0:
            lines.append(f"  sleep({_f(move.dwell_s, 3)})")
    lines.append("end")
    return "\n".join(lines) + "\n"
