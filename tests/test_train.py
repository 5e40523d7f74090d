"""Training: a tiny run writes a complete run folder, learns, and resumes exactly."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from tscli.env.terms import DEFAULT_OBSERVATIONS
from tscli.env.reach_env import ReachEnv
from tscli.recipe.load import recipe_from_dict
from tscli.robots.registry import discover
from tscli.train.run_folder import CHECKPOINT_DIR, LATEST_CHECKPOINT
from tscli.train.trainer import train_run


def tiny_recipe(tmp_path, total_steps: int, seed: int = 0):
    raw = {
        "run": {"name": "tiny", "seed": seed, "output_dir": str(tmp_path), "torch_threads": 1},
        "env": {"num_envs": 48, "robots": ["lrmate200id4s"], "episode_length": 40,
                "obstacles": {"max_count": 0}, "targets": {"pool_size": 256, "min_distance": 0.1}},
        "phases": [{"name": "fine", "max_translation_m": 0.05, "max_rotation_deg": 10.0, "until_step": total_steps}],
        # the default observation without obstacles (the scenes have none)
        "observations": {name: {} for name in DEFAULT_OBSERVATIONS if name != "nearest_obstacles"},
        "ppo": {"num_steps_per_env": 16, "num_mini_batches": 4, "num_learning_epochs": 4, "learning_rate": 1e-3,
                "actor_hidden_dims": [64, 64], "critic_hidden_dims": [64, 64], "save_interval": 5,
                "init_noise_std": 0.5},
    }
    return recipe_from_dict(raw, source="<tiny>")


def final_distance(policy, seed: int = 123, steps: int = 80) -> float:
    """Mean final distance of a deterministic policy on fresh scenes (seeded)."""
    recipe = tiny_recipe("unused", 10_000)  # only its env settings are used
    recipe.env.seed = seed
    recipe.env.num_envs = 60
    env = ReachEnv(recipe.env, [discover().get("lrmate200id4s")])
    obs = env.get_observations()
    with torch.no_grad():
        for _ in range(steps):
            obs, *_ = env.step(policy(obs["policy"]))
    s = env.metrics.summary()["lrmate200id4s"]
    return s["final_distance_m"], s["success_rate"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("runs")
    recipe = tiny_recipe(tmp, total_steps=48 * 16 * 30)
    return train_run(recipe, name="tiny")


def test_tiny_run_writes_complete_run_folder(tiny_run):
    run = tiny_run.run_dir
    for rel in ("recipe.toml", "run.json", "metrics.jsonl", "checkpoints/latest.pt", "export/policy.pt",
                "export/policy.onnx", "export/policy.json"):
        assert (run / rel).is_file(), rel
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and info["seed"] == 0 and info["versions"]["torch"]
    lines = (run / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == tiny_run.iterations == 30
    rec = json.loads(lines[-1])
    for key in ("steps", "reward", "episode_length", "success_rate", "final_distance_m", "final_angle_deg",
                "collision_rate", "self_collision_rate", "ik_failure_rate", "workspace_violation_rate", "fps",
                "robots"):
        assert key in rec
    meta = json.loads((run / "export/policy.json").read_text())
    assert meta["onnx_vs_torchscript_max_abs_diff"] <= 1e-5


def test_onnx_has_dynamic_batch(tiny_run):
    import numpy as np
    import onnxruntime as ort

    session = ort.InferenceSession(str(tiny_run.run_dir / "export/policy.onnx"), providers=["CPUExecutionProvider"])
    dim = json.loads((tiny_run.run_dir / "export/policy.json").read_text())["observation_dim"]
    for batch in (1, 7, 33):
        out = session.run(None, {"obs": np.zeros((batch, dim), dtype=np.float32)})[0]
        assert out.shape == (batch, 6)


def test_trained_policy_beats_untrained(tiny_run):
    trained = torch.jit.load(str(tiny_run.run_dir / "export/policy.pt"))
    torch.manual_seed(0)
    dim = json.loads((tiny_run.run_dir / "export/policy.json").read_text())["observation_dim"]
    untrained = torch.nn.Sequential(torch.nn.Linear(dim, 64), torch.nn.ELU(), torch.nn.Linear(64, 6))
    d_trained, s_trained = final_distance(trained)
    d_untrained, s_untrained = final_distance(untrained)
    assert d_trained < 0.7 * d_untrained or s_trained > s_untrained + 0.2, (d_trained, d_untrained, s_trained)


def test_interrupt_and_resume_equals_straight_run(tmp_path):
    total = 48 * 16 * 4
    straight = train_run(tiny_recipe(tmp_path / "a", total), name="straight")

    calls = {"n": 0}

    def interrupt_after_two(progress):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    first = train_run(tiny_recipe(tmp_path / "b", total), name="split", on_progress=interrupt_after_two)
    assert first.interrupted and first.iterations == 2
    assert json.loads((first.run_dir / "run.json").read_text())["status"] == "interrupted"
    resumed = train_run(tiny_recipe(tmp_path / "b", total), resume=first.run_dir)
    assert resumed.iterations == 4
    a = torch.load(straight.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT, weights_only=False)
    b = torch.load(resumed.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT, weights_only=False)
    for key in ("actor_state_dict", "critic_state_dict"):
        for name, tensor in a[key].items():
            assert torch.equal(tensor, b[key][name]), (key, name)


def _swallowed_sigint() -> None:
    """A real SIGINT that lands in code catching BaseException (as trimesh's imports do)."""
    import signal

    try:
        signal.raise_signal(signal.SIGINT)
    except BaseException:
        pass


def test_a_sigint_swallowed_during_an_iteration_stops_the_run_at_its_end(tmp_path, monkeypatch, default_sigint):
    real_step = ReachEnv.step
    calls = {"n": 0}

    def step(self, actions):
        calls["n"] += 1
        if calls["n"] == 16 + 5:  # in the second iteration's rollout (16 steps per env an iteration)
            _swallowed_sigint()
        return real_step(self, actions)

    monkeypatch.setattr(ReachEnv, "step", step)
    result = train_run(tiny_recipe(tmp_path, 48 * 16 * 4), name="swallowed")
    assert result.interrupted and result.iterations == 2
    info = json.loads((result.run_dir / "run.json").read_text())
    assert info["status"] == "interrupted" and info["iterations"] == 2
    state = torch.load(result.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT, weights_only=False)
    assert state["infos"]["taskspace"]["iteration"] == 2


def test_a_sigint_swallowed_during_the_export_leaves_the_run_to_resume(tmp_path, monkeypatch, default_sigint):
    from tscli.train import trainer

    real_export = trainer.export_policy

    def export(*args, **kwargs):
        _swallowed_sigint()
        return real_export(*args, **kwargs)

    monkeypatch.setattr(trainer, "export_policy", export)
    with pytest.raises(KeyboardInterrupt):
        train_run(tiny_recipe(tmp_path, 48 * 16 * 2), name="swallowed")
    (run,) = tmp_path.glob("swallowed-*")
    assert json.loads((run / "run.json").read_text())["status"] == "running"
    monkeypatch.setattr(trainer, "export_policy", real_export)
    resumed = train_run(tiny_recipe(tmp_path, 48 * 16 * 2), resume=run)
    assert resumed.iterations == 2 and not resumed.interrupted and resumed.final_metrics
    assert json.loads((run / "run.json").read_text())["status"] == "finished"


def test_linear_schedule_decays_to_the_final_rate():
    from tscli.recipe.load import recipe_from_dict
    from tscli.train.trainer import scheduled_learning_rate

    recipe = recipe_from_dict({"ppo": {"schedule": "linear", "learning_rate": 1e-3, "final_learning_rate": 1e-4}},
                              "<test>")
    n = recipe.num_iterations
    rates = [scheduled_learning_rate(recipe, i) for i in range(n)]
    assert rates[0] == pytest.approx(1e-3) and rates[-1] == pytest.approx(1e-4)
    assert all(a > b for a, b in zip(rates, rates[1:]))
    fixed = recipe_from_dict({"ppo": {"schedule": "fixed"}}, "<test>")
    assert scheduled_learning_rate(fixed, 3) is None


def _copy_run(run_dir, tmp_path):
    import shutil

    return Path(shutil.copytree(run_dir, tmp_path / run_dir.name))


def _snapshot_bytes(folder) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _resume_cli(capsys, monkeypatch, run_dir) -> tuple[int, str, str]:
    from conftest import run_main

    return run_main(capsys, monkeypatch, "train", "--resume", run_dir)


def test_resume_of_a_finished_run_is_refused_and_changes_nothing(tiny_run, tmp_path, capsys, monkeypatch):
    run = _copy_run(tiny_run.run_dir, tmp_path)
    before = _snapshot_bytes(run)
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    assert code == 2 and "finished at 23,040 steps; nothing to resume; fix: " in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert _snapshot_bytes(run) == before


def test_resume_of_a_run_killed_in_its_export_finishes_it_with_its_final_metrics(tmp_path, capsys, monkeypatch):
    """Killed after its last checkpoint, during the export (run.json still "running"): --resume
    exports it, with the final metrics of its last iteration, and its bar shows the run's end."""
    from tscli.cli import train_cmd
    from tscli.train import trainer

    total = 48 * 16 * 4
    straight = train_run(tiny_recipe(tmp_path / "a", total), name="straight")
    real_export = trainer.export_policy

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # stands for the SIGKILL: nothing after the export's start runs

    monkeypatch.setattr(trainer, "export_policy", killed)
    with pytest.raises(KeyboardInterrupt):
        train_run(tiny_recipe(tmp_path / "b", total), name="killed")
    monkeypatch.setattr(trainer, "export_policy", real_export)
    (run,) = (tmp_path / "b").glob("killed-*")
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "running" and "final_metrics" not in info and not (run / "export").exists()

    monkeypatch.setattr(train_cmd.console, "width", 200)
    code, out, err = _resume_cli(capsys, monkeypatch, run)
    assert code == 0, err
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and (run / "export/policy.onnx").is_file()
    assert info["final_metrics"] and info["final_metrics"] == straight.final_metrics
    assert "3,072/3,072 steps" in out and " it 4 " in out and "0/3,072" not in out, out
    assert "last iteration: success" in out, out


def test_resume_of_the_published_best_run_is_refused(tmp_path, capsys, monkeypatch):
    run = _copy_run(Path(__file__).resolve().parents[1] / "docs/results/best", tmp_path)
    before = _snapshot_bytes(run)
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    assert code == 2 and "nothing to resume" in err and _snapshot_bytes(run) == before


def _interrupted_run(tmp_path, iterations: int = 2):
    calls = {"n": 0}

    def interrupt(progress):
        calls["n"] += 1
        if calls["n"] == iterations:
            raise KeyboardInterrupt

    return train_run(tiny_recipe(tmp_path, 48 * 16 * 4), name="split", on_progress=interrupt)


@pytest.mark.parametrize("old,new,named", [
    ("actor_hidden_dims = [64, 64]", "actor_hidden_dims = [32, 32]", "ppo.actor_hidden_dims: [64, 64] → [32, 32]"),
    ("learning_rate = 0.001", "learning_rate = 0.0003", "ppo.learning_rate: 0.001 → 0.0003"),
])
def test_resume_refuses_a_recipe_changed_since_the_checkpoint(tmp_path, capsys, monkeypatch, old, new, named):
    run = _interrupted_run(tmp_path).run_dir
    recipe = run / "recipe.toml"
    assert old in recipe.read_text()
    recipe.write_text(recipe.read_text().replace(old, new))
    before = _snapshot_bytes(run)
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    assert code == 2 and named in err and "differs from the recipe its checkpoint was trained with" in err, err
    assert len(err.strip().splitlines()) == 1 and _snapshot_bytes(run) == before


def test_resume_of_a_checkpoint_without_its_recipe_names_the_network_keys(tmp_path, capsys, monkeypatch):
    run = _interrupted_run(tmp_path).run_dir
    latest = run / CHECKPOINT_DIR / LATEST_CHECKPOINT
    state = torch.load(latest, weights_only=False)
    del state["infos"]["taskspace"]["recipe"]  # as checkpoints written before recipes were stored
    torch.save(state, latest)
    recipe = run / "recipe.toml"
    recipe.write_text(recipe.read_text().replace("critic_hidden_dims = [64, 64]", "critic_hidden_dims = [64, 32]"))
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    assert code == 2 and "networks do not fit this recipe" in err and "ppo.critic_hidden_dims" in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_resume_may_rename_the_run(tmp_path):
    run = _interrupted_run(tmp_path).run_dir
    recipe = run / "recipe.toml"
    recipe.write_text(recipe.read_text().replace('name = "tiny"', 'name = "renamed"'))
    assert train_run(tiny_recipe(tmp_path, 48 * 16 * 4), resume=run).iterations == 4


def test_a_damaged_latest_checkpoint_names_the_last_good_one(tmp_path, capsys, monkeypatch):
    run = _interrupted_run(tmp_path, iterations=3).run_dir  # save_interval 5: only latest.pt
    latest = run / CHECKPOINT_DIR / LATEST_CHECKPOINT
    latest.write_bytes(latest.read_bytes()[:1000])
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    assert code == 2 and f"{latest}: not a readable checkpoint" in err and "Traceback" not in err, err


@pytest.fixture(scope="module")
def paused_at_ten(tmp_path_factory):
    """A run paused after 10 of 12 iterations: checkpoints model_5.pt, model_10.pt and latest.pt."""
    tmp = tmp_path_factory.mktemp("paused")
    return train_run(tiny_recipe(tmp, 48 * 16 * 12), name="paused", max_iterations=10).run_dir


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:1000])


