"""`taskspace sweep`: sweep files (bad ones too), a tiny sweep on a local Ray, interrupt and resume."""

from __future__ import annotations

import csv
import json
import os
import signal
from pathlib import Path

import pytest

from conftest import run_main
from tscli.sweep.spec import SweepError, grid, load_sweep, trial_recipes

ROOT = Path(__file__).resolve().parent.parent

TINY_SET = """
[set]
"env.num_envs" = 16
"env.robots" = ["crx10ia"]
"env.episode_length" = 20
"env.targets.pool_size" = 128
"ppo.num_steps_per_env" = 8
"ppo.num_mini_batches" = 2
"ppo.actor_hidden_dims" = [16, 16]
"ppo.critic_hidden_dims" = [16, 16]
"ppo.save_interval" = 1
phases = [{name = "a", max_translation_m = 0.1, max_rotation_deg = 20.0, until_step = 512}]
"""
"""Every trial: 4 iterations of 16 envs x 8 steps on the CRX, 20-step episodes."""


def write_sweep(folder: Path, body: str, name: str = "tiny.toml") -> Path:
    path = folder / name
    path.write_text(f'name = "tiny"\nrecipe = "{ROOT / "recipes" / "quickstart.toml"}"\n' + body)
    return path


# ---------------------------------------------------------------- sweep files

def test_grid_is_the_product_in_file_order(tmp_path):
    spec = load_sweep(write_sweep(tmp_path, TINY_SET + '[search]\n"ppo.learning_rate" = [3e-4, 1e-3]\n'
                                  '"run.seed" = [0, 1, 2]\n[eval]\nepisodes = 2\n'))
    trials = grid(spec)
    assert [t.values for t in trials[:4]] == [{"ppo.learning_rate": 3e-4, "run.seed": 0},
                                             {"ppo.learning_rate": 3e-4, "run.seed": 1},
                                             {"ppo.learning_rate": 3e-4, "run.seed": 2},
                                             {"ppo.learning_rate": 1e-3, "run.seed": 0}]
    assert len(trials) == 6 and trials[5].name == "trial005"
    assert trials[1].overrides[-2:] == ("ppo.learning_rate=0.0003", "run.seed=1")
    assert trials[1].overrides[0] == "env.num_envs=16"  # [set] first
    from tscli.recipe.load import read_recipe_document

    recipes = trial_recipes(spec, read_recipe_document(ROOT / "recipes" / "quickstart.toml"))
    assert [r.ppo.learning_rate for r in recipes] == [3e-4] * 3 + [1e-3] * 3
    assert [r.run.seed for r in recipes] == [0, 1, 2] * 2 and recipes[0].env.num_envs == 16
    assert spec.eval.metric == "success_rate" and spec.eval.mode == "max" and spec.eval.episodes == 2


@pytest.mark.parametrize("body, expected", [
    ('[search]\n"run.seed" = 3\n', ['search.run.seed: must be a non-empty list of values, got 3; fix: write e.g. "run.seed" = [3]']),
    ('[search]\n"run.seed" = [0, 0]\n', ["search.run.seed: lists a value twice ([0, 0]); fix: list each value once"]),
    ('serach = 1\n[search]\n"run.seed" = [0]\n', ["serach: unknown key; fix: did you mean 'search'?"]),
    ('[search]\n"run.seed" = [0]\n[eval]\nmetric = "sucess_rate"\n', ["eval.metric: 'sucess_rate' is not a per-robot eval figure; fix: did you mean 'success_rate'?"]),
    ('[search]\n"run.seed" = [0]\n[eval]\nepisodes = 0\nmode = "up"\n', ["eval.episodes: = 0 must be an integer from 1",
                                                                      "eval.mode: 'up' must be \"max\" or \"min\""]),
    ('[search]\n"run.seed" = [0]\n[resources]\ncpus_per_trial = 0\n', ["resources.cpus_per_trial: = 0 must be a number > 0"]),
    ('[search]\n"run.seed" = [0]\n[scheduler]\nkind = "hyperband"\n', ["scheduler.kind: 'hyperband' is not a scheduler"]),
    ('[set]\n"run.seed" = 1\n[search]\n"run.seed" = [0]\n', ["search.run.seed: is also in [set]"]),
    ("", ["search: missing; fix: add a [search] table"]),
])
def test_bad_sweep_files_get_one_line_per_problem(tmp_path, body, expected):
    path = write_sweep(tmp_path, body)
    with pytest.raises(SweepError) as err:
        load_sweep(path)
    lines = str(err.value).splitlines()
    assert lines[0].startswith(f"invalid sweep file {path}")
    for text in expected:
        assert any(line.startswith(f"{path}: ") and text in line for line in lines[1:]), (text, lines)
    assert len(lines) == 1 + len(expected)


