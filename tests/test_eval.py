"""`taskspace eval`: metrics on hand-built episode logs, episode selection, determinism, mismatch errors.

The tiny training run (`tiny_run`) is shared with tests/test_report.py through `tiny_run_dir`.
"""

from __future__ import annotations

import json
import math
import shutil
from collections import Counter
from pathlib import Path

import numpy as np

from tscli.env.observations import OBSTACLE_FEATURES
import pytest
from typer.testing import CliRunner

from tscli.eval import EvalError, EvalSettings, evaluate, read_eval_json, write_eval_json
from tscli.output_paths import OutputPathError
from tscli.policy.errors import PolicyError
from tscli.policy.loaded import load_checkpoint, load_run
from tscli.eval.metrics import robot_metrics, summary_stats, time_out_flags, wilson_interval
from tscli.eval.selection import episodes_per_env, select_episodes
from tscli.policy.source import choose_policy, newest_run

_TINY: dict[str, Path] = {}


def tiny_run_dir(tmp_path_factory) -> Path:
    """A 3-iteration run on crx10ia (16 envs, 32x32 MLP), trained once per test session."""
    if "run" not in _TINY:
        from tscli.recipe.load import load_recipe
        from tscli.train.trainer import train_run

        out = tmp_path_factory.mktemp("evalruns")
        root = Path(__file__).resolve().parent.parent
        recipe = load_recipe(root / "recipes" / "quickstart.toml", [
            f"run.output_dir={json.dumps(str(out))}", "env.num_envs=16", 'env.robots=["crx10ia"]',
            "ppo.num_steps_per_env=8", "ppo.num_mini_batches=2", "ppo.actor_hidden_dims=[32,32]",
            "ppo.critic_hidden_dims=[32,32]", "ppo.save_interval=1", "env.targets.pool_size=128",
            'phases=[{name="a",max_translation_m=0.1,max_rotation_deg=20.0,until_step=300}]'])
        _TINY["run"] = train_run(recipe, None, name="tiny").run_dir
    return _TINY["run"]


SHORT = ["env.episode_length=25"]
"""Test evaluations use 25-step episodes (the run's recipe has 100) to stay fast."""


def strip_volatile(doc: dict) -> dict:
    """The eval document without the wall-clock fields."""
    return {k: v for k, v in doc.items() if k not in ("created", "timing")}


# ---------------------------------------------------------------- pure metrics

def test_wilson_interval_hand_values():
    # 8 / 10: p = 0.8, z = 1.959964: centre 0.716738, half-width 0.226577
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.490161, abs=1e-5)
    assert hi == pytest.approx(0.943314, abs=1e-5)
    # 0 / 10: lower bound 0, upper z² / (n + z²) = 3.841459 / 13.841459
    lo, hi = wilson_interval(0, 10)
    assert lo == pytest.approx(0.0, abs=1e-12)
    assert hi == pytest.approx(3.841459 / 13.841459, abs=1e-6)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(1 - 3.841459 / 13.841459, abs=1e-6)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_summary_stats_hand_values():
    s = summary_stats([10.0, 1.0, 3.0, 2.0, 4.0])
    assert s["mean"] == pytest.approx(4.0)
    assert s["median"] == pytest.approx(3.0)
    # sorted 1 2 3 4 10: 0.95 * 4 = 3.8 → 4 + 0.8 * (10 − 4)
    assert s["p95"] == pytest.approx(8.8)
    assert math.isnan(summary_stats([])["mean"])


def hand_log() -> dict[str, np.ndarray]:
    """Four episodes: 1 and 3 succeed; 2 hits an obstacle (terminating); 4 times out after an IK failure."""
    a = np.array
    return {
        "success": a([1.0, 0.0, 1.0, 0.0]),
        "final_distance_m": a([0.004, 0.2, 0.008, 0.1]),
        "final_angle_deg": a([2.0, 30.0, 4.0, 10.0]),
        "length": a([20.0, 5.0, 40.0, 100.0]),
        "return": a([5.0, -1.0, 4.0, -2.0]),
        "collision": a([0.0, 1.0, 0.0, 0.0]),
        "self_collision": a([0.0, 0.0, 0.0, 0.0]),
        "obstacle_collision": a([0.0, 1.0, 0.0, 0.0]),
        "tool_collision": a([0.0, 0.0, 0.0, 0.0]),
        "ik_failure": a([1.0, 0.0, 0.0, 1.0]),
        "workspace_violation": a([0.0, 0.0, 1.0, 0.0]),
        "joint_limit": a([0.0, 0.0, 0.0, 0.0]),
        "path_length_m": a([0.3, 0.1, 0.5, 0.9]),
        "cycle_time_s": a([1.0, 0.2, 3.0, 5.0]),
    }