def test_resume_when_no_checkpoint_is_readable_says_so(paused_at_ten, tmp_path, capsys, monkeypatch):
    run = _copy_run(paused_at_ten, tmp_path)
    folder = run / CHECKPOINT_DIR
    assert sorted(p.name for p in folder.iterdir()) == ["latest.pt", "model_10.pt", "model_5.pt"]
    for path in folder.iterdir():
        _truncate(path)
    before = _snapshot_bytes(run)
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    line = " ".join(err.split())  # rich wraps long lines
    assert code == 2 and "Traceback" not in err, err
    assert f"{folder / 'latest.pt'}: not a readable checkpoint" in line and "nor are model_10.pt, model_5.pt" in line
    assert (f"fix: no checkpoint of this run is readable, so it cannot be continued; start it again: "
            f"taskspace train {run / 'recipe.toml'}") in line and "cp " not in line, line
    assert _snapshot_bytes(run) == before


def test_resume_with_damaged_newest_checkpoints_names_the_newest_readable_one(paused_at_ten, tmp_path, capsys,
                                                                              monkeypatch):
    run = _copy_run(paused_at_ten, tmp_path)
    folder = run / CHECKPOINT_DIR
    _truncate(folder / "latest.pt")
    _truncate(folder / "model_10.pt")
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    line = " ".join(err.split())
    assert code == 2 and "nor is model_10.pt" in line, err
    fix = (f"fix: remove the damaged files (rm {folder / 'latest.pt'} {folder / 'model_10.pt'}); the run then "
           "resumes from model_5.pt (iteration 5)")
    assert fix in line, line
    # the fix, followed, resumes from there and finishes the run
    (folder / "latest.pt").unlink()
    (folder / "model_10.pt").unlink()
    resumed = train_run(tiny_recipe(tmp_path, 48 * 16 * 12), resume=run)
    assert resumed.iterations == 12 and not resumed.interrupted
    lines = (run / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["iteration"] for line in lines] == list(range(1, 13))


