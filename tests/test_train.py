"""Training: a tiny run writes a complete run folder, learns, and resumes exactly."""

from __future__ import annotations

import json

import pytest
import torch

from tscli.env.reach_env import ReachEnv
from tscli.recipe.load import recipe_from_dict
from tscli.robots.registry import discover
from tscli.train.run_folder import CHECKPOINT_DIR, LATEST_CHECKPOINT
from tscli.train.trainer import train_run


def tiny_recipe(tmp_path, total_steps: int, seed: int = 0):
    raw = {
        "run": {"name": "tiny", "seed": seed, "output_dir": str(tmp_path), "torch_threads": 1},
        "env": {"num_envs": 48, "robots": ["lrmate200id4s"], "episode_length": 40, "obstacle_observations": 0,
                "obstacles": {"max_count": 0}, "targets": {"pool_size": 256, "min_distance": 0.1}},
        "phases": [{"name": "fine", "max_translation_m": 0.05, "max_rotation_deg": 10.0, "until_step": total_steps}],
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
