"""`taskspace simulate`: each segment reason on a cell built to cause it, the CSV replayed with
independent FK (pytorch-kinematics on the pack URDF) and FCL on the pack meshes, the output
folder's safety, and bad process files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import fcl
import numpy as np
import pytest
import pytorch_kinematics as pk
import torch

from conftest import broken_packs, run_main
from tscli.collision.fcl_reference import FclReference
from tscli.collision.obstacles import Box, Obstacles
from tscli.robots.registry import get_pack
from tscli.simulate.trajectory import read_trajectory_csv

ROBOT = "crx10ia"
DOWN = "[1.0, 0.0, 0.0, 0.0]"


def write_cell(tmp_path: Path, body: str, name: str = "cell") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\n' + body)
    return path


def box(name: str, size: list[float], position: list[float]) -> str:
    """A [[cell.obstacles]] box table."""
    return f'[[cell.obstacles]]\nname = "{name}"\nshape = "box"\nsize_m = {size}\nposition_m = {position}\n\n'


def target(name: str, position: list[float], motion: str = "free") -> str:
    """A [[targets]] table, the tool pointing down."""
    return f'[[targets]]\nname = "{name}"\nposition_m = {position}\nquat_xyzw = {DOWN}\nmotion = "{motion}"\n\n'


ONE_ROBOT = f'[[robots]]\nid = "{ROBOT}"\n\n'


def simulate_json(tmp_path: Path, capsys, monkeypatch, body: str, *args: str) -> dict:
    """`simulate` of a cell with the given body (exit 0 asserted): the --json document."""
    cell = write_cell(tmp_path, body)
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", tmp_path / "out", "--json",
                            tmp_path / "sim.json", "--no-report", *args)
    assert code == 0, err
    return json.loads((tmp_path / "sim.json").read_text())


# A post between two targets on either side of it: the joint line from one to the other runs
# through the post; a free motion must go round it.
POST_CELL = f"""
[[robots]]
id = "{ROBOT}"
base_position_m = [0.10, -0.05, 0.0]
base_quat_xyzw = [0.0, 0.0, 0.25881905, 0.96592583]   # 30° about z

[[cell.obstacles]]
name = "post"
shape = "box"
size_m = [0.10, 0.10, 0.50]
position_m = [0.70, 0.05, 0.25]

[[targets]]
name = "left"
position_m = [0.70, 0.40, 0.35]
quat_xyzw = {DOWN}

[[targets]]
name = "right"
position_m = [0.70, -0.30, 0.35]
quat_xyzw = {DOWN}
dwell_s = 0.5

[[targets]]
name = "down"
position_m = [0.70, -0.30, 0.25]
quat_xyzw = {DOWN}
motion = "linear"

[tool]
tcp_position_m = [0.0, 0.0, 0.04]
"""


@pytest.fixture(scope="module")
def post_run(tmp_path_factory):
    """`simulate` of the post cell with joint_path and planner: (cell path, OUT, results)."""
    tmp = tmp_path_factory.mktemp("post")
    cell = write_cell(tmp, POST_CELL, "post")
    out = tmp / "out"
    mp = pytest.MonkeyPatch()
    try:
        code, stdout, stderr = run_main(_Capture(), mp, "simulate", cell, "--controller", "joint_path,planner",
                                        "-o", out, "--no-report")
    finally:
        mp.undo()
    assert code == 0, stderr
    return cell, out, json.loads((out / "results.json").read_text())


class _Capture:
    """A stand-in for pytest's capsys in a module-scoped fixture (output is not inspected)."""

    def readouterr(self):
        class Out:
            out = err = ""
        return Out()


def test_joint_path_through_the_post_collides_and_the_planner_goes_round(post_run):
    _, _, doc = post_run
    controllers = doc["robots"][ROBOT]["controllers"]
    jp = {s["target"]: s for s in controllers["joint_path"]["segments"]}
    assert jp["right"]["reason"] == "collision" and not jp["right"]["reached"]
    assert jp["right"]["min_clearance_m"] < 0
    planner = controllers["planner"]
    assert planner["completed"] and planner["collisions"] == 0
    assert all(s["reached"] and s["reason"] is None for s in planner["segments"])
    assert planner["min_clearance_m"] > 0
    down = planner["segments"][2]
    assert down["fraction"] == 1.0 and down["max_line_deviation_m"] < 0.005
    # cycle time: the motion of each segment plus the dwell of the reached "right"
    assert planner["cycle_time_s"] == pytest.approx(sum(s["time_s"] for s in planner["segments"]))
    assert planner["segments"][1]["time_s"] > 0.5


