"""`taskspace robots [--json]` and `taskspace robots show ID [--json]`, run as real processes."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import pytest

import robot_packs
from tscli.robots.pack import PACK_FILE
from tscli.robots.registry import PATH_ENV

BUILTINS = ("lrmate200id4s", "crx10ia", "gofa5")
UR_IDS = ("ur5e", "ur10e")
FIELDS = ("id", "dof", "urdf", "base_link", "flange_link", "tool_link", "joint_names", "lower", "upper", "source")
CONSOLE_SCRIPT = Path(sys.executable).with_name("taskspace")


def plugin_installed() -> bool:
    try:
        distribution("taskspace-ur")
    except PackageNotFoundError:
        return False
    return True


def run(tmp: Path, *args: str, script: bool = False) -> subprocess.CompletedProcess:
    """Run the CLI (`python -m tscli`, or the console script) with an empty user folder."""
    env = dict(os.environ, XDG_DATA_HOME=str(tmp / "xdg"), COLUMNS="200")
    env.pop(PATH_ENV, None)
    cmd = [str(CONSOLE_SCRIPT)] if script else [sys.executable, "-m", "tscli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def listing(tmp_path_factory) -> dict:
    assert CONSOLE_SCRIPT.is_file(), f"{CONSOLE_SCRIPT} missing: install the package (make venv)"
    out = run(tmp_path_factory.mktemp("cli"), "robots", "--json", script=True)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_json_lists_builtins_with_fields(listing):
    robots = {r["id"]: r for r in listing["robots"]}
    assert set(BUILTINS) <= set(robots)
    for robot in robots.values():
        assert set(FIELDS) <= set(robot), robot["id"]
        assert Path(robot["urdf"]).is_absolute() and Path(robot["urdf"]).is_file()
        assert robot["dof"] == len(robot["joint_names"]) == len(robot["lower"]) == len(robot["upper"])
        assert all(lo < hi for lo, hi in zip(robot["lower"], robot["upper"]))
        assert robot["source"]
    crx = robots["crx10ia"]
    assert (crx["base_link"], crx["flange_link"], crx["tool_link"]) == ("base_link", "flange", "tool0")
    assert crx["joint_names"] == ["J1", "J2", "J3", "J4", "J5", "J6"]
    assert crx["upper"][5] == pytest.approx(3.926990817)  # 225 deg, radians
    assert crx["source"].startswith("entry point builtin")
    assert listing["broken"] == []


@pytest.mark.skipif(not plugin_installed(), reason="taskspace-ur not installed (make test installs it)")
def test_json_lists_ur_robots_with_plugin(listing):
    robots = {r["id"]: r for r in listing["robots"]}
    for robot_id in UR_IDS:
        assert robots[robot_id]["source"].startswith("entry point ur")
        assert robots[robot_id]["tool_link"] == "tool0" and robots[robot_id]["dof"] == 6


def test_show_json(tmp_path):
    out = run(tmp_path, "robots", "show", "gofa5", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert set(FIELDS) <= set(doc) and doc["id"] == "gofa5"
    assert len(doc["home"]) == 6 and doc["model"] == "ABB GoFa CRB 15000-5/0.95"
    assert [c["link"] for c in doc["collision"]][:2] == ["base_link", "link_1"]
    assert all(Path(c["mesh"]).is_file() and c["capsules"] for c in doc["collision"])
    pairs = {tuple(p) for p in doc["allowed_pairs"]} | {tuple(p) for p in doc["checked_pairs"]}
    assert len(pairs) == len(doc["collision"]) * (len(doc["collision"]) - 1) // 2


def test_unknown_id_is_one_line_error(tmp_path):
    out = run(tmp_path, "robots", "show", "no_such_robot")
    assert out.returncode != 0 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown robot 'no_such_robot'" in lines[0] and "crx10ia" in lines[0]


def test_table_with_robot_path_and_broken_pack(tmp_path):
    template = {p.name: p for p in robot_packs.pack_folders()}["lrmate200id4s"]
    good, bad = tmp_path / "packs" / "mybot", tmp_path / "packs" / "broken"
    for folder, robot_id in ((good, "mybot"), (bad, "brokenbot")):
        shutil.copytree(template, folder)
        toml = folder / PACK_FILE
        toml.write_text(re.sub(r'^id = ".*"$', f'id = "{robot_id}"', toml.read_text(), count=1, flags=re.M))
    (bad / "robot.urdf").unlink()
    out = run(tmp_path, "robots", "--robot-path", str(tmp_path / "packs"))
    assert out.returncode == 0, out.stderr
    for robot_id in (*BUILTINS, "mybot"):
        assert robot_id in out.stdout
    assert "FANUC LR Mate 200iD/4S" in out.stdout and "550 mm" in out.stdout and "±0.01 mm" in out.stdout
    assert "broken pack" in out.stdout and "robot.urdf" in out.stdout


def copy_pack(template_id: str, folder: Path, robot_id: str) -> Path:
    template = {p.name: p for p in robot_packs.pack_folders()}[template_id]
    shutil.copytree(template, folder)
    toml = folder / PACK_FILE
    toml.write_text(re.sub(r'^id = ".*"$', f'id = "{robot_id}"', toml.read_text(), count=1, flags=re.M))
    return folder


def test_one_folder_given_three_ways_lists_its_pack_once(tmp_path):
    """TASKSPACE_ROBOT_PATH=P, --robot-path P and --robot-path ./P/: one folder, not a duplicate id."""
    copy_pack("gofa5", tmp_path / "packs" / "mybot", "mybot")
    env = dict(os.environ, XDG_DATA_HOME=str(tmp_path / "xdg"), COLUMNS="200", **{PATH_ENV: str(tmp_path / "packs")})
    out = subprocess.run([sys.executable, "-m", "tscli", "robots", "--json", "--robot-path", "packs",
                          "--robot-path", "./packs/"], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    ids = [r["id"] for r in json.loads(out.stdout)["robots"]]
    assert ids.count("mybot") == 1 and set(BUILTINS) <= set(ids)


def test_add_robot_into_a_searched_folder_that_holds_a_pack(tmp_path, capsys, monkeypatch):
    """Issue 15 row 15: `add-robot --out Q` with Q in TASKSPACE_ROBOT_PATH once Q holds a pack (as after a
    first add-robot), and `--out` the per-user pack folder once it holds one."""
    from conftest import run_main
    from tscli.robots.registry import discover, user_pack_dir

    urdf = {p.name: p for p in robot_packs.pack_folders()}["gofa5"] / "robot.urdf"
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv(PATH_ENV, str(tmp_path / "Q"))
    copy_pack("gofa5", tmp_path / "Q" / "arm_a", "arm_a")
    copy_pack("gofa5", user_pack_dir() / "arm_c", "arm_c")
    for robot_id, out in (("arm_b", tmp_path / "Q"), ("arm_d", user_pack_dir())):
        code, stdout, err = run_main(capsys, monkeypatch, "add-robot", urdf, "--id", robot_id, "--out", out,
                                     "--samples", "20")
        assert code == 0, err
        assert (out / robot_id / PACK_FILE).is_file()
    assert {"arm_a", "arm_b", "arm_c", "arm_d"} <= set(discover().packs)
