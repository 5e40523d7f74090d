"""Acceleration and jerk limits: in every shipped pack with its source, refused when broken,
read from MoveIt's joint_limits.yaml by `add-robot --joint-limits`, listed by `robots show --json`."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import pytest

from conftest import run_main
from test_add_robot import isolated_home  # noqa: F401 (its HOME and robot-path isolation)
from test_packs import ALL_FOLDERS
from tscli.errors import PackError
from tscli.importer.joint_limits import read_joint_limits
from tscli.robots.pack import PACK_FILE, load_pack

NAMES = ("j1", "j2")


@pytest.mark.parametrize("robot_id", list(ALL_FOLDERS))
def test_every_shipped_pack_has_acceleration_limits_and_names_their_source(robot_id):
    pack = load_pack(ALL_FOLDERS[robot_id])
    assert pack.acceleration is not None and len(pack.acceleration) == pack.dof
    assert all(a > 0 for a in pack.acceleration)
    source = pack.limits_source
    assert source.startswith("estimate: ") or "joint_limits.yaml" in source, source
    if source.startswith("estimate: "):  # the rule is stated and holds: a = v / ramp
        ramp = float(re.search(r"velocity / ([0-9.]+) s", source).group(1))
        for a, v in zip(pack.acceleration, pack.velocity):
            assert a == pytest.approx(v / ramp, rel=1e-8)


@pytest.fixture
def pack_copy(tmp_path) -> Path:
    folder = tmp_path / "lrmate200id4s"
    shutil.copytree(ALL_FOLDERS["lrmate200id4s"], folder)
    return folder


def _replace(folder: Path, pattern: str, replacement: str) -> None:
    path = folder / PACK_FILE
    text, n = re.subn(pattern, replacement, path.read_text(), count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    path.write_text(text)


@pytest.mark.parametrize("pattern, replacement, field, problem", [
    (r"^acceleration_rad_s2 = \[32.114058237", "acceleration_rad_s2 = [-1.0", "joints.acceleration_rad_s2", "> 0"),
    (r"^acceleration_rad_s2 = \[32.114058237", "acceleration_rad_s2 = [0.0", "joints.acceleration_rad_s2", "> 0"),
    (r"^acceleration_rad_s2 = \[32.114058237, ", "acceleration_rad_s2 = [", "joints.acceleration_rad_s2",
     "expected 6 numbers"),
    (r"^limits_source = .*$", "", "joints.limits_source", "missing"),
    (r"^acceleration_rad_s2 = .*$", "jerk_rad_s3 = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]", "joints.jerk_rad_s3",
     "need acceleration"),
    (r"^limits_source = .*$", "jerk_rad_s3 = [1.0, 1.0, 0.0, 1.0, 1.0, 1.0]\nlimits_source = \"x\"",
     "joints.jerk_rad_s3", "> 0"),
])
def test_broken_limits_are_refused_in_one_line(pack_copy, pattern, replacement, field, problem):
    _replace(pack_copy, pattern, replacement)
    with pytest.raises(PackError) as info:
        load_pack(pack_copy)
    message = str(info.value)
    assert "\n" not in message and f"field '{field}'" in message and problem in message, message


def test_a_pack_without_acceleration_limits_still_loads(pack_copy):
    _replace(pack_copy, r"^acceleration_rad_s2 = .*\n", "")
    _replace(pack_copy, r"^limits_source = .*\n", "")
    pack = load_pack(pack_copy)
    assert pack.acceleration is None and pack.jerk is None and pack.limits_source == ""


# ---------------------------------------------------------------- joint_limits.yaml


def _yaml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "joint_limits.yaml"
    path.write_text(text)
    return path


GOOD = """\
default_velocity_scaling_factor: 0.1
joint_limits:
  j1:
    has_velocity_limits: true
    max_velocity: !degrees 90.0
    has_acceleration_limits: true
    max_acceleration: 5.0
    has_jerk_limits: true
    max_jerk: 50
  j2:
    has_acceleration_limits: true
    max_acceleration: 2.5
    has_jerk_limits: true
    max_jerk: 40.0
  gripper_joint:
    has_acceleration_limits: false
    max_acceleration: 0
