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


def broken_packs(folder: Path) -> dict[str, str]:
    """Four broken copies of the GoFa pack under `folder`: {pack folder name: what its reason says}."""
    import robot_packs

    template = {p.name: p for p in robot_packs.pack_folders()}["gofa5"]
    says = {"no_urdf": "robot.urdf does not exist", "no_payload": "datasheet.payload_kg': missing",
            "bad_toml": "not valid TOML", "bad_dof": "robot.dof': expected int"}
    for name in says:
        pack = folder / name
        shutil.copytree(template, pack)
        toml = pack / "robot.toml"
        text = toml.read_text().replace('id = "gofa5"', f'id = "{name}"', 1)
        if name == "no_urdf":
            (pack / "robot.urdf").unlink()
        elif name == "no_payload":
            text = text.replace("payload_kg =", "payload =", 1)
        elif name == "bad_toml":
            text += "garbage [[\n"
        else:
            text = "\n".join('dof = "x"' if line.startswith("dof =") else line for line in text.splitlines())
        toml.write_text(text)
    return says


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
