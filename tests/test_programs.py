"""Robot programs (`tscli.programs`, `simulate --program`): every written program read back by the
format's reader and compared with the CSV rows it came from, the waypoint subsample's deviation
bound, the program path's re-check, and bad input."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import cell_setups, run_main
from tscli.programs.formats import ProgramError, program_format
from tscli.programs.joints import from_controller, to_controller
from tscli.programs.readers import read_fanuc, read_rapid, read_urscript
from tscli.simulate.waypoints import deviation_m, interpolate, subsample
from tscli.robots.registry import get_pack
from tscli.simulate.trajectory import read_trajectory_csv

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ("lrmate200id4s", "gofa5", "ur5e")  # one robot per vendor
READERS = {"ls": ("fanuc", read_fanuc), "mod": ("rapid", read_rapid), "script": ("urscript", read_urscript)}
LINEAR_KINDS = {"L", "MoveL", "movel"}


class _Capture:
    def readouterr(self):
        class Out:
            out = err = ""
        return Out()


@pytest.fixture(scope="module")
def pick_and_place(tmp_path_factory):
    """`simulate cells/pick_and_place.toml` with joint_path and planner on one robot per vendor:
    (OUT, results.json)."""
    out = tmp_path_factory.mktemp("programs") / "out"
    mp = pytest.MonkeyPatch()
    try:
        code, _, err = run_main(_Capture(), mp, "simulate", ROOT / "cells" / "pick_and_place.toml", "--robot",
                                ",".join(ROBOTS), "--controller", "joint_path,planner", "-o", out, "--no-report",
                                "--no-replay")
    finally:
        mp.undo()
    assert code == 0, err
    return out, json.loads((out / "results.json").read_text())


def _written(doc):
    return [(rid, name, c["program"]) for rid, r in doc["robots"].items() for name, c in r["controllers"].items()
            if c.get("program")]


def test_every_completed_run_gets_its_vendors_program_and_no_other(pick_and_place):
    out, doc = pick_and_place
    formats = {"lrmate200id4s": "fanuc", "gofa5": "rapid", "ur5e": "urscript"}
    for rid, r in doc["robots"].items():
        for name, c in r["controllers"].items():
            entry = c["program"]
            if not c["completed"]:
                assert entry is None
                assert not any((out / f"{rid}-{name}.{ext}").exists() for ext in ("ls", "mod", "script"))
                continue
            assert entry["format"] == formats[rid] and (out / entry["file"]).is_file()
            assert entry["file"] == f"{rid}-{name}." + {"fanuc": "ls", "rapid": "mod", "urscript": "script"}[
                entry["format"]]
            assert entry["max_deviation_mm"] <= entry["deviation_bound_mm"] == 1.0
            assert entry["collision_free"] and entry["collisions"] == 0 and entry["min_clearance_m"] > 0
    assert {e["format"] for _, _, e in _written(doc)} == {"fanuc", "rapid", "urscript"}


def _segment_rows(targets: list[str]) -> dict[str, int]:
    """Each target's last row in the CSV (its dwell row where it has one: the same joints)."""
    rows = {}
    for i, name in enumerate(targets):
        if i > 0 and (i + 1 == len(targets) or targets[i + 1] != name):
            rows.setdefault(name, i)
    return rows