def test_robot_metrics_on_hand_built_log():
    m = robot_metrics(hand_log(), 0.01, 5.0, ["self_collision", "obstacle_collision", "tool_collision"])
    assert m["episodes"] == 4 and m["successes"] == 2
    assert m["success_rate"] == pytest.approx(0.5)
    lo, hi = m["success_ci95"]
    # 2 / 4: centre (0.5 + 0.480182) / 1.960365 = 0.5, half 0.999795 · sqrt(0.0625 + 0.060023) = 0.349961
    assert lo == pytest.approx(0.150039, abs=1e-5) and hi == pytest.approx(0.849961, abs=1e-5)
    assert m["final_distance_m"]["mean"] == pytest.approx(0.078)
    assert m["final_distance_m"]["median"] == pytest.approx(0.054)
    # sorted 0.004 0.008 0.1 0.2: 0.95 · 3 = 2.85 → 0.1 + 0.85 · 0.1
    assert m["final_distance_m"]["p95"] == pytest.approx(0.185)
    assert m["final_angle_deg"]["mean"] == pytest.approx(11.5)
    assert m["final_angle_deg"]["median"] == pytest.approx(7.0)
    assert m["episode_length_mean"] == pytest.approx(41.25)
    assert m["collision_rate"] == pytest.approx(0.25)
    assert m["obstacle_collision_rate"] == pytest.approx(0.25)
    assert m["self_collision_rate"] == 0.0
    assert m["ik_failure_rate"] == pytest.approx(0.5)
    assert m["workspace_violation_rate"] == pytest.approx(0.25)
    assert m["time_out_rate"] == pytest.approx(0.25)  # only episode 4
    assert m["path_length_mean_m"] == pytest.approx(0.45)
    assert m["cycle_time_s"]["mean_success"] == pytest.approx(2.0)
    assert m["cycle_time_s"]["mean_all"] == pytest.approx(2.3)
    assert m["pos_tolerance_m"] == 0.01 and m["angle_tolerance_deg"] == 5.0


def test_time_out_depends_on_terminating_events():
    log = hand_log()
    assert time_out_flags(log, []).tolist() == [False, True, False, True]
    assert time_out_flags(log, ["obstacle_collision"]).tolist() == [False, False, False, True]


def test_episode_selection_keeps_first_episodes_per_env():
    assert episodes_per_env(10, 4) == 3 and episodes_per_env(2000, 500) == 4 and episodes_per_env(3, 3) == 1
    # finish order: env 1 ends quickly and often; env 0 slowly
    env = np.array([1, 1, 1, 1, 0, 2, 0, 2, 0])
    ep = np.array([0, 1, 2, 3, 0, 0, 1, 1, 2])
    keep = select_episodes(env, ep, per_env=2, episodes=5)
    assert list(zip(env[keep], ep[keep])) == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0)]


# ---------------------------------------------------------------- evaluation on a tiny run

REQUIRED_ROBOT_KEYS = ("episodes", "success_rate", "final_distance_m", "final_angle_deg", "episode_length_mean",
                       "collision_rate", "self_collision_rate", "ik_failure_rate", "workspace_violation_rate",
                       "pos_tolerance_m", "angle_tolerance_deg")


def test_eval_is_deterministic_and_has_the_schema(tiny_run):
    policy = load_run(tiny_run)
    settings = EvalSettings(episodes=10, seed=7, max_envs=4, overrides=SHORT)
    a = evaluate(policy, ["crx10ia", "gofa5"], settings)
    b = evaluate(load_run(tiny_run), ["crx10ia", "gofa5"], settings)
    assert json.dumps(strip_volatile(a), sort_keys=True) == json.dumps(strip_volatile(b), sort_keys=True)
    assert a["policy"] == str(tiny_run / "export" / "policy.pt") and a["seed"] == 7
    for rid in ("crx10ia", "gofa5"):
        r = a["robots"][rid]
        for key in REQUIRED_ROBOT_KEYS:
            assert key in r, key
        for key in ("final_distance_m", "final_angle_deg"):
            assert set(r[key]) >= {"mean", "median", "p95"}
        assert r["episodes"] == 10
        assert 0.0 <= r["scenes"]["joint_path_blocked_rate"] <= 1.0
        # 4 envs, ceil(10 / 4) = 3 episodes each, the first 10 by (env, episode): 3 3 3 1
        assert Counter(r["episodes_detail"]["env_index"]) == {0: 3, 1: 3, 2: 3, 3: 1}
        assert len(r["episodes_detail"]["final_distance_m"]) == 10
        assert r["trajectories"], "first episodes of the first envs are recorded"
        t = r["trajectories"][0]
        assert len(t["q"]) == t["outcome"]["length"] + 1
    assert a["robots"]["crx10ia"]["trained_on"] and not a["robots"]["gofa5"]["trained_on"]
    other_seed = evaluate(policy, ["crx10ia"], EvalSettings(episodes=10, seed=8, max_envs=4, overrides=SHORT))
    assert (other_seed["robots"]["crx10ia"]["episodes_detail"]["final_distance_m"]
            != a["robots"]["crx10ia"]["episodes_detail"]["final_distance_m"])