def test_missing_recipe_and_not_toml(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('recipe = "nowhere.toml"\n[search]\n"run.seed" = [0]\n')
    with pytest.raises(SweepError, match=r"recipe: 'nowhere.toml' is not a file .*fix: name an existing recipe"):
        load_sweep(path)
    path.write_text("recipe = \n")
    with pytest.raises(SweepError, match="not valid TOML"):
        load_sweep(path)
    with pytest.raises(SweepError, match="sweep file not found"):
        load_sweep(tmp_path / "none.toml")


def test_every_trial_recipe_is_validated_before_anything_runs(tmp_path, capsys, monkeypatch):
    path = write_sweep(tmp_path, TINY_SET + '[search]\n"ppo.learning_rate" = [1e-3, -1.0]\n"ppo.gamma" = [0.99, 2.0]\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, "sweep", path)
    assert code == 2
    lines = [line for line in err.splitlines() if "trial" in line]
    # trials 001, 002 and 003 have a bad value; trial000 is fine
    assert any("trial001 (ppo.learning_rate=0.001, ppo.gamma=2.0)" in line and "ppo.gamma" in line for line in lines), err
    assert any("trial002 (ppo.learning_rate=-1.0, ppo.gamma=0.99)" in line and "ppo.learning_rate" in line
               for line in lines), err
    assert not any("trial000" in line for line in lines)
    assert not (tmp_path / "sweeps").exists()  # no sweep folder, no Ray


def test_unknown_robots_are_found_before_anything_runs(tmp_path, capsys, monkeypatch):
    path = write_sweep(tmp_path, TINY_SET + '[search]\n"run.seed" = [0]\n[eval]\nrobots = ["crx10ia", "nosuchbot"]\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, "sweep", path, "--dry-run")
    assert code == 2 and "eval.robots: unknown robot 'nosuchbot'" in err and "crx10ia" in err


def test_dry_run_lists_the_trials(tmp_path, capsys, monkeypatch):
    path = write_sweep(tmp_path, TINY_SET + '[search]\n"run.seed" = [0, 1]\n[eval]\nepisodes = 3\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, "sweep", path, "--dry-run")
    assert code == 0, err
    assert "valid" in out and "trial000" in out and "trial001" in out and "512" in out
    assert not (tmp_path / "sweeps").exists()


def test_dry_run_of_a_large_grid_counts_every_trial_and_lists_the_ends(tmp_path, capsys, monkeypatch):
    rates = ", ".join(f"{1e-4 * (1 + i):.4g}" for i in range(50))
    path = write_sweep(tmp_path, TINY_SET + f'[search]\n"ppo.learning_rate" = [{rates}]\n'
                                            f'"run.seed" = {list(range(20))}\n')
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COLUMNS", "200")
    code, out, err = run_main(capsys, monkeypatch, "sweep", path, "--dry-run")
    assert code == 0, err
    assert f"valid sweep {path}: 1,000 trials" in out and "sweep tiny: 1,000 trials of" in out
    assert "trial000" in out and "trial039" in out and "trial995" in out and "trial999" in out
    assert "… 955 more" in out and "trial040" not in out and "trial500" not in out
    assert not (tmp_path / "sweeps").exists()


def test_resume_refuses_a_folder_that_is_not_a_sweep(tmp_path, capsys, monkeypatch):
    code, _, err = run_main(capsys, monkeypatch, "sweep", "--resume", tmp_path)
    assert code == 2 and "not a sweep folder" in err


# ---------------------------------------------------------------- on Ray

ray = pytest.importorskip("ray")


def test_an_unreachable_cluster_leaves_no_sweep_folder(tmp_path, capsys, monkeypatch):
    """Before the module's local Ray starts (a running instance would be used whatever --address says)."""
    assert not ray.is_initialized()
    path = write_sweep(tmp_path, TINY_SET + '[search]\n"run.seed" = [0]\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, "sweep", path, "--address", "127.0.0.1:1")
    assert code == 2 and "--address 127.0.0.1:1: no Ray head answers there" in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "sweeps").exists()  # no sweep.json that a --resume would refuse


def _rows(sweep_dir: Path) -> list[dict]:
    with open(sweep_dir / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_tiny_sweep_writes_results_report_and_best(local_ray, tmp_path, capsys, monkeypatch):
    path = write_sweep(tmp_path, TINY_SET + '[search]\n"ppo.learning_rate" = [3e-4, 3e-3]\n'
                                            '[eval]\nrobots = ["crx10ia", "gofa5"]\nepisodes = 2\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, "sweep", path)
    assert code == 0, err
    (sweep_dir,) = (tmp_path / "sweeps").iterdir()
    rows = _rows(sweep_dir)
    assert [r["ppo.learning_rate"] for r in rows] == ["0.0003", "0.003"]
    assert [r["status"] for r in rows] == ["finished", "finished"]
    for r in rows:
        assert 0.0 <= float(r["success_rate"]) <= 1.0
        assert float(r["success_rate"]) == pytest.approx((float(r["success_crx10ia"]) + float(r["success_gofa5"])) / 2)
        run = sweep_dir / r["run_dir"]
        assert (run / "export" / "policy.pt").is_file() and (run / "eval" / "gofa5-seed1000-n2.json").is_file()
        assert json.loads((run / "run.json").read_text())["status"] == "finished"
    doc = json.loads((sweep_dir / "results.json").read_text())
    assert doc["metric"] == "success_rate" and len(doc["trials"]) == 2 and doc["best"]["run_dir"] in {r["run_dir"] for r in rows}
    report = (sweep_dir / "report.md").read_text()
    assert "| trial000 | 0.0003 |" in report and "report-figures/ppo.learning_rate.png" in report
    assert (sweep_dir / "report-figures" / "ppo.learning_rate.png").stat().st_size > 1000
    best = sweep_dir / "best"
    assert best.resolve() == (sweep_dir / doc["best"]["run_dir"]).resolve()
    from tscli.policy.loaded import load_run

    assert load_run(best).observation_dim  # usable by eval --run


def test_interrupted_sweep_resumes_only_the_missing_trials(local_ray, tmp_path):
    from tscli.sweep.results import write_results
    from tscli.sweep.trial import record_path
    from tscli.sweep.tune_run import load_plan, new_sweep_dir, prepare, resume_sweep, run_sweep

    path = write_sweep(tmp_path, TINY_SET + '[search]\n"run.seed" = [0, 1, 2]\n[eval]\nepisodes = 2\n'
                                            '[resources]\nmax_concurrent = 1\n')
    spec = load_sweep(path)
    plan = prepare(spec, new_sweep_dir(spec, tmp_path / "sweeps"))
    events = []

    def interrupt_after_first(kind, k, data):  # Ctrl-C once the first trial is done
        events.append((kind, k))
        if kind == "complete" and sum(1 for e in events if e[0] == "complete") == 1:
            os.kill(os.getpid(), signal.SIGINT)

    outcome = run_sweep(plan, on_event=interrupt_after_first)
    assert outcome.interrupted
    trials = grid(spec)
    done_first = [t for t in trials if record_path(plan.sweep_dir, t).is_file()]
    assert 1 <= len(done_first) < 3
    stamps = {t.name: record_path(plan.sweep_dir, t).stat().st_mtime_ns for t in done_first}
    partial = write_results(plan)
    assert sum(t["status"] == "finished" for t in partial["trials"]) == len(done_first)

    resumed = load_plan(Path(plan.sweep_dir), path)
    seen = []
    outcome = resume_sweep(resumed, on_event=lambda kind, k, data: seen.append((kind, k)))
    assert not outcome.interrupted
    doc = write_results(resumed)
    assert [t["status"] for t in doc["trials"]] == ["finished"] * 3
    for t in done_first:  # not run again
        assert record_path(plan.sweep_dir, t).stat().st_mtime_ns == stamps[t.name]
        assert not any(kind == "result" and k == t.index for kind, k in seen)
    for t in trials:  # one run folder per trial
        assert len(list((Path(plan.sweep_dir) / "runs").glob(f"{t.name}-*"))) == 1
    changed = write_sweep(tmp_path, TINY_SET + '[search]\n"run.seed" = [5]\n', name="other.toml")
    with pytest.raises(SweepError, match="differs from the sweep"):
        load_plan(Path(plan.sweep_dir), changed)


def test_asha_runs_every_trial_to_its_eval_unless_it_stops_it(tmp_path):
    """ASHA stops a trial that reaches max_t: max_t is one past the last iteration, so a trial that
    trained to its end still runs and reports its eval."""
    from tscli.recipe.load import read_recipe_document
    from tscli.sweep.trial import SweepPlan
    from tscli.sweep.tune_run import _tune_config

    path = write_sweep(tmp_path, TINY_SET + '[search]\n"run.seed" = [0, 1]\n[scheduler]\nkind = "asha"\n'
                                            'metric = "final_distance_m"\ngrace_period = 2\n')
    spec = load_sweep(path)
    assert spec.scheduler.mode == "min" and spec.scheduler.metric == "final_distance_m"
    scheduler = _tune_config(SweepPlan(spec, read_recipe_document(spec.recipe_path), str(tmp_path))).scheduler
    assert scheduler._max_t == 4 + 1 and scheduler._time_attr == "iteration"
    assert scheduler._metric == "train_final_distance_m" and scheduler._mode == "min"
