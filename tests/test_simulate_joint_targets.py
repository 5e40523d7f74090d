"""Targets by joints (`joints_deg`): read from the process file, posed by FK, the joint goal of
joint_path and the planner (`joint_goal_error_rad`), and refused in one line when they do not fit."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import run_main
from tscli.robots.registry import get_pack
from tscli.simulate.process import ProcessError, load_process

ROBOT = "crx10ia"
# A configuration whose TCP pose another IK branch reaches sooner from the home pose (asserted
# below), so only a controller aiming at these joints ends on them.
FLIPPED = [20.0, 10.0, -20.0, 150.0, 60.0, 120.0]


def write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "joints.toml"
    path.write_text('name = "joints"\n' + f'[[robots]]\nid = "{ROBOT}"\n\n' + body)
    return path


def joint_target(name: str, joints: list[float], extra: str = "") -> str:
    return f'[[targets]]\nname = "{name}"\njoints_deg = {joints}\ntolerance_m = 0.002\n{extra}\n'


def test_a_target_by_joints_is_read_without_a_pose(tmp_path):
    process = load_process(write(tmp_path, joint_target("flip", FLIPPED)))
    (target,) = process.targets
    assert target.joints_deg == tuple(FLIPPED) and target.position_m is None and target.quat_xyzw is None
    assert target.tolerance_m == 0.002


@pytest.mark.parametrize("body, key, says", [
    (joint_target("a", FLIPPED, "position_m = [0.5, 0.0, 0.3]"), "targets[0].position_m",
     "a target has joints_deg and a pose"),
    (joint_target("a", []), "targets[0].joints_deg", "must be a non-empty list of finite numbers"),
    ('[[targets]]\nname = "a"\njoints_deg = [0, "x"]\n', "targets[0].joints_deg", "must be a non-empty list of finite numbers"),
    ('[[targets]]\nname = "a"\n', "targets[0].position_m", "is missing"),
])
def test_bad_joint_targets_are_refused_naming_the_key(tmp_path, body, key, says):
    with pytest.raises(ProcessError) as info:
        load_process(write(tmp_path, body))
    assert any(f"{key}: {says}" in line for line in info.value.problems), info.value.problems


def test_the_target_pose_is_the_fk_of_its_joints_and_joint_path_and_planner_end_on_them(tmp_path, capsys,
                                                                                        monkeypatch):
    from tscli.ik.global_ik import GlobalIK
    from tscli.kinematics.kinematics import Kinematics
    from tscli.kinematics.rotations_np import quat_to_matrix
    from tscli.simulate.targets import motion_time

    cell = write(tmp_path, joint_target("flip", FLIPPED) + '[tool]\ntcp_position_m = [0.0, 0.0, 0.1]\n')
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "joint_path,planner",
                            "-o", tmp_path / "out", "--json", tmp_path / "sim.json", "--no-report")
    assert code == 0, err
    doc = json.loads((tmp_path / "sim.json").read_text())
    pack = get_pack(ROBOT)
    kin = Kinematics.from_pack(pack, dtype=torch.float64)
    flipped = torch.tensor([[math.radians(v) for v in FLIPPED]], dtype=torch.float64)
    tcp = np.eye(4)
    tcp[2, 3] = 0.1
    expected = kin.fk(flipped)[0].numpy() @ tcp
    # another branch of the same pose is quicker to reach from home (what a pose target would take)
    kin32 = Kinematics.from_pack(pack, dtype=torch.float32)
    ik = GlobalIK(kin32).solve(kin32.fk(flipped.float()).repeat(64, 1, 1), generator=torch.Generator().manual_seed(0))
    home = torch.tensor(pack.home, dtype=torch.float32)
    others = ik.joints[ik.converged]
    assert float(motion_time(home, others, kin32.velocity).min()) < float(
        motion_time(home, flipped.float(), kin32.velocity)[0]) - 0.1
    for name in ("joint_path", "planner"):
        c = doc["robots"][ROBOT]["controllers"][name]
        (segment,) = c["segments"]
        assert segment["reached"], (name, segment)
        assert segment["joint_goal_error_rad"] < 1e-5, (name, segment)
        rows = np.loadtxt(tmp_path / "out" / f"{ROBOT}-{name}.csv", delimiter=",", skiprows=1,
                          usecols=range(2, 2 + 7 + pack.dof))
        np.testing.assert_allclose(rows[-1, :pack.dof], flipped[0].numpy(), atol=1e-5)
        end = np.eye(4)
        end[:3, :3], end[:3, 3] = quat_to_matrix(rows[-1, pack.dof + 3:]), rows[-1, pack.dof:pack.dof + 3]
        np.testing.assert_allclose(end, expected, atol=1e-4)


def test_a_pose_target_has_no_joint_goal_error(tmp_path, capsys, monkeypatch):
    body = '[[targets]]\nname = "p"\nposition_m = [0.6, 0.0, 0.4]\nquat_xyzw = [1.0, 0.0, 0.0, 0.0]\n'
    code, _, err = run_main(capsys, monkeypatch, "simulate", write(tmp_path, body), "--controller", "joint_path",
                            "-o", tmp_path / "out", "--json", tmp_path / "sim.json", "--no-report")
    assert code == 0, err
    (segment,) = json.loads((tmp_path / "sim.json").read_text())["robots"][ROBOT]["controllers"]["joint_path"][
        "segments"]
    assert segment["reached"] and segment["joint_goal_error_rad"] is None


def test_joints_in_collision_are_joint_goal_blocked(tmp_path, capsys, monkeypatch):
    from tscli.kinematics.kinematics import Kinematics

    kin = Kinematics.from_pack(get_pack(ROBOT), dtype=torch.float64)
    at = kin.fk(torch.tensor([[math.radians(v) for v in FLIPPED]], dtype=torch.float64))[0, :3, 3].tolist()
    body = (f'[[cell.obstacles]]\nname = "block"\nshape = "box"\nsize_m = [0.1, 0.1, 0.1]\nposition_m = {at}\n\n'
            + joint_target("blocked", FLIPPED))
    code, _, err = run_main(capsys, monkeypatch, "simulate", write(tmp_path, body), "--controller",
                            "joint_path,planner", "-o", tmp_path / "out", "--json", tmp_path / "sim.json",
                            "--no-report")
    assert code == 0, err
    controllers = json.loads((tmp_path / "sim.json").read_text())["robots"][ROBOT]["controllers"]
    for c in controllers.values():
        (segment,) = c["segments"]
        assert segment["reason"] == "joint_goal_blocked" and segment["steps"] == 0


@pytest.mark.parametrize("joints, says", [
    ([0.0, 0.0, 0.0], "targets[0].joints_deg (a) has 3 values, robot crx10ia has 6 joints"),
    ([0.0, 0.0, 0.0, 0.0, 0.0, 300.0], "targets[0].joints_deg (a): joint J6 = 300.00° is outside"),
])
def test_joints_that_do_not_fit_the_robot_are_one_line_exit_2(tmp_path, capsys, monkeypatch, joints, says):
    code, _, err = run_main(capsys, monkeypatch, "simulate", write(tmp_path, joint_target("a", joints)),
                            "-o", tmp_path / "out", "--no-report", "--controller", "joint_path")
    assert code == 2
    assert says in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()