@pytest.mark.parametrize("robot", ROBOTS)
def test_programs_read_back_to_the_csv_rows(pick_and_place, robot):
    """The reader's joint targets (controller convention) against the CSV rows converted the same
    way: each within 1e-3 deg of a row, in order; each target's row is among them."""
    out, doc = pick_and_place
    pack = get_pack(robot)
    entries = [(name, e) for rid, name, e in _written(doc) if rid == robot]
    assert entries, f"no program for {robot}"
    for name, entry in entries:
        fmt, reader = READERS[entry["file"].rsplit(".", 1)[1]]
        program = reader((out / entry["file"]).read_text())
        _, _, targets, q, _ = read_trajectory_csv(out / doc["robots"][robot]["controllers"][name]["trajectory_csv"])
        csv = np.stack([to_controller(fmt, row, pack.j23_factor) for row in q])
        if fmt == "urscript":
            csv = np.degrees(csv)
        moves = program.moves
        assert len(moves) == entry["moves"]
        matched, cursor = [], 0
        for move in moves:
            joints = move.joints
            if joints is None:  # RAPID's MoveL: a robtarget (test_rapid_jointtargets_and_robtargets_...)
                continue
            values = np.degrees(joints) if fmt == "urscript" else np.asarray(joints)
            err = np.abs(csv[cursor:] - values[None]).max(axis=1)
            hit = int(np.argmax(err <= 1e-3))
            assert err[hit] <= 1e-3, f"{entry['file']}: {move.target} is {err.min():.2e} deg from every later row"
            cursor += hit
            matched.append(cursor)
        for target, row in _segment_rows(targets).items():
            at_target = [m for m in matched  # the row, or one as near it as the format's decimals tell apart
                         if targets[m] == target and np.degrees(np.abs(q[m] - q[row])).max() <= 2e-3]
            assert at_target or fmt == "rapid", f"{entry['file']}: target {target!r} (row {row}) missing"
        # the moves into the process's linear targets are linear, a dwell is a wait, the last an exact stop
        linear = sum(m.kind in LINEAR_KINDS for m in moves)
        assert linear == 4  # pick, lift, place, retreat
        assert program.waits_s == [0.3, 0.3]
        assert moves[-1].zone in ("FINE", "fine", "0.0000")
        back = from_controller(fmt, np.radians(values) if fmt == "urscript" else values, pack.j23_factor)
        assert back.shape == (pack.dof,)


def test_rapid_jointtargets_and_robtargets_match_the_csv(pick_and_place):
    """Every RAPID jointtarget (degrees) is a CSV row within 1e-3 deg, and each MoveL robtarget is the
    TCP pose of that row (the robot stands at the cell origin: base frame = cell frame)."""
    from tscli.programs.readers import _aggregate, _rapid_statements

    out, doc = pick_and_place
    assert doc["robots"]["gofa5"]["base_pose"]["position_m"] == [0.0, 0.0, 0.0]
    for rid, name, entry in _written(doc):
        if entry["format"] != "rapid":
            continue
        text = (out / entry["file"]).read_text()
        _, _, _, q, tcp = read_trajectory_csv(out / doc["robots"][rid]["controllers"][name]["trajectory_csv"])
        decl = {}
        for s in _rapid_statements(text):
            parts = s.split(None, 3)
            if parts[0] == "CONST":
                decl[parts[2]] = _aggregate(parts[3].split(":=", 1)[1])
        joints = {k: np.array(v[0], dtype=float) for k, v in decl.items() if k.startswith("j")}
        for key, values in joints.items():
            err = np.abs(np.degrees(q) - values[None]).max(axis=1)
            assert err.min() <= 1e-3, key
            row = int(np.argmin(err))
            pose_key = "p" + key[1:]
            if pose_key in decl:
                position, quat_wxyz = np.array(decl[pose_key][0]), np.array(decl[pose_key][1])
                np.testing.assert_allclose(position, 1000.0 * tcp[row, :3], atol=1e-3)
                xyzw = tcp[row, 3:]
                assert abs(abs(float(np.dot(quat_wxyz, [xyzw[3], *xyzw[:3]]))) - 1.0) < 1e-6
        moves = read_rapid(text).moves
        assert sum(m.kind == "MoveL" for m in moves) == 4 and all(m.pose is not None for m in moves
                                                                    if m.kind == "MoveL")


def _planar_tcp(q: np.ndarray) -> np.ndarray:
    """A planar two-link arm (links 0.5 m and 0.4 m): joints (B, 2) → TCP (B, 3)."""
    x = 0.5 * np.cos(q[:, 0]) + 0.4 * np.cos(q[:, 0] + q[:, 1])
    y = 0.5 * np.sin(q[:, 0]) + 0.4 * np.sin(q[:, 0] + q[:, 1])
    return np.stack([x, y, np.zeros_like(x)], axis=1)


