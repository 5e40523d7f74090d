"""The evaluation of several robots as one JSON document, and where it is written.

Schema (`SCHEMA`): {"schema", "policy", "policy_kind", "run", "recipe", "overrides", "seed",
"episodes", "created", "timing": {robot: {"wall_time_s", "env_steps"}}, "robots": {robot:
{metrics (tscli.eval.metrics.robot_metrics) ..., "episodes_detail": {field: [N values]},
"trajectories": [EpisodeTrajectory.to_json(), ...]}}}. Everything except "created" and
"timing" is a deterministic function of the policy, recipe, seed and episodes.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import torch

from tscli.eval.errors import EvalError
from tscli.output_paths import check_output_file
from tscli.policy.loaded import LoadedPolicy
from tscli.policy.recipe import eval_recipe
from tscli.eval.runner import DETAIL_FIELDS, RobotEval, evaluate_robot
from tscli.json_text import dumps, finite_or_none
from tscli.eval.settings import EvalSettings
from tscli.recipe.schema import Recipe
from tscli.robots.registry import Registry, discover
from tscli.train.run_folder import atomic_write_text

SCHEMA = "taskspace-eval/1"
EVAL_DIR = "eval"
"""Sub-folder of a run folder holding eval JSON files."""

RobotStart = Callable[[str], None]


def robot_json(result: RobotEval) -> dict:
    """The JSON entry of one robot: its metrics, per-episode details and recorded trajectories."""
    detail = {k: np.round(result.log[k], 6).tolist() for k in DETAIL_FIELDS if k in result.log}
    detail["env_index"] = result.env_index.astype(int).tolist()
    detail["episode_index"] = result.episode_index.astype(int).tolist()
    return {**result.metrics, "episodes_detail": detail, "trajectories": [t.to_json() for t in result.trajectories]}


def evaluate(policy: LoadedPolicy, robot_ids: Iterable[str], settings: EvalSettings, registry: Registry | None = None,
             on_robot: RobotStart | None = None, on_progress=None, on_result=None, recipe: Recipe | None = None,
             workers: int = 1, address: str | None = None, robot_paths: Iterable[str] = ()) -> dict:
    """Evaluate `policy` on each robot; return the eval JSON document (see the module docstring).

    With `workers` > 1 or an `address`, the robots' chunks run as Ray tasks
    (`tscli.eval.sharded`: a local instance with `workers` CPUs, or the cluster at `address`);
    the document is the same as in one process, apart from "created" and "timing".

    Args:
        on_robot: called with the robot id before each robot (on Ray: for every robot at the start).
        on_progress: (robot id, episodes done, episodes wanted), during each robot.
        on_result: called with each `RobotEval` when it is done.
        recipe: `eval_recipe(policy.recipe_path, settings.overrides)` when the caller has it already.
        robot_paths: pack folders the Ray workers search (`tscli.cluster.worker_robot_paths`).
    """
    registry = registry if registry is not None else discover()
    recipe = recipe if recipe is not None else eval_recipe(policy.recipe_path, settings.overrides)
    recipe_label = str(policy.recipe_path) if policy.recipe_path else "<recipe defaults>"
    robot_ids = list(robot_ids)
    packs = [registry.get(robot_id) for robot_id in robot_ids]
    doc = {"schema": SCHEMA, "policy": str(policy.source), "policy_kind": policy.kind,
           "run": str(policy.run_dir) if policy.run_dir else None, "recipe": recipe_label,
           "overrides": list(settings.overrides), "seed": settings.seed, "episodes": settings.episodes,
           "robots_trained": list(policy.robots_trained),
           "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "timing": {}, "robots": {}}
    if workers > 1 or address:
        from tscli.eval.sharded import evaluate_on_ray

        results = evaluate_on_ray(policy, recipe, robot_ids, settings, recipe_label, workers, address,
                                  list(robot_paths), on_robot, on_progress, on_result)
        for result in results:
            doc["robots"][result.robot_id] = robot_json(result)
            doc["timing"][result.robot_id] = {"wall_time_s": result.wall_time_s, "env_steps": result.env_steps}
        return finite_or_none(doc)
    threads = settings.torch_threads or recipe.run.torch_threads
    previous_threads = torch.get_num_threads()
    if threads > 0:
        torch.set_num_threads(threads)
    try:
        for robot_id, pack in zip(robot_ids, packs):
            if on_robot:
                on_robot(robot_id)
            progress = (lambda done, total, rid=robot_id: on_progress(rid, done, total)) if on_progress else None
            result = evaluate_robot(policy, recipe, pack, settings, recipe_label, progress)
            doc["robots"][robot_id] = robot_json(result)
            doc["timing"][robot_id] = {"wall_time_s": result.wall_time_s, "env_steps": result.env_steps}
            if on_result:
                on_result(result)
    finally:
        torch.set_num_threads(previous_threads)
    return finite_or_none(doc)


def setting_keys(key: str) -> set[str]:
    """The `--set` path of an `[eval]` key."""
    return {f"eval.{key}"}


def eval_file_name(robot_id: str, seed: int, episodes: int, tolerance: tuple[float, float] | None = None,
                   safety_filter: bool | None = None, handover: int | None = None,
                   other_overrides: list[str] | None = None) -> str:
    """`<robot>-seed<S>-n<N>[-tol<mm>mm<deg>deg][-filteron|-filteroff][-handover<K>|-handoveroff][-set<hash>].json`,
    the name of a one-robot eval in RUN/eval/.

    The tolerance suffix is added when the eval's success tolerances differ from the run's
    recipe (an `--set env.pos_tolerance_m=...` eval), the filter suffix when `--set
    eval.safety_filter=...` was given (whether the filter ran), the handover suffix when `--set
    eval.stall_handover...` was given (after how many stalled steps, 0: off), and `-set<hash>`
    (8 hex digits of the sorted override texts) for any other `--set` (e.g. other scenes), so none
    replaces the recipe's own; the file's "overrides" says which.
    """
    suffix = f"-tol{tolerance[0] * 1000:g}mm{tolerance[1]:g}deg" if tolerance else ""
    if safety_filter is not None:
        suffix += "-filteron" if safety_filter else "-filteroff"
    if handover is not None:
        suffix += f"-handover{handover}" if handover else "-handoveroff"
    if other_overrides:
        digest = hashlib.sha1("\n".join(sorted(o.strip() for o in other_overrides)).encode()).hexdigest()[:8]
        suffix += f"-set{digest}"
    return f"{robot_id}-seed{seed}-n{episodes}{suffix}.json"


def one_robot(doc: dict, robot_id: str) -> dict:
    """The eval document restricted to one robot."""
    return {**doc, "robots": {robot_id: doc["robots"][robot_id]},
            "timing": {robot_id: doc["timing"].get(robot_id)}}


def eval_paths(doc: dict, run_dir: Path) -> dict[str, Path]:
    """Robot → the file of RUN/eval/ that `save_in_run` writes its part of `doc` to (nothing is written)."""
    out = {}
    overrides = doc.get("overrides") or []
    keys = {o.split("=")[0].strip() for o in overrides}
    tolerance_keys = {"env.pos_tolerance_m", "env.angle_tolerance_deg"}
    handover_keys = (setting_keys("stall_handover") | setting_keys("stall_handover_steps")
                     | setting_keys("stall_handover_branches"))
    tolerance_changed = bool(keys & tolerance_keys)
    filter_changed = bool(keys & setting_keys("safety_filter"))
    handover_changed = bool(keys & handover_keys)
    named = tolerance_keys | setting_keys("safety_filter") | handover_keys
    other = [o for o in overrides if o.split("=")[0].strip() not in named]
    for robot_id in doc["robots"]:
        m = doc["robots"][robot_id]
        tolerance = (m["pos_tolerance_m"], m["angle_tolerance_deg"]) if tolerance_changed else None
        safety_filter = bool(m.get("safety_filter")) if filter_changed else None
        handover = None
        if handover_changed:
            handover = int(m.get("stall_handover_steps", 0)) if m.get("stall_handover") else 0
        out[robot_id] = Path(run_dir) / EVAL_DIR / eval_file_name(robot_id, doc["seed"], m["episodes"], tolerance,
                                                                  safety_filter, handover, other)
    return out


def save_in_run(doc: dict, run_dir: Path) -> list[Path]:
    """Write one file per robot into RUN/eval/ (same name: overwritten); return the paths."""
    out = []
    for robot_id, path in eval_paths(doc, run_dir).items():
        atomic_write_text(path, dumps(one_robot(doc, robot_id)))
        out.append(path)
    return out


def write_eval_json(doc: dict, path: Path, force: bool = False) -> Path:
    """Write the eval document to `path`; refuse a folder, or an existing file unless `force`."""
    path = check_output_file(Path(path), "--json", force, example="eval.json")
    atomic_write_text(path, dumps(doc))
    return path


def read_eval_json(path: Path) -> dict:
    """An eval document written by `write_eval_json` / `save_in_run` (EvalError naming the file if not)."""
    try:
        doc = json.loads(Path(path).read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise EvalError(f"{path}: not a readable eval JSON ({exc}); fix: delete it, or run the eval again "
                        f"(taskspace eval --run RUN)") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA or not isinstance(doc.get("robots"), dict):
        schema = doc.get("schema") if isinstance(doc, dict) else None
        raise EvalError(f"{path}: not a taskspace eval file (schema {schema!r}, expected {SCHEMA!r} and a "
                        f"\"robots\" object); fix: delete it, or run the eval again")
    bad = [rid for rid, r in doc["robots"].items() if not isinstance(r, dict)]
    if bad:
        raise EvalError(f"{path}: robots.{bad[0]} is not an object; fix: delete the file, or run the eval again")
    return doc
