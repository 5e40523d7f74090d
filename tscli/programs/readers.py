"""Small readers of the three program formats, from the vendors' documented syntax.

    read_fanuc(text) / read_rapid(text) / read_urscript(text) → ReadProgram

Each gives back the motion instructions in order — the move type, the target's joints as the
program states them (the controller's convention and units: degrees for FANUC and RAPID, radians
for URScript), the speed and zone as written — and the waits. They read what this project writes
and the common hand-written forms (FANUC positions with comments, RAPID inline or declared data,
URScript keyword or positional arguments); anything else is a ValueError naming the line.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field


@dataclass
class ReadMove:
    """One motion instruction: kind (FANUC "J"/"L", RAPID "MoveAbsJ"/"MoveJ"/"MoveL", URScript
    "movej"/"movel"), the target's name in the program, its joints (None for a RAPID robtarget:
    `pose` instead: position mm and quaternion w x y z), speed and zone as written."""

    kind: str
    target: str
    joints: list[float] | None
    speed: str
    zone: str
    pose: list[float] | None = None
    args: dict = field(default_factory=dict)


@dataclass
class ReadProgram:
    name: str
    moves: list[ReadMove]
    waits_s: list[float]


# ------------------------------------------------------------------ FANUC .LS

_LS_LINE = re.compile(r"^\s*(\d+):\s*(.*?)\s*;\s*$")
_LS_MOTION = re.compile(r"^(J|L|C)\s+P\[(\d+)(?::\s*\"[^\"]*\")?\]\s+(\d+(?:\.\d+)?)\s*"
                        r"(%|mm/sec|cm/min|inch/min|deg/sec"
                        r"|sec|msec)\s+(FINE|CNT\s*\d+)(.*)$")
_LS_WAIT = re.compile(r"^WAIT\s+(\d+(?:\.\d*)?)\s*\(sec\)$")
_LS_POS = re.compile(r"P\[(\d+)(?::\s*\"[^\"]*\")?\]\s*\{(.*?)\}\s*;", re.S)
_LS_JOINT = re.compile(r"J(\d+)\s*=\s*(-?\d+(?:\.\d*)?)\s*deg")


def read_fanuc(text: str) -> ReadProgram:
    """A `.LS` file: `/PROG name`, `/MN` numbered lines (`J P[i] k% FINE|CNTk ;`,
    `L P[i] v mm/sec ... ;`, `WAIT t(sec) ;`), `/POS` positions in joint representation."""
    sections: dict[str, list[str]] = {}
    current, name = None, ""
    for line in text.splitlines():
        head = line.strip()
        if head.startswith("/"):
            word = head.split()[0]
            current = word
            sections.setdefault(word, [])
            if word == "/PROG":
                name = head.split()[1] if len(head.split()) > 1 else ""
            continue
        if current is not None:
            sections[current].append(line)
    for needed in ("/PROG", "/MN", "/POS", "/END"):
        if needed not in sections:
            raise ValueError(f"no {needed} section")
    positions: dict[int, list[float]] = {}
    for match in _LS_POS.finditer("\n".join(sections["/POS"])):
        joints = sorted((int(j), float(v)) for j, v in _LS_JOINT.findall(match.group(2)))
        if not joints:
            raise ValueError(f"P[{match.group(1)}]: not in joint representation")
        positions[int(match.group(1))] = [v for _, v in joints]
    moves, waits = [], []
    for line in sections["/MN"]:
        if not line.strip():
            continue
        m = _LS_LINE.match(line)
        if not m:
            raise ValueError(f"/MN line {line!r}: expected 'N: instruction ;'")
        body = m.group(2)
        motion = _LS_MOTION.match(body)
        if motion:
            kind, index, value, unit, zone, _ = motion.groups()
            if int(index) not in positions:
                raise ValueError(f"/MN line {m.group(1)}: P[{index}] is not in /POS")
            moves.append(ReadMove(kind, f"P[{index}]", positions[int(index)], f"{value}{unit}", zone.replace(" ", "")))
            continue
        wait = _LS_WAIT.match(body)
        if wait:
            waits.append(float(wait.group(1)))
    return ReadProgram(name, moves, waits)


# ------------------------------------------------------------------ ABB RAPID .mod

_RAPID_DECL = re.compile(r"^(CONST|PERS|VAR)\s+(\w+)\s+(\w+)\s*:=\s*(.*)$", re.S)
_RAPID_MOVE = re.compile(r"^(MoveAbsJ|MoveJ|MoveL)\s+(.*)$", re.S)


def _rapid_statements(text: str) -> list[str]:
    """The statements: comments (`!` to the end of a line, outside strings) removed; the header
    lines `MODULE name[(attributes)]`, `PROC name(...)`, `ENDPROC`, `ENDMODULE` (which end without
    `;`) each a statement of their own; the rest split at `;`."""
    clean = []
    for line in text.splitlines():
        out, quoted = [], False
        for ch in line:
            if ch == '"':
                quoted = not quoted
            if ch == "!" and not quoted:
                break
            out.append(ch)
        line = "".join(out).strip()
        if re.match(r"^(MODULE\s+\w+(\s*\([^)]*\))?|(LOCAL\s+)?PROC\s+\w+\s*\([^)]*\)|ENDPROC|ENDMODULE)$", line):
            line += ";"
        clean.append(line)
    return [" ".join(part.split()) for part in " ".join(clean).split(";") if part.strip()]


def _aggregate(text: str):
    """A RAPID aggregate `[[1,2],[3,9E9]]` (or a number) as nested Python lists."""
    return ast.literal_eval(re.sub(r"\bTRUE\b", "True", re.sub(r"\bFALSE\b", "False", text.strip())))


def _split_args(text: str) -> list[str]:
    """Top-level comma-separated arguments (brackets nest)."""
    parts, depth, buf = [], 0, []
    for ch in text:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "," and depth == 0:
            parts.append("".join(buf).strip())
            buf = []
        else:
            buf.append(ch)
    parts.append("".join(buf).strip())
    return [p for p in parts if p]


def read_rapid(text: str) -> ReadProgram:
    """A `.mod` file: `MODULE name`, data declarations (`CONST jointtarget n := [[robax],[extax]];`,
    `robtarget`), `PROC main()` with `MoveAbsJ jt[\\NoEOffs], speed, zone, tool;`,
    `MoveJ|MoveL robtarget, speed, zone, tool[\\WObj:=w];`, `WaitTime t;`, `ENDPROC`, `ENDMODULE`."""
    statements = _rapid_statements(text)
    if not statements or not statements[0].startswith("MODULE "):
        raise ValueError("expected MODULE name first")
    name = statements[0].split()[1].split("(")[0]
    data: dict[str, tuple[str, object]] = {}
    moves, waits, proc, ended = [], [], None, False
    for s in statements[1:]:
        head = s.split(" ", 1)[0]
        if head in ("PROC", "LOCAL"):
            proc = s.split("PROC", 1)[1].split("(")[0].strip()
            continue
        if head == "ENDPROC":
            proc = None
            continue
        if head == "ENDMODULE":
            ended = True
            break
        decl = _RAPID_DECL.match(s)
        if decl and proc is None:
            _, kind, ident, value = decl.groups()
            data[ident] = (kind, _aggregate(value))
            continue
        if proc != "main":
            continue
        move = _RAPID_MOVE.match(s)
        if move:
            kind, rest = move.groups()
            args = _split_args(rest)
            if len(args) < 4:
                raise ValueError(f"{s!r}: expected target, speed, zone, tool")
            point = args[0].split("\\")[0].strip()
            value = _aggregate(point) if point.startswith("[") else data.get(point, (None, None))[1]
            if value is None:
                raise ValueError(f"{s!r}: {point} is not declared")
            joints, pose = None, None
            if kind == "MoveAbsJ":
                joints = [float(v) for v in [*value[0], *value[1]] if float(v) < 8.9e9]
            else:
                pose = [float(v) for v in [*value[0], *value[1]]]
            moves.append(ReadMove(kind, point, joints, args[1], args[2].split("\\")[0].strip(), pose,
                                  {"tool": args[3]}))
            continue
        if head == "WaitTime":
            waits.append(float(s.split(None, 1)[1]))
    if not ended:
        raise ValueError("no ENDMODULE")
    return ReadProgram(name, moves, waits)


# ------------------------------------------------------------------ URScript

_UR_DEF = re.compile(r"^def\s+(\w+)\s*\(\s*\)\s*:\s*$")
_UR_CALL = re.compile(r"^(movej|movel|movep|sleep|set_tcp)\s*\((.*)\)\s*$")
_UR_ORDER = {"movej": ("q", "a", "v", "t", "r"), "movel": ("pose", "a", "v", "t", "r"),
             "movep": ("pose", "a", "v", "r")}


def read_urscript(text: str) -> ReadProgram:
    """A `.script` file: `def name():` ... `end`, with `movej(q, a=1.4, v=1.05, t=0, r=0)`,
    `movel(pose or q, a=1.2, v=0.25, t=0, r=0)` (keyword or positional arguments; `p[...]` a pose,
    `[...]` joint positions), `sleep(t)`, `#` comments."""
    name, moves, waits, inside = "", [], [], False
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        d = _UR_DEF.match(line)
        if d:
            name, inside = d.group(1), True
            continue
        if line == "end":
            inside = False
            continue
        call = _UR_CALL.match(line)
        if not call or not inside:
            continue
        fn, argtext = call.groups()
        args = _split_args(argtext)
        if fn == "sleep":
            waits.append(float(args[0]))
            continue
        if fn == "set_tcp":
            continue
        values: dict[str, str] = {}
        for i, arg in enumerate(args):
            key, eq, val = arg.partition("=")
            if eq and key.strip().isidentifier():
                values[key.strip()] = val.strip()
            else:
                values[_UR_ORDER[fn][i]] = arg
        first = values.get("q", values.get("pose"))
        if first is None:
            raise ValueError(f"line {number}: {fn} without a target")
        is_pose = first.startswith("p[")
        numbers = [float(v) for v in ast.literal_eval(first[1:] if is_pose else first)]
        moves.append(ReadMove(fn, f"line {number}", None if is_pose else numbers, values.get("v", ""),
                              values.get("r", "0"), numbers if is_pose else None, values))
    return ReadProgram(name, moves, waits)