def test_the_subsample_keeps_joint_interpolation_within_its_bound():
    t = np.linspace(0.0, 1.0, 400)
    rows = np.stack([1.2 * np.sin(3.0 * t), 0.8 * t ** 2 - 0.5 * t], axis=1)  # a curved joint path
    positions = _planar_tcp(rows)
    counts = []
    for tol in (0.0005, 0.002, 0.01):
        keep = subsample(rows, _planar_tcp, tol)
        assert keep[0] == 0 and keep[-1] == len(rows) - 1 and keep == sorted(set(keep))
        # independent of the module's own measure: each dropped row against the joint line at its share
        worst = 0.0
        for a, b in zip(keep[:-1], keep[1:]):
            seg = rows[a:b + 1]
            s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seg, axis=0), axis=1))])
            for k in range(1, b - a):
                q = rows[a] + s[k] / s[-1] * (rows[b] - rows[a])
                worst = max(worst, float(np.linalg.norm(_planar_tcp(q[None])[0] - positions[a + k])))
        assert worst <= tol
        assert float(deviation_m(rows, keep, _planar_tcp).max()) == pytest.approx(worst, abs=1e-12)
        counts.append(len(keep))
    assert counts[0] > counts[1] > counts[2] >= 2
    line = np.linspace([0.0, 0.0], [1.0, -0.5], 50)
    assert subsample(line, _planar_tcp, 1e-6) == [0, 49]  # a joint line needs only its ends
    np.testing.assert_allclose(interpolate(line, 0, 49), line[1:-1], atol=1e-12)


def test_a_program_that_cuts_the_planners_corner_is_rechecked_and_reported(tmp_path, capsys, monkeypatch):
    """The planner goes round a post; with a deviation bound so loose that only the targets stay,
    the program's joint line runs through it: the re-check says so, and the default bound does not."""
    from test_simulate import POST_CELL, write_cell

    cell = write_cell(tmp_path, POST_CELL, "post")
    docs = {}
    for mm in ("1000", "1"):
        out = tmp_path / f"out{mm}"
        code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "planner", "-o", out,
                                     "--no-report", "--no-replay", "--program-deviation-mm", mm)
        assert code == 0, err
        docs[mm] = json.loads((out / "results.json").read_text())["robots"]["crx10ia"]["controllers"]["planner"]
        if mm == "1000":
            assert "the program's path collides" in " ".join(stdout.split())
    loose, tight = docs["1000"], docs["1"]
    assert loose["completed"] and loose["collisions"] == 0  # the simulated path is free
    assert loose["program"]["format"] == "fanuc"
    assert not loose["program"]["collision_free"] and loose["program"]["collisions"] > 0
    assert loose["program"]["min_clearance_m"] < 0
    assert tight["program"]["collision_free"] and tight["program"]["points"] > loose["program"]["points"]
    assert tight["program"]["max_deviation_mm"] <= 1.0
    out = tmp_path / "none"
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "planner", "-o", out,
                            "--no-report", "--no-replay", "--program", "none")
    assert code == 0, err
    assert json.loads((out / "results.json").read_text())["robots"]["crx10ia"]["controllers"]["planner"][
        "program"] is None
    assert not list(out.glob("*.ls"))


@pytest.mark.parametrize("program, robot, says", [
    ("rapid", "crx10ia", "--program rapid: robot crx10ia's vendor is 'FANUC', not 'ABB'"),
    ("urscript", "gofa5", "--program urscript: robot gofa5's vendor is 'ABB', not 'Universal Robots'"),
    ("fanuc", "ur5e", "--program fanuc: robot ur5e"),
    ("kuka", "gofa5", "--program kuka: unknown format"),
])
def test_a_format_the_robot_cannot_take_is_one_line_before_anything_runs(program, robot, says, tmp_path, capsys,
                                                                        monkeypatch):
    out = tmp_path / "out"
    code, _, err = run_main(capsys, monkeypatch, "simulate", ROOT / "cells" / "pick_and_place.toml", "--robot", robot,
                            "--program", program, "-o", out)
    text = " ".join(err.split())
    assert code == 2 and says in text and "fix:" in text, err
    assert len(err.strip().splitlines()) == 1 or "\n" not in text
    assert "Traceback" not in err and not out.exists() and not list(tmp_path.iterdir())


