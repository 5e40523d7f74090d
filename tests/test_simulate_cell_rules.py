"""A cell's rules are its own: the training recipe's workspace box does not refuse a robot's steps
in a cell (the box stays in the base frame for the observations), and the cell env samples no
start pool (the starts are the cell's)."""

from __future__ import annotations

import json

import pytest
import torch

from conftest import run_main
from tscli.policy.recipe import eval_recipe
from tscli.robots.registry import get_pack
from tscli.simulate.setup import robot_runtime

ROBOT = "crx10ia"
PEDESTAL_M = 1.5
"""The base this far above the cell's floor: the recipe's box, measured from the cell's floor,
would end below the robot's home tool pose."""


def test_a_cell_runtime_has_the_cells_floor_no_workspace_check_and_the_training_box():
    recipe = eval_recipe(None)
    pack = get_pack(ROBOT)
    trained = robot_runtime(pack, recipe.env, 0.0)
    raised = robot_runtime(pack, recipe.env, -PEDESTAL_M)
    assert raised.collision.config.floor_z == -PEDESTAL_M
    assert raised.collision.config.workspace_lo is None and raised.scene_collision.config.workspace_hi is None
    torch.testing.assert_close(raised.workspace_lo, trained.workspace_lo)
    torch.testing.assert_close(raised.workspace_hi, trained.workspace_hi)
    assert float(trained.workspace_lo[2]) == pytest.approx(recipe.env.workspace.z_min_m)
    # a pose far outside the box is no violation in a cell
    q = torch.tensor([pack.home], dtype=torch.float32)
    report, tool = raised.check(q, None)
    assert float(tool[0, 2, 3]) > -PEDESTAL_M + recipe.env.workspace.z_max * raised.reach - 1.0
    far = torch.zeros(1, 6)
    far[0, 1] = -1.2  # leaning forward
    report, tool = raised.check(far, None)
    assert not bool(report.workspace_violation.any())


def test_the_policy_moves_a_robot_on_a_pedestal(tmp_path, capsys, monkeypatch):
    """The robot stands PEDESTAL_M above the cell's floor; with the recipe's box measured from that
    floor every step from the home pose left it and was refused (the policy never moved)."""
    cell = tmp_path / "pedestal.toml"
    cell.write_text(f"""name = "pedestal"
[[robots]]
id = "{ROBOT}"
base_position_m = [0.0, 0.0, {PEDESTAL_M}]
start_joints_deg = [0, 0, 0, 0, -90, 0]
[[targets]]
name = "near"
joints_deg = [25, 10, -10, 0, -80, 0]
tolerance_m = 0.01
tolerance_deg = 5.0
""")
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "policy", "-o", tmp_path / "out",
                            "--json", tmp_path / "sim.json", "--no-report")
    assert code == 0, err
    policy = json.loads((tmp_path / "sim.json").read_text())["robots"][ROBOT]["controllers"]["policy"]
    assert policy["path_length_m"] > 0.1, policy
    assert policy["completed"], policy["segments"]


def test_the_cell_env_samples_no_start_pool(monkeypatch):
    """A robot whose fast model flags every random configuration could not fill a start pool; a
    cell env needs none."""
    from tscli.env import reach_env
    from tscli.simulate.cell_env import CellEnv
    from tscli.simulate.process import Process, Target
    from tscli.simulate.setup import build_setups
    from tscli.simulate.model import RobotPlacement

    def refuse(*args, **kwargs):
        raise AssertionError("build_pool called")

    monkeypatch.setattr(reach_env, "build_pool", refuse)
    recipe = eval_recipe(None)
    process = Process("p", "p.toml", 0.0, (), (), (Target("t", (0.5, 0.0, 0.4), (1.0, 0.0, 0.0, 0.0)),), None)
    placements = [RobotPlacement(ROBOT, start_joints_deg=(10, 0, 0, 0, -90, 0)), RobotPlacement(ROBOT)]
    setups = build_setups(process, [get_pack(ROBOT)] * 2, placements, recipe.env)
    env = CellEnv(recipe.env, setups)
    for i, s in enumerate(setups):
        torch.testing.assert_close(env.q[i, :6], s.start_q)
        torch.testing.assert_close(env.tool[i], s.robot.kinematics.fk(s.start_q[None])[0])
