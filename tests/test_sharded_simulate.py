"""`simulate --workers`: the controllers of a process as Ray tasks on a local instance, put
together into the same results as one process."""

from __future__ import annotations

import json

import pytest

from conftest import run_main
from test_simulate import POST_CELL, write_cell

pytest.importorskip("ray")

TIMES = {"wall_time_s", "planning_time_s", "ik_time_s"}


def without_times(doc):
    """The document without its wall-clock figures (they differ between any two runs)."""
    if isinstance(doc, dict):
        return {k: without_times(v) for k, v in doc.items() if k not in TIMES}
    if isinstance(doc, list):
        return [without_times(v) for v in doc]
    return doc


def test_workers_give_the_results_of_one_process(local_ray, tmp_path, capsys, monkeypatch):
    # two robots; without the post every joint line is free, so the planner takes it without
    # OMPL: no wall-clock budget can cut a solve (that would make two one-process runs differ too)
    body = POST_CELL.replace('id = "crx10ia"', 'id = "crx10ia"\n\n[[robots]]\nid = "gofa5"', 1)
    post = body.index("[[cell.obstacles]]")
    cell = write_cell(tmp_path, body[:post] + body[body.index("[[targets]]", post):], "open")
    docs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"out{workers}"
        code, stdout, stderr = run_main(capsys, monkeypatch, "simulate", cell, "-o", out, "--no-report",
                                        "--workers", workers)
        assert code == 0, stderr
        docs[workers] = json.loads((out / "results.json").read_text())
        if workers == "2":
            assert "local Ray instance, 2 workers" in stdout
    one, two = docs["1"], docs["2"]
    assert list(two["robots"]) == ["crx10ia", "gofa5"]
    assert list(two["robots"]["gofa5"]["controllers"]) == ["policy", "joint_path", "planner"]
    assert all(r["controllers"][c]["completed"] for r in one["robots"].values() for c in ("policy", "planner"))
    assert json.dumps(without_times(two)) == json.dumps(without_times(one))
    for name in ("crx10ia-policy.csv", "gofa5-planner.csv", "gofa5-joint_path.csv"):
        assert (tmp_path / "out2" / name).read_text() == (tmp_path / "out1" / name).read_text()
    assert two["robots"]["crx10ia"]["controllers"]["policy"]["batched_with"] == 2


def test_a_bad_policy_with_workers_is_one_line(local_ray, tmp_path, capsys, monkeypatch):
    cell = write_cell(tmp_path, POST_CELL, "post")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a policy")
    code, _, stderr = run_main(capsys, monkeypatch, "simulate", cell, "-o", tmp_path / "out", "--workers", "2",
                               "--checkpoint", bad, "--controller", "policy")
    assert code != 0 and "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1


def test_place_is_refused_with_workers(tmp_path, capsys, monkeypatch):
    cell = write_cell(tmp_path, POST_CELL, "post")
    code, _, stderr = run_main(capsys, monkeypatch, "simulate", cell, "--place", "0,0.2,0,0.2", "--workers", "2",
                               "-o", tmp_path / "out")
    assert code == 2 and "--place with --workers" in stderr and "fix:" in stderr
    assert not (tmp_path / "out").exists()


def test_results_from_the_workers_are_writable_arrays(local_ray, tmp_path):
    """Issue 28: `ray.get` returns read-only numpy views; the CSV writer's torch.as_tensor warned on
    each (96 UserWarnings in the test log). The results are copied out, as writable as one process's."""
    import warnings

    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.robots.registry import get_pack
    from tscli.simulate.process import load_process
    from tscli.simulate.runner import trajectory_text
    from tscli.simulate.setup import build_setups, placements
    from tscli.simulate.sharded import simulate_on_ray

    process = load_process(write_cell(tmp_path, POST_CELL, "post"))
    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR, None).policy.recipe_path)
    chosen = placements(process, None, [])
    setups = build_setups(process, [get_pack(p.id) for p in chosen], chosen, recipe.env)
    result = simulate_on_ray(process, setups, chosen, ["joint_path"], None, recipe, workers=2)
    [robot] = result.robots.values()
    run = robot.controllers["joint_path"]
    assert all(a.flags.writeable for a in (run.rows, run.times, run.tcp_world, run.clearance))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert trajectory_text(robot.setup, run).startswith("time_s,target,")


def test_the_policys_checks_are_split_into_parts_of_about_equal_work():
    from tscli.simulate.sharded import _parts

    costs = [1.0] * 80 + [40.0] * 10  # a run of cheap problems, then ten costly ones (a cage)
    parts = _parts(costs, 8)
    assert sorted(i for p in parts for i in p) == list(range(90))  # each robot once
    loads = [sum(costs[i] for i in p) for p in parts]
    assert max(loads) <= 2 * min(loads)  # contiguous parts of 12 would be 12 against 280
    assert loads == sorted(loads, reverse=True)  # the costliest part first
    assert _parts([3.0, 1.0], 8) == [[0], [1]]  # never an empty part
    assert _parts([], 8) == []
