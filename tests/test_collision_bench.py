"""`bench collision` returns the documented keys and agrees with FCL (small run, not timed)."""

import json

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