"""


def test_reads_moveit_joint_limits(tmp_path):
    limits = read_joint_limits(_yaml(tmp_path, GOOD), NAMES)
    assert limits.acceleration == (5.0, 2.5) and limits.jerk == (50.0, 40.0)
    assert limits.velocity == (pytest.approx(math.pi / 2), None)
    assert "joint_limits.yaml" in limits.source


def test_jerk_is_optional(tmp_path):
    text = GOOD.replace("has_jerk_limits: true", "has_jerk_limits: false")
    assert read_joint_limits(_yaml(tmp_path, text), NAMES).jerk is None


BAD_YAML = {
    "missing file": (None, "file not found"),
    "not yaml": ("joint_limits: [a, b\n", "not valid YAML"),
    "no mapping": ("limits: {}\n", "no 'joint_limits' mapping"),
    "joint missing": (GOOD.replace("  j2:", "  j3:"), "joint_limits.j2: missing"),
    "no acceleration": (GOOD.replace("has_acceleration_limits: true\n    max_acceleration: 2.5",
                                     "has_acceleration_limits: false"), "joint_limits.j2: no acceleration limit"),
    "flag without value": (GOOD.replace("    max_acceleration: 2.5\n", ""), "j2.max_acceleration: missing while"),
    "negative": (GOOD.replace("max_acceleration: 2.5", "max_acceleration: -2.5"), "j2.max_acceleration: must be"),
    "zero": (GOOD.replace("max_acceleration: 5.0", "max_acceleration: 0"), "j1.max_acceleration: must be"),
    "text": (GOOD.replace("max_jerk: 50", "max_jerk: fast"), "j1.max_jerk: must be"),
    "partial jerk": (GOOD.replace("has_jerk_limits: true\n    max_jerk: 40.0", "has_jerk_limits: false"),
                     "j2: no jerk limit while other joints have one"),
    "flag not bool": (GOOD.replace("has_velocity_limits: true", "has_velocity_limits: 3"), "expected true or false"),
}


@pytest.mark.parametrize("case", list(BAD_YAML))
def test_bad_joint_limits_files_fail_in_one_line(case, tmp_path):
    text, needle = BAD_YAML[case]
    path = tmp_path / "absent.yaml" if text is None else _yaml(tmp_path, text)
    with pytest.raises(PackError) as info:
        read_joint_limits(path, NAMES)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and needle in message, message


# ---------------------------------------------------------------- add-robot --joint-limits, robots show


def arm_limits_yaml(tmp_path: Path, acceleration: str = "4.0") -> Path:
    lines = ["joint_limits:"]
    for i in range(1, 7):
        lines += [f"  joint{i}:", "    has_velocity_limits: true", f"    max_velocity: {1.0 + i / 10}",
                  "    has_acceleration_limits: true", f"    max_acceleration: {acceleration if i == 1 else 3.0}"]
    return _yaml(tmp_path, "\n".join(lines) + "\n")


def test_add_robot_reads_joint_limits_and_robots_show_lists_them(isolated_home, tmp_path, capsys, monkeypatch):
    from test_add_robot import ARM6, write_arm

    urdf = write_arm(tmp_path / "src", ARM6)
    limits = arm_limits_yaml(tmp_path)
    out_dir = tmp_path / "packs"
    code, out, err = run_main(capsys, monkeypatch, "add-robot", urdf, "--samples", "300", "--check-samples", "0",
                              "--out", out_dir, "--id", "arm6", "--joint-limits", limits)
    assert code == 0, err
    assert "acceleration (no jerk) limits: MoveIt joint_limits.yaml" in " ".join(out.split())
    pack = load_pack(out_dir / "arm6")
    assert pack.acceleration == (4.0, 3.0, 3.0, 3.0, 3.0, 3.0) and pack.jerk is None
    assert pack.velocity == pytest.approx([1.1, 1.2, 1.3, 1.4, 1.5, 1.6])  # the file's, not the URDF's 3.1
    from tscli.kinematics.urdf import parse_urdf
    assert parse_urdf(pack.urdf).joints["joint1"].velocity == pytest.approx(1.1)
    code, out, err = run_main(capsys, monkeypatch, "robots", "show", "arm6", "--json", "--robot-path", out_dir)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["velocity"] == pytest.approx([1.1, 1.2, 1.3, 1.4, 1.5, 1.6])
    assert doc["acceleration"] == [4.0, 3.0, 3.0, 3.0, 3.0, 3.0] and doc["jerk"] is None
    assert "joint_limits.yaml" in doc["limits_source"]


def test_add_robot_with_a_bad_joint_limits_file_writes_nothing(isolated_home, tmp_path, capsys, monkeypatch):
    from test_add_robot import ARM6, write_arm

    urdf = write_arm(tmp_path / "src", ARM6)
    limits = arm_limits_yaml(tmp_path, acceleration="-4.0")
    out_dir = tmp_path / "packs"
    code, _, err = run_main(capsys, monkeypatch, "add-robot", urdf, "--samples", "300", "--out", out_dir,
                            "--id", "arm6", "--joint-limits", limits)
    assert code == 2 and "\n" not in err.strip() and "joint_limits.joint1.max_acceleration: must be" in err, err
    assert not out_dir.exists() or not any(out_dir.iterdir())


def test_robots_show_prints_the_acceleration_column(capsys, monkeypatch):
    code, out, err = run_main(capsys, monkeypatch, "robots", "show", "gofa5")
    assert code == 0, err
    assert "acceleration" in out and "estimate:" in out
    code, out, _ = run_main(capsys, monkeypatch, "robots", "show", "gofa5", "--json")
    doc = json.loads(out)
    assert len(doc["velocity"]) == len(doc["acceleration"]) == 6
