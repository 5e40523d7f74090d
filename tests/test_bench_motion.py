"""`taskspace bench motion`: bad input in one line (exit 2), problem discovery, and a 3-problem run on
the MotionBenchMaker UR5 (skipped when ../shared/mbm is absent): the JSON contract, validity by
the two-level verdict, one checker for every controller, the policy's batch."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from conftest import MBM_UR5, needs_mbm, run_main, unpack_mbm
from tscli.bench.motion import MotionBenchError, find_problems, parse_range

ENTRY_KEYS = {"solved", "reason", "position_error_m", "angle_error_deg", "joint_goal_error_rad", "collisions",
              "path_length_rad", "cycle_time_s", "wall_time_s"}


def fake_problems(root: Path, scenario: str, indices: list[int]) -> None:
    folder = root / scenario
    folder.mkdir(parents=True, exist_ok=True)
    for i in indices:
        (folder / f"scene{i:04d}.yaml").write_text("world: {collision_objects: []}\n")
        (folder / f"request{i:04d}.yaml").write_text("start_state: {joint_state: {name: [], position: []}}\n")


def test_problems_are_found_by_scenario_and_number(tmp_path):
    fake_problems(tmp_path, "box_ur5", [1, 2, 3, 12])
    fake_problems(tmp_path, "cage_ur5", [1, 5])
    (tmp_path / "notes").mkdir()
    found = find_problems(tmp_path, ["cage", "box_ur5"], 2, 12)
    assert [(p.scenario, p.index) for p in found] == [("cage_ur5", 5), ("box_ur5", 2), ("box_ur5", 3),
                                                      ("box_ur5", 12)]
    assert found[0].scene.name == "scene0005.yaml" and found[0].label == "cage_ur5/0005"
    assert len(find_problems(tmp_path)) == 6
    assert parse_range("1-90") == (1, 90) and parse_range("7") == (7, 7)


@pytest.mark.parametrize("setup, args, says", [
    (None, ["--problems", "1-3"], "no such folder"),
    ("empty", [], "no problems (SCENARIO/sceneNNNN.yaml + requestNNNN.yaml)"),
    ("box", ["--problems", "5-2"], "--problems 5-2: the range must be 1 <= A <= B"),
    ("box", ["--problems", "one"], "--problems 'one': not a range"),
    ("box", ["--problems", "40-50"], "no problems numbered 40-50 in box_ur5"),
    ("box", ["--scenarios", "shelf"], "--scenarios: 'shelf' is not a scenario"),
    ("orphan", [], "request0001.yaml: no scene0001.yaml beside it"),
    ("box", ["--timing", "fast"], "--timing fast: unknown timing; fix: --timing retimed or --timing velocity"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, setup, args, says):
    folder = tmp_path / "problems"
    if setup is not None:
        folder.mkdir()
    if setup == "box":
        fake_problems(folder, "box_ur5", [1, 2])
    if setup == "orphan":
        fake_problems(folder, "box_ur5", [1])
        (folder / "box_ur5" / "scene0001.yaml").unlink()
    code, _, err = run_main(capsys, monkeypatch, "bench", "motion", folder, "--robot", "crx10ia", *args)
    assert code == 2, err
    assert says in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_find_problems_raises_the_benchs_error(tmp_path):
    with pytest.raises(MotionBenchError, match="no such folder"):
        find_problems(tmp_path / "missing")


# ---------------------------------------------------------------- MotionBenchMaker UR5 (problems 1 only)


@pytest.fixture(scope="module")
def mbm(tmp_path_factory):
    """The MBM UR5 imported with its SRDF (one capsule per link, no agreement sampling) and
    problem 1 of three scenarios unpacked (never the acceptance problems 91-100)."""
    from tscli.importer import ImportOptions, import_robot

    packs = tmp_path_factory.mktemp("mbm_packs")
    import_robot(ImportOptions(urdf=MBM_UR5 / "ur5.urdf", srdf=MBM_UR5 / "ur5.srdf", out_dir=packs,
                               robot_id="mbm_ur5_bench", acm_samples=300, check_samples=0, max_capsules=1,
                               robot_paths=(packs,)))
    problems = tmp_path_factory.mktemp("mbm") / "problems"
    wanted = {f"problems/{s}_ur5/{kind}0001.yaml" for s in ("table_pick", "box", "cage") for kind in ("scene", "request")}
    return packs, unpack_mbm(problems.parent, wanted)


@needs_mbm
def test_a_three_problem_run_keeps_the_json_contract(mbm, tmp_path, capsys, monkeypatch):
    packs, problems = mbm
    out, html = tmp_path / "motion.json", tmp_path / "replays"
    code, stdout, err = run_main(capsys, monkeypatch, "bench", "motion", problems, "--robot", "mbm_ur5_bench",
                                 "--robot-path", packs, "--controller", "all", "--problems", "1-1",
                                 "--planner-time", "0.3", "--rollouts", "2", "--json", out, "--html", html)
    assert code == 0, err
    assert "3 problems in 3 scenarios" in stdout and "valid" in stdout and "wrote 3 replays" in stdout
    # one self-contained replay per problem, every controller in it
    assert sorted(f.name for f in html.iterdir()) == ["box_ur5-0001.html", "cage_ur5-0001.html",
                                                      "table_pick_ur5-0001.html"]
    from test_replay import node_names, recording
    nodes = node_names(recording((html / "box_ur5-0001.html").read_text()))
    assert {f"/robots/mbm_ur5_bench/{name}" for name in ("policy", "joint_path", "planner")} <= {
        "/" + n.lstrip("/") for n in nodes if n.count("/") <= 3}, sorted(nodes)[:20]
    code, _, err = run_main(capsys, monkeypatch, "bench", "motion", problems, "--robot", "mbm_ur5_bench",
                            "--robot-path", packs, "--problems", "1-1", "--html", html)
    assert code == 2 and "box_ur5-0001.html exists; fix: pass --force" in err
    doc = json.loads(out.read_text())
    assert {"robot", "tolerance_m", "tolerance_deg", "problems", "summary"} <= set(doc)
    assert doc["robot"] == "mbm_ur5_bench" and doc["tolerance_m"] == 0.01 and doc["tolerance_deg"] == 5.0
    assert doc["timing"] == "retimed" and doc["rollouts"] == 2 and doc["rollout_noise"] == 0.3
    assert doc["rollout_approach_m"] == 0.3 and doc["rollout_branches"] is False  # the defaults
    assert [(p["scenario"], p["index"]) for p in doc["problems"]] == [("box_ur5", 1), ("cage_ur5", 1),
                                                                      ("table_pick_ur5", 1)]
    names = ("policy", "joint_path", "planner")
    policy_walls = []
    for p in doc["problems"]:
        assert set(p) == {"scenario", "index", "start_valid", "goal_valid", "controllers"}
        # MoveIt (FCL on the meshes) calls the start and goal of these problems valid; so does the two-level verdict
        assert p["start_valid"] is True and p["goal_valid"] is True
        assert set(p["controllers"]) == set(names)
        for name, c in p["controllers"].items():
            assert set(c) == (ENTRY_KEYS | {"rollout"} if name == "policy" else ENTRY_KEYS)
            # one checker: solved exactly when no reason; a collision reason exactly when a step collided
            assert c["solved"] == (c["reason"] is None)
            assert (c["reason"] == "collision") == (c["collisions"] > 0), (name, c)
            if c["solved"]:
                assert c["position_error_m"] <= 0.01 and c["angle_error_deg"] <= 5.0
            assert c["wall_time_s"] > 0 and c["cycle_time_s"] >= 0 and math.isfinite(c["path_length_rad"])
        # joint_path ends on the goal joints (the straight joint line, whatever it hits)
        assert p["controllers"]["joint_path"]["joint_goal_error_rad"] < 1e-5
        # the policy moves from the MBM start (the arm upright, outside the recipe's workspace box)
        assert p["controllers"]["policy"]["path_length_rad"] > 0.1, p["controllers"]["policy"]
        assert p["controllers"]["policy"]["rollout"] in (0, 1)
        policy_walls.append(p["controllers"]["policy"]["wall_time_s"])
    assert len(set(policy_walls)) == 1  # one batch, its wall time divided by the problems
    summary = doc["summary"]
    assert set(summary) == {"box_ur5", "cage_ur5", "table_pick_ur5", "all"}
    for scenario, per in summary.items():
        for name in names:
            s = per[name]
            assert set(s) == {"valid", "solved", "success_rate", "median_wall_time_s"}
            runs = [p for p in doc["problems"] if scenario in ("all", p["scenario"])]
            assert s["valid"] == len(runs)
            assert s["solved"] == sum(p["controllers"][name]["solved"] for p in runs)
            assert s["success_rate"] == pytest.approx(s["solved"] / s["valid"])


@needs_mbm
def test_workers_give_the_one_process_results(mbm, local_ray, tmp_path, capsys, monkeypatch):
    """With --workers the policy's batch runs in one task and its paths are checked in further
    tasks (one per problem here): every figure but the wall times is the one-process run's."""
    packs, problems = mbm
    docs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"motion{workers}.json"
        code, _, err = run_main(capsys, monkeypatch, "bench", "motion", problems, "--robot", "mbm_ur5_bench",
                                "--robot-path", packs, "--controller", "policy,joint_path", "--problems", "1-1",
                                "--workers", workers, "--json", out)
        assert code == 0, err
        docs[workers] = json.loads(out.read_text())
    for one, many in zip(docs["1"]["problems"], docs["2"]["problems"]):
        for name in ("policy", "joint_path"):
            a, b = (dict(p["controllers"][name]) for p in (one, many))
            a.pop("wall_time_s"), b.pop("wall_time_s")
            assert a == b, (one["scenario"], name)


