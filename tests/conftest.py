"""Helpers shared by the test modules."""

from __future__ import annotations

import shutil
import sys
import tarfile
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


def cell_setups(cell: Path, text: str):
    """Write `text` to the process file `cell` and build it as `simulate` does (every registered
    robot it names, the shipped policy's env config): (process, [RobotSetup per robot])."""
    from tscli.policy.recipe import eval_recipe
    from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
    from tscli.robots.registry import discover
    from tscli.simulate.process import load_process
    from tscli.simulate.setup import build_setups, placements

    cell.write_text(text)
    process = load_process(cell)
    registry = discover(())
    chosen = placements(process, None, list(registry.packs))
    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR, None).policy.recipe_path)
    return process, build_setups(process, [registry.get(p.id) for p in chosen], chosen, recipe.env)


def polyline_distance(points, line):
    """(P,) distance of each of points (P, 3) from the polyline through line (L, 3) (numpy)."""
    import numpy as np

    a, b = line[:-1], line[1:]
    ab = b - a
    s = np.clip(np.einsum("pld,ld->pl", points[:, None] - a[None], ab) / np.maximum((ab * ab).sum(1), 1e-18), 0, 1)
    return np.linalg.norm(points[:, None] - (a[None] + s[..., None] * ab[None]), axis=2).min(axis=1)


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


MBM_UR5 = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "ur5"
"""MotionBenchMaker's UR5 where the project's shared data lies (never copied into the repository)."""
needs_mbm = pytest.mark.skipif(not (MBM_UR5 / "problems.tar.bz2").is_file(),
                               reason="../shared/mbm/ur5 (MotionBenchMaker UR5) absent")


def unpack_mbm(folder: Path, names: set[str] | None = None) -> Path:
    """MBM's problems.tar.bz2 (only the members `names`, None: all) unpacked into `folder`; its problems/."""
    with tarfile.open(MBM_UR5 / "problems.tar.bz2") as tar:
        members = None if names is None else [m for m in tar.getmembers() if m.name in names]
        tar.extractall(folder, members=members, **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
    return folder / "problems"


@pytest.fixture(scope="session")
def mbm_problems(tmp_path_factory) -> Path:
    """problems.tar.bz2 unpacked once per test session into a scratch folder."""
    return unpack_mbm(tmp_path_factory.mktemp("mbm"))


@pytest.fixture
def default_sigint():
    """Python's own SIGINT handler while the test runs: an earlier test in the same process (Ray's
    init) may have left another one, over which training does not install its sticky interrupt."""
    import signal

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)