def test_resume_with_a_damaged_newer_numbered_checkpoint_is_refused(paused_at_ten, tmp_path, capsys, monkeypatch):
    """latest.pt is readable, model_12.pt (newer) is not: it is named, not skipped."""
    run = _copy_run(paused_at_ten, tmp_path)
    folder = run / CHECKPOINT_DIR
    (folder / "model_12.pt").write_bytes(b"not a checkpoint")
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    line = " ".join(err.split())
    assert code == 2 and f"{folder / 'model_12.pt'}: not a readable checkpoint" in line, err
    assert f"(rm {folder / 'model_12.pt'}); the run then resumes from latest.pt (iteration 10)" in line, line


def test_resume_with_a_damaged_run_json_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    run = _interrupted_run(tmp_path).run_dir
    (run / "run.json").write_text('{"status": "inter')
    before = _snapshot_bytes(run)
    code, _, err = _resume_cli(capsys, monkeypatch, run)
    assert code == 2 and "run.json: unreadable" in err and len(err.strip().splitlines()) == 1, err
    assert _snapshot_bytes(run) == before


def test_cuda_on_a_cpu_only_torch_is_refused_before_a_run_folder_exists(tmp_path, capsys, monkeypatch):
    from conftest import run_main

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA: the run would train")
    out = tmp_path / "runs"
    code, _, err = run_main(capsys, monkeypatch, "train", Path(__file__).resolve().parents[1] / "recipes/quickstart.toml",
                            "--set", "run.device=cuda", "--set", f"run.output_dir={json.dumps(str(out))}")
    assert code == 2 and "run.device = 'cuda'" in err and "no usable CUDA device" in err, err
    assert not out.exists()


