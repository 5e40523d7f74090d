"""Multi-process training through rsl-rl's torch.distributed path: 2 ranks on the CPU over gloo.

The GPU path (NCCL, one GPU per rank) is rsl-rl's own and needs GPUs; what runs without one is
checked here: rank / seed / device logic, and a real 2-rank torchrun job on the CPU.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch

from tscli.errors import TaskspaceError
from tscli.train.distributed import Ranks, rank_device, rank_seed, ranks_from_env

ROOT = Path(__file__).resolve().parent.parent


def test_ranks_seeds_and_devices():
    assert ranks_from_env({}) == Ranks(1, 0, 0) and not ranks_from_env({}).distributed
    r = ranks_from_env({"WORLD_SIZE": "4", "RANK": "3", "LOCAL_RANK": "1"})
    assert r.distributed and not r.main and (r.world_size, r.rank, r.local_rank) == (4, 3, 1)
    with pytest.raises(TaskspaceError, match="RANK=4.*torchrun"):
        ranks_from_env({"WORLD_SIZE": "4", "RANK": "4"})
    with pytest.raises(TaskspaceError, match="WORLD_SIZE='two' is not an integer"):
        ranks_from_env({"WORLD_SIZE": "two"})
    assert rank_seed(7, 0) == 7 and rank_seed(7, 3) == 10 and rank_seed(2**32 - 1, 1) == 0
    assert rank_device("cuda", r) == "cuda:1" and rank_device("cuda:0", r) == "cuda:1"
    assert rank_device("cpu", r) == "cpu" and rank_device("cuda:2", Ranks()) == "cuda:2"


HARNESS = textwrap.dedent('''
    """One torchrun rank: train the tiny recipe, then dump this rank's actor and env state to OUT/rank<r>.pt."""
    import os, sys
    import torch
    import tscli.train.trainer as trainer
    from tscli.recipe.load import load_recipe

    out, recipe_path = sys.argv[1], sys.argv[2]
    seen = {}

    class Recorded(trainer.TaskspaceRunner):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            seen["runner"] = self

    trainer.TaskspaceRunner = Recorded
    result = trainer.train_run(load_recipe(recipe_path), None, name="dist")
    runner = seen["runner"]
    torch.save({"actor": {k: v.clone() for k, v in runner.alg.actor.state_dict().items()},
                "start_q": runner.env.pools[0].start_q[:4].clone(), "target": runner.env.target.clone(),
                "env_seed": runner.env.cfg.seed, "run_dir": str(result.run_dir) if result.run_dir else None,
                "device": runner.device, "world": runner.gpu_world_size},
               os.path.join(out, f"rank{os.environ['RANK']}.pt"))
''')


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_rank_cpu_job_averages_gradients_and_rank0_alone_writes(tmp_path):
    runs = tmp_path / "runs"
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(textwrap.dedent(f'''
        extends = "{ROOT / "recipes" / "quickstart.toml"}"
        [run]
        output_dir = "{runs}"
        [env]
        num_envs = 12
        robots = ["crx10ia"]
        episode_length = 20
        [env.targets]
        pool_size = 64
        [ppo]
        num_steps_per_env = 8
        num_mini_batches = 2
        actor_hidden_dims = [16, 16]
        critic_hidden_dims = [16, 16]
        save_interval = 1
        [[phases]]
        name = "a"
        max_translation_m = 0.1
        max_rotation_deg = 20.0
        until_step = 288
    '''))
    harness = tmp_path / "harness.py"
    harness.write_text(HARNESS)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_addr", "127.0.0.1",
           "--master_port", str(_free_port()), str(harness), str(tmp_path), str(recipe)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    r0, r1 = (torch.load(tmp_path / f"rank{r}.pt", weights_only=False) for r in (0, 1))
    assert r0["world"] == r1["world"] == 2 and r0["device"] == r1["device"] == "cpu"
    # one optimizer on averaged gradients: the ranks end with the same networks ...
    for key in r0["actor"]:
        assert torch.equal(r0["actor"][key], r1["actor"][key]), key
    # ... trained on different scenes (run.seed + rank)
    assert (r0["env_seed"], r1["env_seed"]) == (0, 1)
    assert not torch.equal(r0["start_q"], r1["start_q"]) and not torch.equal(r0["target"], r1["target"])
    # rank 0 alone wrote a run folder, in the usual format
    assert r1["run_dir"] is None
    (run,) = runs.iterdir()
    assert str(run) == r0["run_dir"]
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and info["world_size"] == 2 and info["rank_seeds"] == [0, 1]
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 3
    ckpt = torch.load(run / "checkpoints" / "latest.pt", weights_only=False)
    assert ckpt["iter"] == 3 and "env" in ckpt["infos"]["taskspace"]
    from tscli.policy.loaded import load_checkpoint, load_run

    exported = load_run(run)
    obs = torch.randn(5, exported.observation_dim)
    assert torch.allclose(exported.act(obs), load_checkpoint(run / "checkpoints" / "latest.pt").act(obs), atol=1e-6)
