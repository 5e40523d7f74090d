"""Ray for `eval --workers` and `sweep`: an embedded local instance, or an existing cluster.

    with ray_session(workers=2, address=None) as ray:   # local: ray.init(num_cpus=2), quiet
        ...                                               # shut down on exit (also on Ctrl-C)

`address` joins an existing cluster (`ray start --head` on one machine, `ray start --address
HEAD:6379` on the others; the CLI takes it from `--address`, else `RAY_ADDRESS`: `ray_address`);
the session disconnects afterwards and leaves the cluster running.
When Ray is already initialised in this process (a test fixture), it is used as it is. A local
instance's workers run at the caller's priority (`RAY_worker_niceness=0`; Ray's default, 15,
made them lose the CPU to any other job on the machine).

Ray is imported here only, inside `ray_session`, so the CLI starts without it. Workers find the
robot packs through `worker_robot_paths` (the caller's `--robot-path` folders and
`TASKSPACE_ROBOT_PATH`, made absolute) plus their own entry points.
"""

from __future__ import annotations

import importlib
import logging
import os
import socket
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Iterator

from tscli.errors import TaskspaceError
from tscli.robots.registry import PATH_ENV

ADDRESS_ENV = "RAY_ADDRESS"


class ClusterError(TaskspaceError):
    """Ray is missing, or the cluster cannot be reached."""


def ray_address(address: str | None) -> str | None:
    """The cluster to join: `address`, else `RAY_ADDRESS`, else None (a local instance)."""
    return address or os.environ.get(ADDRESS_ENV) or None


def import_ray():
    """The `ray` module, or ClusterError naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise ClusterError("Ray is not installed; fix: pip install 'taskspace[distributed]' "
                           "(ray[tune]), on this machine and on every cluster node") from None
    return ray


def worker_robot_paths(robot_path: Iterable[str | Path] = ()) -> list[str]:
    """Pack folders for workers to search: `robot_path`, then `TASKSPACE_ROBOT_PATH`'s entries,
    absolute (a worker's working directory is not the caller's)."""
    paths = [Path(p) for p in robot_path]
    paths += [Path(p) for p in os.environ.get(PATH_ENV, "").split(os.pathsep) if p]
    return [str(p.expanduser().absolute()) for p in paths]


@lru_cache(maxsize=4)
def worker_registry(paths: tuple[str, ...]):
    """The robot registry a task looks its packs up in: `paths` (from `worker_robot_paths`) and
    the worker's own entry points; cached per worker process."""
    from tscli.robots.registry import discover

    return discover(paths)


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """ClusterError unless a `host:port` (or `ray://host:port`) address accepts a TCP connection
    (Ray itself waits a minute or more on a wrong address); other forms ("auto") are left to Ray."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not host:
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ClusterError(f"--address {address}: no Ray head answers there ({exc.strerror or exc}); fix: start one "
                           f"(ray start --head) or pass the address that ray status on the head prints") from None


@contextmanager
def ray_session(workers: int | None = None, address: str | None = None) -> Iterator:
    """Ray, initialised for the block: a local instance with `workers` CPUs (None: all), or the
    cluster at `address`; shut down (disconnected) afterwards if this call started or joined it."""
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    target = address
    quiet = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    try:
        if target:
            check_reachable(target)
            ray.init(address=target, log_to_driver=False, logging_level=logging.ERROR)
        else:
            if workers is not None and workers < 1:
                raise ClusterError(f"--workers {workers}: need at least 1")
            # Ray starts its workers at niceness 15 (below any other job on the machine); ours do
            # the work, so they keep the caller's priority, as a one-process run does
            os.environ.setdefault("RAY_worker_niceness", "0")
            ray.init(address="local", num_cpus=workers, **quiet)
    except ClusterError:
        raise
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"the Ray cluster at {target}" if target else "a local Ray instance"
        raise ClusterError(f"cannot start or join {where}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}; "
                           f"fix: check --address / {ADDRESS_ENV} (ray status on the head node)") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def _import_modules(names: list[str]) -> None:
    for name in names:
        importlib.import_module(name)


def warm_up(ray, modules: list[str]) -> list:
    """Have every worker CPU import `modules` now (one small task each, not waited for), so that a
    worker's imports (torch, the env: seconds) overlap the caller's own start-up."""
    task = ray.remote(num_cpus=1, max_retries=0)(_import_modules)
    return [task.remote(list(modules)) for _ in range(int(ray.cluster_resources().get("CPU", 1)))]


class ProgressBoard:
    """Counts per key, written by tasks and read by the caller (a Ray actor: `ray.remote(num_cpus=0)(ProgressBoard)`).
    It lives here, not next to the tasks, so that its worker process imports nothing heavy."""

    def __init__(self):
        self.done: dict = {}

    def report(self, key, done: int) -> None:
        self.done[key] = done

    def counts(self) -> dict:
        return dict(self.done)


def task_error(exc: BaseException) -> BaseException:
    """The error a Ray task raised (a TaskspaceError stays itself), from Ray's wrapper."""
    cause = getattr(exc, "cause", None)
    return cause if isinstance(cause, BaseException) else exc