def test_rsl_rl_checkpoint_matches_the_export(tiny_run):
    settings = EvalSettings(episodes=6, seed=3, overrides=SHORT)
    export = evaluate(load_run(tiny_run), ["crx10ia"], settings)["robots"]["crx10ia"]
    ckpt = load_checkpoint(tiny_run / "checkpoints" / "latest.pt")
    assert ckpt.kind == "rsl-rl checkpoint" and ckpt.observation_dim == load_run(tiny_run).observation_dim
    from_ckpt = evaluate(ckpt, ["crx10ia"], settings)["robots"]["crx10ia"]
    assert from_ckpt["episodes_detail"]["success"] == export["episodes_detail"]["success"]
    np.testing.assert_allclose(from_ckpt["episodes_detail"]["final_distance_m"],
                               export["episodes_detail"]["final_distance_m"], atol=1e-5)
    ts = load_checkpoint(tiny_run / "export" / "policy.pt")
    assert ts.kind == "torchscript" and ts.recipe_path == tiny_run / "recipe.toml"


def test_observation_size_mismatch_is_named(tiny_run):
    policy = load_run(tiny_run)
    with pytest.raises(EvalError) as err:
        evaluate(policy, ["gofa5"], EvalSettings(episodes=2, overrides=["observations.nearest_obstacles=false"]))
    msg = str(err.value)
    width = policy.observation_dim  # one obstacle slot fewer is OBSTACLE_FEATURES features fewer
    assert f"size {width}" in msg and f"gives {width - OBSTACLE_FEATURES}" in msg and "'gofa5'" in msg and "recipe.toml" in msg
    assert "lacks ['nearest_obstacles']" in msg
    with pytest.raises(EvalError) as err:  # the same terms, another obstacle count
        evaluate(policy, ["gofa5"], EvalSettings(episodes=2, overrides=["observations.nearest_obstacles.count=0"]))
    assert "the policy's width matches observations.nearest_obstacles.count = 1, this env uses 0" in str(err.value)


def test_incomplete_run_folder_names_the_missing_file(tiny_run, tmp_path):
    broken = tmp_path / "broken-run"
    shutil.copytree(tiny_run, broken)
    (broken / "export" / "policy.pt").unlink()
    with pytest.raises(PolicyError, match=r"export/policy\.pt is missing"):
        load_run(broken)
    (broken / "recipe.toml").unlink()
    with pytest.raises(PolicyError, match=r"recipe\.toml is missing"):
        load_run(broken)
    lone = tmp_path / "lone" / "model_3.pt"
    lone.parent.mkdir()
    shutil.copy(tiny_run / "checkpoints" / "latest.pt", lone)
    with pytest.raises(PolicyError, match="recipe.toml"):
        load_checkpoint(lone)