def test_a_pack_of_another_vendor_gets_no_program_and_a_note(tmp_path, capsys, monkeypatch):
    packs = tmp_path / "packs"
    shutil.copytree(ROOT / "robot_packs" / "gofa5", packs / "arm_x")
    toml = packs / "arm_x" / "robot.toml"
    toml.write_text(toml.read_text().replace('id = "gofa5"', 'id = "arm_x"').replace('vendor = "ABB"',
                                                                                   'vendor = "Acme"'))
    out = tmp_path / "out"
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", ROOT / "cells" / "seam.toml", "--robot", "arm_x",
                                 "--robot-path", packs, "--controller", "joint_path", "-o", out, "--no-report",
                                 "--no-replay")
    assert code == 0, err
    text = " ".join(stdout.split())
    assert "note: arm_x: vendor 'Acme' has no program format, no program written" in text
    doc = json.loads((out / "results.json").read_text())
    entry = doc["robots"]["arm_x"]["controllers"]["joint_path"]
    assert entry["completed"] and entry["program"] is None
    assert not [p for p in out.iterdir() if p.suffix in (".ls", ".mod", ".script")]
    code, _, err = run_main(capsys, monkeypatch, "simulate", ROOT / "cells" / "seam.toml", "--robot", "arm_x",
                            "--robot-path", packs, "--program", "rapid", "-o", tmp_path / "out2")
    assert code == 2 and "robot arm_x's vendor is 'Acme', not 'ABB'" in " ".join(err.split())
    assert not (tmp_path / "out2").exists()


def test_auto_and_explicit_choice_by_vendor():
    crx, gofa, ur = get_pack("crx10ia"), get_pack("gofa5"), get_pack("ur5e")
    assert program_format(crx, "auto") == ("fanuc", None)
    assert program_format(gofa, "auto") == ("rapid", None)
    assert program_format(ur, "auto") == ("urscript", None)
    assert program_format(gofa, "none") == (None, None)
    unknown = dataclasses.replace(gofa, vendor="unknown")
    fmt, note = program_format(unknown, "auto")
    assert fmt is None and "vendor 'unknown' has no program format" in note and "add-robot --vendor" in note
    with pytest.raises(ProgramError, match="--program rapid: robot gofa5's vendor is 'unknown', not 'ABB'"):
        program_format(unknown, "rapid")
    no_j23 = dataclasses.replace(crx, j23_factor=None)
    assert program_format(no_j23, "auto")[0] is None
    with pytest.raises(ProgramError, match="j23_factor"):
        program_format(no_j23, "fanuc")
    assert program_format(dataclasses.replace(gofa, vendor="  abb "), "rapid") == ("rapid", None)