def _pk_chain(pack):
    return pk.build_serial_chain_from_urdf(pack.urdf.read_text(), pack.tool_link, pack.base_link).to(
        dtype=torch.float64)


def _base_pose():
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    pose[:3, 3] = [0.10, -0.05, 0.0]
    return pose


@pytest.mark.parametrize("controller", ["joint_path", "planner"])
def test_csv_tcp_poses_match_independent_fk(post_run, controller):
    _, out, doc = post_run
    names, times, targets, q, tcp = read_trajectory_csv(out / doc["robots"][ROBOT]["controllers"][controller]
                                                        ["trajectory_csv"])
    pack = get_pack(ROBOT)
    assert tuple(names) == pack.joint_names
    assert targets[0] == "start" and np.all(np.diff(times) >= 0)
    tool = _pk_chain(pack).forward_kinematics(torch.as_tensor(q)).get_matrix().numpy()
    offset = np.eye(4)
    offset[2, 3] = 0.04
    world = _base_pose()[None] @ tool @ offset
    np.testing.assert_allclose(tcp[:, :3], world[:, :3, 3], atol=2e-5)
    quat = tcp[:, 3:]
    r = np.stack([1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2), 2 * (quat[:, 0] * quat[:, 1] + quat[:, 2] * quat[:, 3]),
                  2 * (quat[:, 0] * quat[:, 2] - quat[:, 1] * quat[:, 3])], axis=1)  # first column of R
    np.testing.assert_allclose(r, world[:, :3, 0], atol=1e-4)
    # the rows of reached targets end within their tolerance of the targets written in the cell
    ends = {t: i for i, t in enumerate(targets)}
    for seg in doc["robots"][ROBOT]["controllers"][controller]["segments"]:
        if seg["reached"]:
            want = {"left": [0.70, 0.40, 0.35], "right": [0.70, -0.30, 0.35], "down": [0.70, -0.30, 0.25]}
            assert np.linalg.norm(tcp[ends[seg["target"]], :3] - want[seg["target"]]) <= 0.005


def _fcl_collisions(pack, q: np.ndarray) -> np.ndarray:
    """(R,) FCL on the pack's meshes (links, the env's tool capsule) against the post, link poses
    from pytorch-kinematics."""
    from tscli.collision.model import CollisionModel
    from tscli.collision.tool import ToolGeometry
    from tscli.kinematics.kinematics import Kinematics

    model = CollisionModel.from_pack(pack, Kinematics.from_pack(pack).link_names, tool=ToolGeometry.default(0.05, 0.025))
    reference = FclReference(pack, model)
    chain = pk.build_chain_from_urdf(pack.urdf.read_text()).to(dtype=torch.float64)
    frames = chain.forward_kinematics(torch.as_tensor(q))
    base = frames[pack.base_link].get_matrix().numpy()
    poses = np.stack([np.linalg.inv(base) @ frames[name].get_matrix().numpy() for name in model.link_names], 1)
    inv = np.linalg.inv(_base_pose())
    centre = inv @ np.array([0.70, 0.05, 0.25, 1.0])
    yaw = -math.radians(30)
    post = Obstacles.from_specs([[Box(tuple(centre[:3]), (0.05, 0.05, 0.25), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))]])
    result = reference.check(poses, post)
    return result.obstacle_collision | result.tool_collision | result.self_collision


def test_csv_replayed_on_meshes_with_fcl(post_run):
    """Every row of the planner's path is collision-free on the meshes (the capsules enclose
    them: zero misses), and FCL also finds the post in the joint_path run that was flagged."""
    _, out, doc = post_run
    pack = get_pack(ROBOT)
    controllers = doc["robots"][ROBOT]["controllers"]
    _, _, _, q, _ = read_trajectory_csv(out / controllers["planner"]["trajectory_csv"])
    assert not _fcl_collisions(pack, q).any()
    _, _, targets, q, _ = read_trajectory_csv(out / controllers["joint_path"]["trajectory_csv"])
    rows = [i for i, t in enumerate(targets) if t == "right"]
    # the CSV holds control steps; check the joint line between them densely as well
    dense = np.concatenate([np.linspace(q[i - 1], q[i], 8) for i in rows])
    assert _fcl_collisions(pack, dense).any()