def test_policy_choice_newest_run_and_no_policy(tiny_run, tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    with pytest.raises(PolicyError, match="no policy to evaluate.*does not exist"):
        choose_policy(runs_dir=runs, shared_dir=tmp_path / "no-shared")
    shutil.copytree(tiny_run, runs / "a-run")
    unfinished = runs / "z-unfinished"
    unfinished.mkdir()
    info = json.loads((tiny_run / "run.json").read_text())
    info["started"] = "2099-01-01T00:00:00+0000"
    (unfinished / "run.json").write_text(json.dumps(info))
    newest, skipped = newest_run(runs)
    assert newest == runs / "a-run" and skipped == [unfinished]
    choice = choose_policy(runs_dir=runs, shared_dir=tmp_path / "no-shared")
    assert choice.how == "newest run" and choice.policy.run_dir == runs / "a-run"


def test_shipped_policy_is_the_default_without_runs(tmp_path):
    """Right after install: no ./runs, so `taskspace eval --robot crx10ia` takes the packaged policy."""
    from tscli.policy.source import SHARED_POLICY_DIR

    choice = choose_policy(runs_dir=tmp_path / "no-runs")
    assert choice.policy.run_dir.resolve() == SHARED_POLICY_DIR.resolve()
    doc = evaluate(choice.policy, ["crx10ia"], EvalSettings(episodes=4, seed=1, overrides=SHORT))
    assert doc["robots"]["crx10ia"]["episodes"] == 4


def test_json_output_is_not_overwritten_without_force(tiny_run, tmp_path):
    doc = evaluate(load_run(tiny_run), ["crx10ia"], EvalSettings(episodes=2, seed=1, overrides=SHORT))
    out = tmp_path / "eval.json"
    write_eval_json(doc, out)
    assert read_eval_json(out)["robots"]["crx10ia"]["episodes"] == 2
    with pytest.raises(OutputPathError, match="--force"):
        write_eval_json(doc, out)
    write_eval_json(doc, out, force=True)


def test_eval_cli_table_json_and_run_folder_copy(tiny_run, tmp_path):
    from tscli.cli.app import app

    out = tmp_path / "cli.json"
    runner = CliRunner()
    args = ["eval", "--robot", "crx10ia", "--run", str(tiny_run), "--episodes", "3", "--seed", "5", "--json", str(out),
            "--set", "env.episode_length=25"]
    result = runner.invoke(app, args, env={"COLUMNS": "160"})
    assert result.exit_code == 0, result.output
    assert "success rate (95 % CI)" in result.output and "crx10ia: 3 episodes" in result.output
    assert read_eval_json(out)["robots"]["crx10ia"]["episodes"] == 3
    saved = list((tiny_run / "eval").glob("crx10ia-seed5-n3-set*.json"))  # an --set eval: not the recipe's own
    assert len(saved) == 1 and read_eval_json(saved[0])["overrides"] == ["env.episode_length=25"]
    again = runner.invoke(app, args)
    assert again.exit_code != 0 and "--force" in str(again.exception)


def test_mismatch_message_names_differing_observation_terms(tiny_run):
    from dataclasses import replace

    from tscli.eval.runner import observation_mismatch

    policy = load_run(tiny_run)
    old = replace(policy, observation_dim=policy.observation_dim - 6,
                  observation_terms=tuple(t for t in policy.observation_terms if t != "previous_action"))
    terms = list(policy.observation_terms)
    msg = observation_mismatch(old, policy.observation_dim, 6, "ur5e", "r.toml", 3, env_terms=terms)
    assert f"size {policy.observation_dim - 6}" in msg and f"gives {policy.observation_dim}" in msg
    assert "adds ['previous_action']" in msg and "'ur5e'" in msg
    assert observation_mismatch(policy, policy.observation_dim, 6, "ur5e", "r.toml", 3) is None
    assert "outputs 6 actions" in observation_mismatch(policy, policy.observation_dim, 7, "ur5e", "r.toml", 3)


def test_scene_split_separates_blocked_scenes():
    import numpy as np

    from tscli.eval.metrics import scene_split

    log = {"joint_path_blocked": np.array([0, 0, 1, 1]), "success": np.array([1, 1, 0, 1]),
           "collision": np.array([0, 0, 1, 0])}
    split = scene_split(log)
    assert split["joint_path_blocked_rate"] == 0.5
    assert split["success_rate_free_path"] == 1.0 and split["success_rate_blocked_path"] == 0.5
    assert split["collision_rate_free_path"] == 0.0 and split["collision_rate_blocked_path"] == 0.5


def test_an_eval_with_a_safety_filter_override_gets_its_own_file(tmp_path):
    from tscli.eval.results import save_in_run
    m = {"episodes": 5, "safety_filter": False, "pos_tolerance_m": 0.01, "angle_tolerance_deg": 5.0}
    doc = {"seed": 1000, "robots": {"crx10ia": m}, "timing": {}}
    assert save_in_run({**doc, "overrides": []}, tmp_path)[0].name == "crx10ia-seed1000-n5.json"
    off = save_in_run({**doc, "overrides": ["eval.safety_filter=false"]}, tmp_path)[0]
    assert off.name == "crx10ia-seed1000-n5-filteroff.json"  # the recipe's own eval is not replaced
    both = save_in_run({**doc, "overrides": ["eval.safety_filter=false", "env.pos_tolerance_m=0.01"]}, tmp_path)[0]
    assert both.name == "crx10ia-seed1000-n5-tol10mm5deg-filteroff.json"
    handover = {**m, "stall_handover": True, "stall_handover_steps": 20}
    on = save_in_run({**doc, "robots": {"crx10ia": handover}, "overrides": ["eval.stall_handover=true"]}, tmp_path)[0]
    assert on.name == "crx10ia-seed1000-n5-handover20.json"
    no = save_in_run({**doc, "overrides": ["eval.stall_handover=false"]}, tmp_path)[0]
    assert no.name == "crx10ia-seed1000-n5-handoveroff.json"
    scenes = save_in_run({**doc, "overrides": ["scenes={}", "env.obstacles.max_count=3"]}, tmp_path)[0]
    again = save_in_run({**doc, "overrides": ["env.obstacles.max_count=3", "scenes={}"]}, tmp_path)[0]
    assert scenes.name.startswith("crx10ia-seed1000-n5-set") and scenes == again  # any other --set: its own file
    assert save_in_run({**doc, "overrides": ["scenes={}"]}, tmp_path)[0] != scenes