@needs_mbm
def test_the_approach_line_into_a_cage_is_clear_by_the_meshes_not_the_capsules(mbm):
    """Where the gripper goes between a cage's bars the capsules touch them and the meshes do not:
    the straight joint line from the approach pose into the goal is blocked for the capsules and
    clear by the two-level verdict, the one the stall handover uses under `exact_collision`."""
    from tscli.bench.motion import find_problems, problem_process
    from tscli.env.joint_line import joint_path_blocked
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.robots.registry import discover
    from tscli.simulate.cell_env import CellEnv
    from tscli.simulate.setup import build_setups
    from tscli.simulate.targets import approach_waypoints, line_free

    packs, problems = mbm
    pack = discover([packs]).get("mbm_ur5_bench")
    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR, None).policy.recipe_path)
    (problem,) = find_problems(problems, ["cage"], 1, 1)
    process, placement = problem_process(problem, pack, 0.01, 5.0)
    (setup,) = build_setups(process, [pack], [placement], recipe.env)
    assert CellEnv(recipe.env, [setup]).cfg.exact_collision  # the policy controller's env: contacts on the meshes
    goal = setup.targets[0].joint_goal
    ((_, q),) = approach_waypoints(setup, 0, goal, 0.1)
    assert line_free(setup, q, goal)
    capsules = joint_path_blocked(setup.robot, q[None], goal[None], setup.obstacles, workspace=True)
    meshes = joint_path_blocked(setup.robot, q[None], goal[None], setup.obstacles, workspace=True, exact=True)
    assert bool(capsules[0]) and not bool(meshes[0])