def test_unreachable_and_no_collision_free_ik(tmp_path, capsys, monkeypatch):
    body = (ONE_ROBOT + box("block", [0.30, 0.30, 0.30], [0.60, 0.0, 0.30]) + target("far_away", [3.0, 0.0, 0.4])
            + target("inside_the_block", [0.60, 0.0, 0.30]) + target("fine", [0.40, 0.35, 0.40]))
    doc = simulate_json(tmp_path, capsys, monkeypatch, body, "--controller", "joint_path,planner")
    for name in ("joint_path", "planner"):
        segments = doc["robots"][ROBOT]["controllers"][name]["segments"]
        assert [s["reason"] for s in segments[:2]] == ["unreachable", "no_collision_free_ik"]
        assert segments[0]["steps"] == segments[1]["steps"] == 0
    assert doc["robots"][ROBOT]["controllers"]["planner"]["segments"][2]["reached"]
    ik = {t["target"]: t for t in doc["robots"][ROBOT]["target_ik"]}
    assert ik["far_away"]["solutions"] == 0 and ik["fine"]["solutions"] > 0


def test_linear_path_blocked(tmp_path, capsys, monkeypatch):
    """A seam through a bar: the Cartesian path stops at the bar (0 < fraction < 1)."""
    body = (ONE_ROBOT + box("bar", [0.30, 0.04, 0.04], [0.55, 0.0, 0.30]) + target("seam_start", [0.55, 0.20, 0.30])
            + target("seam_end", [0.55, -0.15, 0.30], "linear"))
    doc = simulate_json(tmp_path, capsys, monkeypatch, body, "--controller", "joint_path,planner")
    for name in ("joint_path", "planner"):
        segments = doc["robots"][ROBOT]["controllers"][name]["segments"]
        assert segments[0]["reached"]
        assert segments[1]["reason"] == "linear_path_blocked" and 0.2 < segments[1]["fraction"] < 0.8
        assert segments[1]["min_clearance_m"] >= 0  # it stopped before the bar