def test_an_env_batch_larger_than_memory_is_refused_before_allocating(tmp_path, monkeypatch):
    from tscli.errors import TaskspaceError
    from tscli.train import trainer

    recipe = tiny_recipe(tmp_path / "runs", 48 * 16 * 4)
    monkeypatch.setattr(trainer, "_available_memory", lambda: 2**30)
    recipe.env.num_envs = 100_000
    with pytest.raises(TaskspaceError, match=r"env.num_envs = 100000 .* needs ~[\d.]+ GiB, and this machine has 1.0 GiB"):
        train_run(recipe)
    assert not (tmp_path / "runs").exists()


def test_an_unknown_robot_at_train_time_names_the_recipe_and_key(tmp_path):
    from tscli.errors import TaskspaceError

    recipe = tiny_recipe(tmp_path / "runs", 48 * 16 * 4)
    recipe.env.robots = ["no_such_robot"]
    with pytest.raises(TaskspaceError, match=r"^recipe\.toml: env\.robots: .*no_such_robot"):
        train_run(recipe, recipe_path=Path("recipe.toml"))
    assert not (tmp_path / "runs").exists()


def test_a_failure_during_training_marks_the_run_failed(tmp_path, monkeypatch):
    from tscli.env.reach_env import ReachEnv as Env

    def broken_step(self, actions):
        raise FloatingPointError("simulated")

    monkeypatch.setattr(Env, "step", broken_step)
    with pytest.raises(FloatingPointError):
        train_run(tiny_recipe(tmp_path, 48 * 16 * 4), name="broken")
    (run,) = tmp_path.glob("broken-*")
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "failed" and "simulated" in info["error"]


