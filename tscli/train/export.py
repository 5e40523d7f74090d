"""Export the trained policy: TorchScript and ONNX (dynamic batch axis), checked against each other.

The exported module maps observations (B, D) to the deterministic action (B, 6) — the mean of
the Gaussian policy, with rsl-rl's observation normalizer folded in. `policy.json` records what
a user of the export needs: observation width and term names, action meaning, robots trained on.
"""

from __future__ import annotations

import inspect
import warnings
from pathlib import Path

import numpy as np
import torch

from tscli.env.observations import observed_obstacle_count
from tscli.errors import TaskspaceError
from tscli.train.run_folder import EXPORT_DIR, write_json

POLICY_TS = "policy.pt"
POLICY_ONNX = "policy.onnx"
POLICY_JSON = "policy.json"
ONNX_TOLERANCE = 1e-5


def export_policy(runner, env, run_dir: Path) -> dict:
    """Write export/policy.pt, export/policy.onnx and export/policy.json; return policy.json's content."""
    out = run_dir / EXPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    policy = runner.alg.get_policy()
    obs_dim = int(env.get_observations()["policy"].shape[1])

    scripted = torch.jit.script(policy.as_jit().to("cpu").eval())
    tmp_ts = out / f".{POLICY_TS}.tmp"
    scripted.save(str(tmp_ts))
    tmp_ts.replace(out / POLICY_TS)

    # rsl-rl 5.0-5.4 take as_onnx(verbose=...), 5.5 takes no arguments
    as_onnx = policy.as_onnx
    onnx_model = (as_onnx(verbose=False) if "verbose" in inspect.signature(as_onnx).parameters else as_onnx())
    onnx_model = onnx_model.to("cpu").eval()
    tmp_onnx = out / f".{POLICY_ONNX}.tmp"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(onnx_model, (torch.zeros(1, obs_dim),), str(tmp_onnx), input_names=["obs"],
                          output_names=["actions"], dynamic_axes={"obs": {0: "batch"}, "actions": {0: "batch"}},
                          opset_version=18, dynamo=False)
    tmp_onnx.replace(out / POLICY_ONNX)

    max_diff = check_onnx_matches(out / POLICY_TS, out / POLICY_ONNX, obs_dim)
    meta = {
        "observation_dim": obs_dim,
        "action_dim": env.num_actions,
        "observation_terms": [name for name, _ in env.observation.terms],
        "actions": ["dx", "dy", "dz", "droll", "dpitch", "dyaw"],
        "robots_trained": [r.pack.id for r in env.robots],
        "onnx_vs_torchscript_max_abs_diff": max_diff,
        "obstacle_observations": observed_obstacle_count(env.cfg.observations),
    }
    write_json(out / POLICY_JSON, meta)
    return meta


def check_onnx_matches(ts_path: Path, onnx_path: Path, obs_dim: int, batch: int = 64, seed: int = 0) -> float:
    """Max |ONNX − TorchScript| on random inputs at two batch sizes; raise if above 1e-5."""
    import onnxruntime as ort

    scripted = torch.jit.load(str(ts_path))
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    g = torch.Generator().manual_seed(seed)
    worst = 0.0
    for b in (1, batch):
        x = torch.randn(b, obs_dim, generator=g)
        with torch.no_grad():
            ref = scripted(x).numpy()
        got = session.run(None, {"obs": x.numpy()})[0]
        worst = max(worst, float(np.abs(ref - got).max()))
    if worst > ONNX_TOLERANCE:
        raise TaskspaceError(f"{onnx_path}: ONNX export differs from TorchScript by {worst:.2e} (> {ONNX_TOLERANCE})")
    return worst