def test_fanuc_joints_carry_the_j2_j3_interaction():
    q = np.radians([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    assert to_controller("fanuc", q, 1)[2] == pytest.approx(10.0)  # J3 - J2
    np.testing.assert_allclose(from_controller("fanuc", to_controller("fanuc", q, 1), 1), q)
    np.testing.assert_allclose(to_controller("rapid", q), np.degrees(q))
    assert get_pack("lrmate200id4s").j23_factor == 1 and get_pack("crx10ia").j23_factor == 1
    assert get_pack("gofa5").j23_factor is None


def test_a_bad_j23_factor_is_refused_naming_the_field(tmp_path):
    from tscli.errors import PackError
    from tscli.robots.pack import load_pack

    folder = tmp_path / "crx10ia"
    shutil.copytree(ROOT / "robot_packs" / "crx10ia", folder)
    toml = folder / "robot.toml"
    toml.write_text(toml.read_text().replace("j23_factor = 1", "j23_factor = 2"))
    with pytest.raises(PackError, match=r"robot.toml: field 'robot.j23_factor': expected -1, 0 or 1"):
        load_pack(folder)


def test_readers_take_the_documented_hand_written_forms():
    ls = """/PROG  TEST
/ATTR
OWNER = MNEDITOR;
/MN
   1:  UTOOL_NUM=1 ;
   2:J P[1] 100% FINE ;
   3:L P[2:"seam"] 500mm/sec CNT50 ;
   4:  WAIT   1.50(sec) ;
/POS
P[1]{
   GP1:
\tUF : 0, UT : 1,
\tJ1=   0.000 deg,\tJ2=  -10.500 deg,\tJ3=  20.000 deg,
\tJ4=   0.000 deg,\tJ5=  -90.000 deg,\tJ6=   5.000 deg
};
P[2:"seam"]{
   GP1:
\tUF : 0, UT : 1,
\tJ1=   1.000 deg,\tJ2=  -11.000 deg,\tJ3=  21.000 deg,
\tJ4=   0.000 deg,\tJ5=  -89.000 deg,\tJ6=   6.000 deg
};
/END
"""
    p = read_fanuc(ls)
    assert p.name == "TEST" and [m.kind for m in p.moves] == ["J", "L"] and p.waits_s == [1.5]
    assert p.moves[1].speed == "500mm/sec" and p.moves[1].zone == "CNT50" and p.moves[0].joints[1] == -10.5
    mod = """MODULE M
  ! a comment
  CONST jointtarget home := [[0,0,0,0,90,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
  PROC main()
    MoveAbsJ home\\NoEOffs, v1000, fine, tool0;
    MoveAbsJ [[10,20,30,0,40,0],[9E9,9E9,9E9,9E9,9E9,9E9]]\\NoEOffs, v500, z10, tool0;
    MoveL [[400,0,300],[0,1,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z5, tool0\\WObj:=wobj0;
    WaitTime 0.5;
  ENDPROC
ENDMODULE
"""
    r = read_rapid(mod)
    assert r.name == "M" and [m.kind for m in r.moves] == ["MoveAbsJ", "MoveAbsJ", "MoveL"]
    assert r.moves[0].joints == [0, 0, 0, 0, 90, 0] and r.moves[1].zone == "z10" and r.moves[2].pose[:3] == [400, 0, 300]
    assert r.waits_s == [0.5]
    ur = """def prog():
  movej([0, -1.57, 1.57, -1.57, -1.57, 0], 1.4, 1.05, 0, 0.01)
  movel(p[0.4, 0.1, 0.3, 0, 3.14, 0], a=1.2, v=0.25)
  sleep(0.2)
end
"""
    u = read_urscript(ur)
    assert u.name == "prog" and u.moves[0].args["r"] == "0.01" and u.moves[0].joints[1] == -1.57
    assert u.moves[1].joints is None and u.moves[1].pose[0] == 0.4 and u.waits_s == [0.2]
    for reader, text in ((read_fanuc, ls.replace("/END\n", "")), (read_rapid, mod.replace("ENDMODULE", ""))):
        with pytest.raises(ValueError):
            reader(text)


THREE_FREE = """name = "three"
[[robots]]
id = "gofa5"
[[targets]]
name = "a"
position_m = [0.55, 0.25, 0.45]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
[[targets]]
name = "b"
position_m = [0.55, -0.25, 0.45]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
[[targets]]
name = "c"
position_m = [0.40, -0.25, 0.35]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
"""


def test_a_target_is_an_exact_stop_unless_the_simulation_blended_it(tmp_path):
    """The program's zone at a target follows the simulation's verdict (a segment's `zone.applied`):
    an exact stop as simulated, or a point on the checked blend that blends like a via point."""
    from tscli.programs.build import build_program
    from tscli.simulate.runner import simulate

    process, setups = cell_setups(tmp_path / "three.toml", THREE_FREE)
    robot = simulate(process, setups, ["joint_path"]).robots["gofa5"]
    run = robot.controllers["joint_path"]
    assert run.summary["completed"]

    def target_zones(tolerance_m: float) -> dict[str, float]:
        program, check = build_program(robot.setup, run, process, "joint_path", tolerance_m)
        assert check["collision_free"] and check["max_deviation_mm"] <= tolerance_m * 1000
        return {program.points[m.point].target: m.zone_m for m in program.moves if program.points[m.point].target}

    assert target_zones(0.001) == {"a": 0.0, "b": 0.0, "c": 0.0}
    run.summary["segments"][1]["zone"] = {"zone_m": 0.05, "applied": True}
    assert target_zones(0.002) == {"a": 0.0, "b": 0.002, "c": 0.0}
    run.summary["segments"][2]["zone"] = {"zone_m": 0.05, "applied": True}  # the last target stops all the same
    assert target_zones(0.002)["c"] == 0.0