def test_the_loop_is_rsl_rls_learn(tmp_path, monkeypatch):
    from rsl_rl.runners import OnPolicyRunner

    calls = []
    real_learn = OnPolicyRunner.learn

    def counting_learn(self, num_learning_iterations, *args, **kwargs):
        calls.append((self.current_learning_iteration, num_learning_iterations))
        return real_learn(self, num_learning_iterations, *args, **kwargs)

    monkeypatch.setattr(OnPolicyRunner, "learn", counting_learn)
    recipe = tiny_recipe(tmp_path, 48 * 16 * 4)
    first = train_run(recipe, name="split", max_iterations=3)
    assert first.iterations == 3 and json.loads((first.run_dir / "run.json").read_text())["status"] == "paused"
    assert train_run(tiny_recipe(tmp_path, 48 * 16 * 4), resume=first.run_dir).iterations == 4
    assert calls == [(0, 3), (3, 1)]
    lines = (first.run_dir / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["iteration"] for line in lines] == [1, 2, 3, 4]
    checkpoints = sorted(p.name for p in (first.run_dir / CHECKPOINT_DIR).iterdir())
    assert checkpoints == ["latest.pt", "model_3.pt", "model_4.pt"]  # 1-based, at the end of each call
    assert not list((first.run_dir / "tensorboard").glob("*.pt"))  # rsl-rl's own save points write nothing