def test_a_segment_that_ends_outside_the_tolerance_is_a_timeout(post_run):
    """The checker's rule: rows that stop short of the target, with no controller failure, are a
    timeout; the same rows extended onto the target's IK solution are reached."""
    from tscli.simulate.controllers import SegmentRun
    from tscli.simulate.process import load_process
    from tscli.simulate.runner import evaluate_runs
    from tscli.simulate.setup import build_setups, placements
    from tscli.simulate.targets import target_solutions
    from tscli.simulate.trajectory import sample_line
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy

    cell, _, _ = post_run
    process = load_process(cell)
    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR).policy.recipe_path)
    chosen = placements(process, None, [ROBOT])
    setup = build_setups(process, [get_pack(ROBOT)], chosen, recipe.env)[0]
    setup.targets = setup.targets[:1]
    goal = target_solutions(setup, torch.Generator().manual_seed(0))[0].joints[0]
    rows = sample_line(setup.start_q, goal, setup.velocity, setup.control_period_s)
    short = evaluate_runs(setup, [SegmentRun(0, rows[: len(rows) // 2])], 0.0, "joint_path").summary
    assert short["segments"][0]["reason"] == "timeout" and short["segments"][0]["position_error_m"] > 0.05
    full = evaluate_runs(setup, [SegmentRun(0, rows)], 0.0, "joint_path").summary
    assert full["segments"][0]["reached"] and full["segments"][0]["reason"] is None


def test_policy_controller_reaches_targets_and_reports_its_share(tmp_path, capsys, monkeypatch):
    body = ONE_ROBOT + target("a", [0.55, 0.25, 0.45]) + target("b", [0.55, -0.25, 0.45])
    doc = simulate_json(tmp_path, capsys, monkeypatch, body, "--controller", "policy")
    policy = doc["robots"][ROBOT]["controllers"]["policy"]
    assert policy["completed"] and policy["collisions"] == 0
    assert 0.0 <= policy["policy_share"] <= 1.0
    assert all(s["position_error_m"] <= 0.005 and s["angle_error_deg"] <= 2.0 for s in policy["segments"])
    _, times, targets, q, _ = read_trajectory_csv(tmp_path / "out" / policy["trajectory_csv"])
    # the CSV holds the retimed trajectory: each segment's rows (no dwells here) after the start
    assert len(targets) == sum(s["rows"] for s in policy["segments"]) + 1
    assert times[-1] == pytest.approx(policy["cycle_time_s"], abs=1e-6)


def test_an_existing_output_folder_is_kept_without_force(tmp_path, capsys, monkeypatch):
    cell = write_cell(tmp_path, POST_CELL, "post")
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", out)
    assert code != 0
    assert "--force" in (stdout + err) and "Traceback" not in (stdout + err)
    assert (out / "mine.txt").read_text() == "keep me" and len(list(out.iterdir())) == 1


@pytest.mark.parametrize("body, expect", [
    ('[[targets]]\nname = "a"\nposition_m = [0.5, 0.0]\nquat_xyzw = [0, 0, 0, 1]\n', "targets[0].position_m"),
    ('[[targets]]\nname = "a"\nposition_m = [0.5, 0.0, 0.3]\nquat_xyzw = [0, 0, 0, 1]\ntolerence_m = 0.01\n',
     "did you mean 'tolerance_m'"),
    ('[[targets]]\nname = "a"\nposition_m = [0.5, 0.0, 0.3]\nquat_xyzw = [0, 0, 0, 1]\nmotion = "fly"\n', "motion"),
])
def test_bad_process_files_are_refused_in_one_line_per_problem(tmp_path, capsys, monkeypatch, body, expect):
    cell = write_cell(tmp_path, body)
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", tmp_path / "out")
    text = stdout + err
    assert code != 0 and expect in text and str(cell) in text and "fix:" in text
    assert "Traceback" not in text and not (tmp_path / "out").exists()


def test_wrong_start_joints_and_unknown_controller(tmp_path, capsys, monkeypatch):
    cell = write_cell(tmp_path, POST_CELL.replace('base_quat_xyzw', 'start_joints_deg = [0, 0, 0]\nbase_quat_xyzw'))
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", tmp_path / "out")
    assert code != 0 and "start_joints_deg has 3 values" in stdout + err
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "rrt", "-o", tmp_path / "o2")
    assert code != 0 and "unknown controller 'rrt'" in stdout + err


def test_place_maps_base_positions_and_runs_the_best(tmp_path, capsys, monkeypatch):
    """A wall at x = 0.45 m: base positions behind it (x ≥ 0.6) cannot reach the targets in front,
    positions in front can; the map says so and the best placement is in front."""
    cell = write_cell(tmp_path, ONE_ROBOT + box("wall", [0.04, 2.0, 1.5], [0.45, 0.0, 0.75])
                      + target("a", [0.10, 0.30, 0.40]) + target("b", [0.10, -0.30, 0.40]))
    out = tmp_path / "out"
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "--controller", "joint_path", "--place",
                                 "-0.5,1.2,-0.2,0.2", "--grid", "3", "-o", out)
    assert code == 0, err
    place = json.loads((out / "results.json").read_text())["place"]
    scores = np.array(place["targets_with_free_ik"])
    xs = np.array(place["xs_m"])
    assert scores.shape == (3, 3) and xs.tolist() == pytest.approx([-0.5, 0.35, 1.2])
    assert (scores[:, 0] == 2).all() and (scores[:, 2] <= 0).all()  # in front: both; behind the wall: none
    assert place["best_base_position_m"][0] == pytest.approx(-0.5)
    assert (out / "figures" / "place.png").stat().st_size > 1000
    assert "best placement" in stdout
    from test_replay import node_names, recording  # the heat map lies on the replay's floor, a tile per position
    names = node_names(recording((out / "replay.html").read_text()))
    assert {f"/cell/placement_map/x{i}_y{j}" for i in range(3) for j in range(3)} <= names
    code, _, err = run_main(capsys, monkeypatch, "simulate", cell, "--place", "1,0,0,1", "-o", tmp_path / "o2")
    assert code != 0 and "X0 < X1" in err


# ---------------------------------------------------------------- issue 28: input refused before the work


@pytest.mark.parametrize("option, value, says", [
    ("--robot", "", "--robot '': no robot given; fix: --robot ID"),
    ("--robot", " , ", "--robot ' , ': no robot given"),
    ("--controller", "", "--controller '': no controller given; fix: one or more of policy, joint_path, planner"),
    ("--controller", ",", "--controller ',': no controller given"),
])
def test_an_option_that_names_no_robot_or_controller_is_refused(option, value, says, tmp_path, capsys, monkeypatch):
    cell = write_cell(tmp_path, POST_CELL, "post")
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, option, value, "-o", tmp_path / "out")
    assert code == 2 and says in err and "Traceback" not in stdout + err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_every_robot_says_which_broken_packs_it_skipped(tmp_path, capsys, monkeypatch):
    says = broken_packs(tmp_path / "packs")
    cell = write_cell(tmp_path, target("a", [0.5, 0.0, 0.4]))  # no [[robots]]: every robot of the registry
    for robot in ([], ["--robot", "all"]):
        code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, *robot, "--robot-path", tmp_path / "packs",
                                     "--checkpoint", tmp_path / "none.pt", "-o", tmp_path / "out")  # stops there
        assert code == 2 and "none.pt" in err
        lines = [line for line in stdout.splitlines() if line.startswith("skipped broken pack")]
        assert [line.split(")")[0] for line in lines] == [f"skipped broken pack (folder {tmp_path / 'packs' / n}"
                                                          for n in sorted(says)]
        assert all(reason in line for reason, line in zip([says[n] for n in sorted(says)], lines))


