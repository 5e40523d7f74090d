"""Helpers shared by the test modules."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest


def run_main(capsys, monkeypatch, *args) -> tuple[int, str, str]:
    """Run `taskspace ARGS` in-process through the console-script entry: (exit code, stdout, stderr)."""
    from tscli.cli.app import main

    monkeypatch.setattr(sys, "argv", ["taskspace", *map(str, args)])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory) -> Path:
    """A tiny trained run folder (`test_eval.tiny_run_dir`), shared by the modules that read runs."""
    from test_eval import tiny_run_dir

    return tiny_run_dir(tmp_path_factory)


@pytest.fixture
def run_copy(tiny_run, tmp_path) -> Path:
    """A copy of the tiny run without eval/ files or reports."""
    dst = tmp_path / "runs" / tiny_run.name
    shutil.copytree(tiny_run, dst, ignore=shutil.ignore_patterns("eval", "report*"))
    return dst


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance (2 CPUs) for the module; `tscli.cluster.ray_session` uses it as it is."""
    import logging

    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    yield ray
    ray.shutdown()
