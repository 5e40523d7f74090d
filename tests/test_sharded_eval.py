"""`eval --workers`: chunks of episodes as Ray tasks on a local instance, merged into the same JSON."""

from __future__ import annotations

import json
import shutil

import pytest

from conftest import run_main
from test_eval import SHORT, strip_volatile
from tscli.cluster import ClusterError, ray_address, worker_robot_paths
from tscli.eval import EvalError, EvalSettings, evaluate
from tscli.policy.loaded import load_run

ray = pytest.importorskip("ray")


def test_unreachable_cluster_is_one_line():
    from tscli.cluster import check_reachable

    with pytest.raises(ClusterError) as err:
        check_reachable("127.0.0.1:1")
    assert "127.0.0.1:1" in str(err.value) and "fix:" in str(err.value)
    check_reachable("auto")  # not host:port: left to Ray


def test_sharded_eval_equals_the_single_process_one(tiny_run, local_ray):
    policy = load_run(tiny_run)
    # 2 robots x 3 chunks (3 + 3 + 1 episodes, 2 envs each): 6 tasks on 2 workers
    settings = EvalSettings(episodes=7, seed=11, max_envs=2, chunk_episodes=3, overrides=SHORT)
    one = evaluate(policy, ["crx10ia", "gofa5"], settings)
    seen = []
    sharded = evaluate(policy, ["crx10ia", "gofa5"], settings, workers=2,
                       on_progress=lambda robot, done, total: seen.append((robot, done, total)))
    assert json.dumps(strip_volatile(sharded)) == json.dumps(strip_volatile(one))
    assert list(sharded["robots"]) == ["crx10ia", "gofa5"]
    assert sharded["robots"]["gofa5"]["chunks"] == 3 and len(sharded["robots"]["gofa5"]["episodes_detail"]["success"]) == 7
    assert ("crx10ia", 7, 7) in seen and ("gofa5", 7, 7) in seen
    assert set(sharded["timing"]) == {"crx10ia", "gofa5"}


def test_a_task_error_comes_back_as_its_one_line(tiny_run, local_ray):
    policy = load_run(tiny_run)
    settings = EvalSettings(episodes=2, overrides=["observations.nearest_obstacles=false"])
    with pytest.raises(EvalError) as err:
        evaluate(policy, ["gofa5"], settings, workers=2)
    assert "takes observations of size" in str(err.value) and "'gofa5'" in str(err.value)


def test_cli_workers_writes_the_same_json(tiny_run, local_ray, tmp_path, capsys, monkeypatch):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("eval", "report*"))
    outs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}.json"
        code, stdout, stderr = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run,
                                        "--episodes", "4", "--seed", "5", "--set", SHORT[0], "--workers", workers,
                                        "--json", out)
        assert code == 0, stderr
        outs[workers] = strip_volatile(json.loads(out.read_text()))
    assert "local Ray instance, 2 workers" in stdout
    assert outs["1"] == outs["2"]


def test_address_and_robot_paths(monkeypatch, tmp_path):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert ray_address(None) is None and ray_address("h:6379") == "h:6379"
    monkeypatch.setenv("RAY_ADDRESS", "head:6379")
    assert ray_address(None) == "head:6379" and ray_address("other:1") == "other:1"
    monkeypatch.setenv("TASKSPACE_ROBOT_PATH", f"{tmp_path / 'a'}:relative/b")
    monkeypatch.chdir(tmp_path)
    paths = worker_robot_paths(["packs"])
    assert paths == [str(tmp_path / "packs"), str(tmp_path / "a"), str(tmp_path / "relative" / "b")]