def test_an_unknown_robot_of_the_file_names_the_file_and_key(tmp_path, capsys, monkeypatch):
    cell = write_cell(tmp_path, ONE_ROBOT + '[[robots]]\nid = "nosuchbot"\n\n' + target("a", [0.5, 0.0, 0.4]))
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", tmp_path / "out")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in stdout + err
    assert f"{cell}: robots[1].id: unknown robot 'nosuchbot'; known robots: " in err and ROBOT in err
    assert "fix: one of the known ids" in err and "policy:" not in stdout  # before the policy is loaded
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "--robot", f"{ROBOT},nosuch", "-o",
                                 tmp_path / "out")
    assert code == 2 and f"--robot {ROBOT},nosuch: unknown robot 'nosuch'" in err


CAGE = box("cage", [0.5, 0.5, 0.5], [0.0, 0.0, 0.2]) + target("a", [0.6, 0.0, 0.4]) + target("b", [0.6, 0.2, 0.4])


@pytest.mark.parametrize("robots, where", [
    (ONE_ROBOT, f"robots[0] ({ROBOT})"),
    ("", "robot gofa5 (at the origin)"),
], ids=["placed", "at-the-origin"])
def test_a_start_pose_inside_an_obstacle_is_refused_naming_it(robots, where, tmp_path, capsys, monkeypatch):
    """A box round the robot base: no controller can leave the start pose; refused, not 0 of N reached."""
    cell = write_cell(tmp_path, robots + CAGE)
    code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "--robot", ROBOT if robots else "gofa5",
                                 "-o", tmp_path / "out")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in stdout + err
    assert f"{cell}: {where}: the start pose (the pack's home) collides with 'cage' (" in err and "mm deep)" in err
    assert "fix: move the obstacle or" in err and not (tmp_path / "out").exists()


def test_start_problem_names_only_the_obstacles_it_overlaps(tmp_path):
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.simulate.process import load_process
    from tscli.simulate.setup import build_setups, placements, start_problem

    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR, None).policy.recipe_path)
    far = box("far", [0.1, 0.1, 0.1], [2.0, 0.0, 0.5])
    for body, expect in ((CAGE + far, "collides with 'cage'"), (far + target("a", [0.6, 0.0, 0.4]), None)):
        process = load_process(write_cell(tmp_path, ONE_ROBOT + body))
        setup = build_setups(process, [get_pack(ROBOT)], placements(process, None, [ROBOT]), recipe.env)[0]
        problem = start_problem(setup)
        assert (problem is None) if expect is None else (problem.startswith(expect) and "far" not in problem)


def test_an_output_folder_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    """Tests run as root: a regular file in the path makes OUT impossible to create whatever the user."""
    from test_cli_errors import read_only

    cell = write_cell(tmp_path, POST_CELL, "post")
    (tmp_path / "a_file").write_text("x")
    for out in (tmp_path / "a_file" / "x", tmp_path / "a_file" / "x" / "y"):
        code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", out)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in stdout + err
        assert f"-o {out}: {tmp_path / 'a_file'} is a file, not a folder; fix: choose an -o folder" in err
        assert "policy:" not in stdout  # checked before the policy is loaded and anything simulated
    (tmp_path / "ro").mkdir()
    with read_only(tmp_path / "ro"):  # skipped where no folder can be made read-only (root without chattr)
        code, stdout, err = run_main(capsys, monkeypatch, "simulate", cell, "-o", tmp_path / "ro" / "x")
    assert code == 2 and f"cannot write in {tmp_path / 'ro'}" in err and "policy:" not in stdout
