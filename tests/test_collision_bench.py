"""`bench collision` returns the documented keys and agrees with FCL (small run, not timed)."""

import json

import pytest
from typer.testing import CliRunner

from tscli.bench.collision_bench import run_collision_bench


def test_bench_dict_has_the_documented_keys_and_no_miss():
    r = run_collision_bench(batch=64, obstacles=8, robots=["gofa5"], repeats=2, threads=1, seed=3)
    for key in ("configs_per_s", "batch", "missed_vs_fcl", "false_alarm_rate", "fcl_configs_per_s"):
        assert key in r
    assert r["batch"] == 64 and r["missed_vs_fcl"] == 0
    assert r["configs_per_s"] > 0 and r["fcl_configs_per_s"] > 0
    assert 0.0 <= r["false_alarm_rate"] <= 1.0
    cats = r["robots"]["gofa5"]["categories"]
    assert sum(c["fcl_positive"] for c in cats.values()) > 0
    # the full verdict: FCL's on the flagged pairs, so no miss and no false alarm, near contact too
    assert r["exact_missed_vs_fcl"] == 0 and r["exact_false_alarms_vs_fcl"] == 0 and r["exact_configs_per_s"] > 0
    near = r["near_contact"]
    assert near["configs"] > 0 and near["exact_missed_vs_fcl"] == 0 and near["exact_false_alarms_vs_fcl"] == 0
    assert near["configs_per_s"] > 0 and near["exact_configs_per_s"] > 0 and near["fcl_configs_per_s"] > 0


def test_cli_json_prints_one_object():
    from tscli.cli.app import app

    result = CliRunner().invoke(
        app, ["bench", "collision", "--json", "--batch", "32", "--robot", "crx10ia", "--repeats", "1", "--threads", "1"]
    )
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)  # exactly one JSON object on stdout
    assert doc["batch"] == 32 and doc["missed_vs_fcl"] == 0


def test_an_unknown_robot_is_named_with_the_known_ones(capsys, monkeypatch):
    from conftest import run_main

    code, out, err = run_main(capsys, monkeypatch, "bench", "collision", "--robot", "nosuch", "--threads", "1")
    assert code == 2 and "Traceback" not in err, err
    assert err.strip().startswith("error: unknown robot 'nosuch'; known robots: ") and "crx10ia" in err
    assert "robot.toml" not in err and len(err.strip().splitlines()) == 1


def test_a_batch_larger_than_memory_is_refused_before_allocating(capsys, monkeypatch):
    from conftest import run_main
    from tscli.bench import collision_bench
    from tscli.train import trainer

    monkeypatch.setattr(trainer, "_available_memory", lambda: 2**30)
    monkeypatch.setattr(collision_bench, "random_scenes", lambda *a, **k: pytest.fail("allocated the batch"))
    code, out, err = run_main(capsys, monkeypatch, "bench", "collision", "--batch", "1000000000", "--threads", "1")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--batch 1000000000 with --obstacles 8 needs ~" in err and "this machine has 1.0 GiB available" in err
    assert "fix: lower --batch" in err
    collision_bench.check_batch_memory(1024, 8)  # a batch that fits the same memory passes the check