def test_nan_rewards_stop_the_run_with_rsl_rls_check(tmp_path, monkeypatch):
    from tscli.env.reach_env import ReachEnv as Env

    real_step = Env.step

    def nan_step(self, actions):
        obs, rewards, dones, extras = real_step(self, actions)
        return obs, torch.full_like(rewards, float("nan")), dones, extras

    monkeypatch.setattr(Env, "step", nan_step)
    with pytest.raises(ValueError, match="rewards returned by the environment contain NaN"):
        train_run(tiny_recipe(tmp_path, 48 * 16 * 4), name="nan")
    (run,) = tmp_path.glob("nan-*")
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "failed" and "contain NaN" in info["error"]


def test_init_checkpoint_starts_from_the_trained_policy(tiny_run, tmp_path):
    """A run with run.init_checkpoint starts from that checkpoint's actor (its first iteration's
    deterministic policy is the trained one, far better than a fresh network) and trains on."""
    checkpoint = tiny_run.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT
    recipe = tiny_recipe(tmp_path, total_steps=48 * 16 * 1)
    recipe.run.init_checkpoint = str(checkpoint)
    tuned = train_run(recipe, name="tuned")
    assert tuned.iterations == 1
    before = torch.load(checkpoint, weights_only=False)["actor_state_dict"]
    after = torch.load(tuned.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT, weights_only=False)["actor_state_dict"]
    # one PPO iteration moves the weights a little, never back to a fresh initialisation
    for key in ("mlp.0.weight", "mlp.4.weight"):
        assert not torch.equal(before[key], after[key])
        assert (after[key] - before[key]).abs().max() < 0.1 * before[key].abs().max()
    d_tuned, _ = final_distance(torch.jit.load(str(tuned.run_dir / "export/policy.pt")))
    d_trained, _ = final_distance(torch.jit.load(str(tiny_run.run_dir / "export/policy.pt")))
    assert d_tuned < 1.3 * d_trained
    assert f'init_checkpoint = "{checkpoint}"' in (tuned.run_dir / "recipe.toml").read_text()


@pytest.mark.parametrize("case", ["missing", "not_a_checkpoint", "other_network"])
def test_init_checkpoint_errors_are_one_line_and_leave_no_run_folder(tiny_run, tmp_path, case):
    from tscli.errors import TaskspaceError

    recipe = tiny_recipe(tmp_path / "runs", total_steps=48 * 16 * 1)
    if case == "missing":
        recipe.run.init_checkpoint = str(tmp_path / "nope.pt")
        expected = "is not a file"
    elif case == "not_a_checkpoint":
        path = tmp_path / "export.pt"
        path.write_bytes((tiny_run.run_dir / "export/policy.pt").read_bytes())
        recipe.run.init_checkpoint = str(path)
        expected = "checkpoint"
    else:
        recipe.run.init_checkpoint = str(tiny_run.run_dir / CHECKPOINT_DIR / LATEST_CHECKPOINT)
        recipe.ppo.actor_hidden_dims = [32, 32]
        expected = "do not fit this recipe"
    with pytest.raises(TaskspaceError) as err:
        train_run(recipe, name="bad")
    message = str(err.value)
    assert "run.init_checkpoint" in message and expected in message and "fix:" in message
    assert "\n" not in message
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
