"""Evaluation of a trained task-space policy on any robot of the registry (`taskspace eval`).

    policy = load_run(run_dir)                   # tscli.policy: or load_checkpoint(path), choose_policy(...)
    doc = evaluate(policy, ["crx10ia", "ur5e"], EvalSettings(episodes=2000, seed=1000))
    write_eval_json(doc, "eval.json")            # refuses to overwrite without force=True

Metric definitions: `tscli.eval.metrics` and docs/eval-and-report.md. The names below are
imported on first use, so that `import tscli.eval.settings` (the CLI at start-up) does not pull
in torch, the env and PyBullet.
"""

from importlib import import_module

_EXPORTS = {
    "EvalError": "tscli.eval.errors",
    "robot_metrics": "tscli.eval.metrics", "summary_stats": "tscli.eval.metrics", "wilson_interval": "tscli.eval.metrics",
    "evaluate": "tscli.eval.results", "read_eval_json": "tscli.eval.results", "save_in_run": "tscli.eval.results",
    "write_eval_json": "tscli.eval.results",
    "RobotEval": "tscli.eval.runner", "evaluate_robot": "tscli.eval.runner",
    "EvalSettings": "tscli.eval.settings",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'tscli.eval' has no attribute {name!r}")
