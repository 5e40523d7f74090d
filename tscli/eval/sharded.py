"""An evaluation spread over Ray workers: one task per (robot, chunk of episodes).

    for result in evaluate_on_ray(policy, recipe, ["crx10ia", "gofa5"], settings, "<recipe>",
                                  workers=2, address=None, robot_paths=[]):
        ...                                              # RobotEval per robot, in robot order

Each task runs `tscli.eval.runner.evaluate_chunk` on episodes a .. a + C − 1 of one robot, the
same chunk a single-process evaluation runs (same layout, `env.episode_seeds`), so the merged
results are identical to `evaluate` in one process. What a task needs travels with it: the policy
as TorchScript bytes (no run folder on the workers), the resolved recipe, the settings, and the
pack search path (`tscli.cluster.worker_robot_paths`; the worker's own entry-point packs are
found too). Tasks report their episode counts to a small actor that the caller polls for the
progress bar.
"""

from __future__ import annotations

import time
from typing import Callable, Iterator

import torch

from tscli.cluster import ProgressBoard, ray_session, task_error, worker_registry
from tscli.policy.loaded import LoadedPolicy
from tscli.policy.payload import policy_from_payload, policy_payload
from tscli.eval.runner import ChunkEval, RobotEval, chunk_ranges, evaluate_chunk, merge_chunks
from tscli.eval.settings import EvalSettings
from tscli.recipe.schema import Recipe

PROGRESS_PERIOD_S = 0.5
"""How often a task reports its count, and the caller polls (seconds)."""


def run_chunk(payload: dict, recipe: Recipe, robot_id: str, first: int, count: int, settings: EvalSettings,
              recipe_label: str, robot_paths: tuple[str, ...], board=None) -> ChunkEval:
    """One task: episodes first .. first + count − 1 of `robot_id` (runs in a worker)."""
    threads = settings.torch_threads or recipe.run.torch_threads
    if threads > 0:
        torch.set_num_threads(threads)
    policy = policy_from_payload(payload)
    pack = worker_registry(tuple(robot_paths)).get(robot_id)
    last = [0.0]

    def report(done: int, total: int) -> None:
        now = time.monotonic()
        if board is not None and (now - last[0] >= PROGRESS_PERIOD_S or done == total):
            last[0] = now
            board.report.remote((robot_id, first), done)

    return evaluate_chunk(policy, recipe, pack, settings, first, count, recipe_label, report)


def evaluate_on_ray(policy: LoadedPolicy, recipe: Recipe, robot_ids: list[str], settings: EvalSettings,
                    recipe_label: str, workers: int | None, address: str | None, robot_paths: list[str],
                    on_robot: Callable[[str], None] | None = None,
                    on_progress: Callable[[str, int, int], None] | None = None,
                    on_result: Callable[[RobotEval], None] | None = None) -> Iterator[RobotEval]:
    """Evaluate every robot's chunks as Ray tasks (local instance with `workers` CPUs, or the
    cluster at `address`); yield the merged `RobotEval` of each robot, in `robot_ids` order.

    `on_robot` is called for every robot before the tasks start, `on_progress(robot, done,
    total)` while they run, `on_result` as each robot's last chunk finishes (in finishing order).
    A task's error is raised here as it was raised there (a TaskspaceError keeps its one line);
    on any error or Ctrl-C the other tasks are cancelled.
    """
    n = int(settings.episodes)
    ranges = chunk_ranges(n, int(settings.chunk_episodes))
    with ray_session(workers, address) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(run_chunk)
        board = ray.remote(num_cpus=0)(ProgressBoard).remote()
        payload = ray.put(policy_payload(policy))
        recipe_ref = ray.put(recipe)
        paths = tuple(robot_paths)
        pending = {}
        for robot_id in robot_ids:
            if on_robot:
                on_robot(robot_id)
            for first, count in ranges:
                ref = task.remote(payload, recipe_ref, robot_id, first, count, settings, recipe_label, paths, board)
                pending[ref] = (robot_id, first)
        chunks: dict[str, list[ChunkEval]] = {r: [] for r in robot_ids}
        merged: dict[str, RobotEval] = {}
        shown: dict[str, int] = {}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=PROGRESS_PERIOD_S)
                for ref in ready:
                    robot_id, _first = pending.pop(ref)
                    try:
                        chunks[robot_id].append(ray.get(ref))
                    except Exception as exc:  # noqa: BLE001 - Ray wraps the task's own error
                        raise task_error(exc) from None
                    if len(chunks[robot_id]) == len(ranges):
                        merged[robot_id] = merge_chunks(policy, recipe, robot_id, chunks.pop(robot_id))
                        if on_result:
                            on_result(merged[robot_id])
                if on_progress:
                    counts = ray.get(board.counts.remote())
                    for robot_id in robot_ids:
                        done = n if robot_id in merged else sum(counts.get((robot_id, a), 0) for a, _ in ranges)
                        if shown.get(robot_id) != done:
                            shown[robot_id] = done
                            on_progress(robot_id, done, n)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    for robot_id in robot_ids:
        yield merged[robot_id]
