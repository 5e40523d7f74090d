"""Evaluation of a trained task-space policy on any robot of the registry (`taskspace eval`).

    policy = load_run(run_dir)                   # or load_checkpoint(path), choose_policy(...)
    doc = evaluate(policy, ["crx10ia", "ur5e"], EvalSettings(episodes=2000, seed=1000))
    write_eval_json(doc, "eval.json")            # refuses to overwrite without force=True

Metric definitions: `tscli.eval.metrics` and docs/eval-and-report.md.
"""

from tscli.eval.errors import EvalError
from tscli.eval.metrics import robot_metrics, summary_stats, wilson_interval
from tscli.eval.policy import LoadedPolicy, check_run_folder, load_checkpoint, load_run
from tscli.eval.results import evaluate, read_eval_json, save_in_run, write_eval_json
from tscli.eval.runner import RobotEval, evaluate_robot
from tscli.eval.settings import EvalSettings
from tscli.eval.source import PolicyChoice, choose_policy, newest_run

__all__ = ["EvalError", "EvalSettings", "LoadedPolicy", "PolicyChoice", "RobotEval", "check_run_folder",
           "choose_policy", "evaluate", "evaluate_robot", "load_checkpoint", "load_run", "newest_run",
           "read_eval_json", "robot_metrics", "save_in_run", "summary_stats", "wilson_interval", "write_eval_json"]
