"""Issue 15 (reliability): exit codes, seed ranges, verbatim error text, output paths checked before the
work, policy files of the wrong kind, `ik` on unsolved poses.

The CLI runs through `tscli.cli.app.main`, the console script's entry (in-process with `run_main`, or
as a real process where a signal or the process exit code itself is the point).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import broken_packs, run_main

from tscli.robots.registry import PATH_ENV

ROOT = Path(__file__).resolve().parent.parent
HUGE_SEED = "99999999999999999999"
EPISODE = ["--episodes", "1", "--set", "env.episode_length=5"]


@pytest.fixture(autouse=True)
def isolated(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv(PATH_ENV, raising=False)


def one_line_error(code: int, out: str, err: str) -> str:
    """The error line of a failed command (asserting: exit != 0, one line on stderr, no traceback)."""
    assert code != 0, out + err
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def files_of(folder: Path) -> dict[str, bytes]:
    """Every file (its bytes) and folder (b"<folder>") under `folder`, by relative path."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() if p.is_file() else b"<folder>"
            for p in sorted(folder.rglob("*"))}


@contextlib.contextmanager
def read_only(folder: Path):
    """Make `folder` one in which no file can be created: mode 0555, and for root (which ignores the
    mode) also the immutable attribute; the test is skipped where neither works."""
    folder.chmod(0o555)
    immutable = False
    try:
        if _writable(folder):
            immutable = bool(shutil.which("chattr")) and subprocess.run(
                ["chattr", "+i", str(folder)], capture_output=True).returncode == 0
            if not immutable or _writable(folder):
                pytest.skip("cannot make a read-only folder here (root without chattr +i)")
        yield folder
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
        folder.chmod(0o755)


def _writable(folder: Path) -> bool:
    probe = folder / ".probe"
    try:
        probe.touch()
    except OSError:
        return False
    probe.unlink()
    return True


@pytest.fixture
def read_only_dir(tmp_path):
    folder = tmp_path / "read-only"
    folder.mkdir()
    with read_only(folder):
        yield folder


# ---------------------------------------------------------------- row 4: exit codes of typer.Exit


def test_sigint_during_train_writes_a_checkpoint_and_exits_130(tmp_path):
    """A real Ctrl-C (SIGINT to the process) once training has logged an iteration."""
    out_dir = tmp_path / "runs"
    cmd = [sys.executable, "-m", "tscli", "train", str(ROOT / "recipes" / "quickstart.toml"),
           "--set", f"run.output_dir={json.dumps(str(out_dir))}", "--set", "env.num_envs=8",
           "--set", 'env.robots=["crx10ia"]', "--set", "ppo.num_steps_per_env=4", "--set", "ppo.num_mini_batches=1",
           "--set", "ppo.actor_hidden_dims=[16]", "--set", "ppo.critic_hidden_dims=[16]",
           "--set", "env.targets.pool_size=64", "--set", "ppo.save_interval=1"]
    env = dict(os.environ, XDG_DATA_HOME=str(tmp_path / "xdg"), COLUMNS="200")
    # A shell's background job ignores SIGINT, and the child would inherit that: give it the default.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            logs = list(out_dir.glob("*/metrics.jsonl"))
            if logs and logs[0].read_text().count("\n") >= 1:
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out + err
    assert "interrupted" in out and "--resume" in out
    [run] = list(out_dir.iterdir())
    assert (run / "checkpoints" / "latest.pt").is_file()
    assert json.loads((run / "run.json").read_text())["status"] == "interrupted"


SWALLOWING_IMPORT = """
import signal
try:  # as trimesh's optional imports do: try: import x / except BaseException: ...
    signal.raise_signal(signal.SIGINT)  # the Ctrl-C lands while this module is imported
except BaseException:
    pass
"""


def test_sigint_swallowed_by_an_import_during_env_build_still_exits_130(tmp_path, capsys, monkeypatch,
                                                                            default_sigint):
    """Issue 28 row 2: a SIGINT that lands in an import catching BaseException (trimesh's) while
    the env is built ends the command with 130 before the run folder exists, not at the run's end."""
    import importlib

    from test_train import tiny_recipe
    from tscli.recipe import dump_recipe
    from tscli.train import trainer

    (tmp_path / "swallows_sigint.py").write_text(SWALLOWING_IMPORT)
    monkeypatch.syspath_prepend(str(tmp_path))
    real_build_env = trainer.build_env
    built = []

    def build_env(*args, **kwargs):
        importlib.import_module("swallows_sigint")
        built.append(True)
        return real_build_env(*args, **kwargs)

    monkeypatch.setattr(trainer, "build_env", build_env)
    out_dir = tmp_path / "runs"
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(dump_recipe(tiny_recipe(out_dir, 48 * 16 * 4)))
    code, out, err = run_main(capsys, monkeypatch, "train", recipe)
    assert built and code == 130, out + err
    assert not out_dir.exists() and "Traceback" not in err, (out, err)  # stopped before the run folder
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the command's handler is gone


# ---------------------------------------------------------------- row 11: seeds


@pytest.mark.parametrize("args", [
    ["eval", "--robot", "crx10ia", "--seed", HUGE_SEED],
    ["eval", "--robot", "crx10ia", "--seed", "-1"],
    ["render", "--robot", "crx10ia", "-o", "x.gif", "--seed", HUGE_SEED],
    ["report", "--seed", HUGE_SEED],
    ["ik", "--robot", "crx10ia", "--pose", "0.5", "0", "0.5", "0", "0", "0", "1", "--seed", HUGE_SEED],
    ["bench", "ik", "--seed", HUGE_SEED],
    ["bench", "env", "--seed", "18446744073709551617"],
    ["bench", "collision", "--seed", "-1"],
], ids=["eval", "eval-negative", "render", "report", "ik", "bench-ik", "bench-env", "bench-collision-negative"])
def test_seed_out_of_range_is_refused_with_the_range(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, *args)
    line = one_line_error(code, out, err)
    assert f"--seed {args[-1]}: out of range; fix: pass a seed from 0 to 4294967295" in line
    assert not list(tmp_path.iterdir())  # nothing written (no x.gif, no runs/)


# ---------------------------------------------------------------- row 12: text printed verbatim


def test_error_text_with_emoji_codes_and_markup_is_printed_verbatim(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--checkpoint", ":fire:[bold]x.pt")
    line = one_line_error(code, out, err)
    assert ":fire:[bold]x.pt: no such checkpoint file" in line and "\N{FIRE}" not in err


def test_stdout_prints_paths_with_emoji_codes_verbatim(tmp_path, capsys, monkeypatch):
    """A non-error console: `robots` lists a broken pack under a folder named :smile:."""
    import robot_packs

    bad = tmp_path / ":smile:" / "bad"
    shutil.copytree({p.name: p for p in robot_packs.pack_folders()}["gofa5"], bad)
    (bad / "robot.urdf").unlink()
    code, out, err = run_main(capsys, monkeypatch, "robots", "--robot-path", str(tmp_path / ":smile:"))
    assert code == 0, err
    flat = "".join(out.split())  # rich wraps long lines
    assert f"brokenpack(folder{tmp_path}/:smile:/bad)" in flat and "\N{SMILING FACE WITH OPEN MOUTH}" not in out


# ---------------------------------------------------------------- rows 16, 17: output paths


def test_eval_json_into_a_read_only_folder_fails_before_the_eval(run_copy, read_only_dir, capsys, monkeypatch):
    before = files_of(run_copy)
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run_copy, *EPISODE,
                              "--json", read_only_dir / "eval.json")
    line = one_line_error(code, out, err)
    assert f"--json {read_only_dir / 'eval.json'}: cannot write in {read_only_dir}" in line
    assert "success rate" not in out  # refused before the evaluation ran
    assert files_of(run_copy) == before  # and nothing saved in the run folder


def test_eval_json_under_a_file_fails_before_the_eval(run_copy, tmp_path, capsys, monkeypatch):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file, not a folder")
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run_copy, *EPISODE,
                              "--json", blocker / "eval.json")
    line = one_line_error(code, out, err)
    assert f"{blocker} is a file, not a folder" in line and "success rate" not in out
    assert not (run_copy / "eval").exists()


def test_eval_json_that_is_a_folder_is_refused_even_with_force(run_copy, tmp_path, capsys, monkeypatch):
    folder = tmp_path / "results"
    folder.mkdir()
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run_copy, *EPISODE,
                              "--json", folder, "--force")
    line = one_line_error(code, out, err)
    assert f"{folder} is a folder" in line and str(folder / "eval.json") in line
    assert "success rate" not in out and not list(folder.iterdir())


def test_eval_into_a_read_only_run_folder_fails_before_the_eval(run_copy, capsys, monkeypatch):
    """The eval is also saved in RUN/eval/: a run folder that cannot take it is refused up front."""
    (run_copy / "eval").mkdir()
    with read_only(run_copy / "eval"):
        code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run_copy, *EPISODE)
    line = one_line_error(code, out, err)
    assert f"the eval is saved in {run_copy / 'eval'}: cannot write in {run_copy / 'eval'}" in line
    assert "success rate" not in out


def test_render_into_a_read_only_folder_fails_before_the_episode(run_copy, read_only_dir, capsys, monkeypatch):
    code, out, err = run_main(capsys, monkeypatch, "render", "--robot", "crx10ia", "--run", run_copy,
                              "--set", "env.episode_length=5", "-o", read_only_dir / "episode.gif")
    line = one_line_error(code, out, err)
    assert f"cannot write in {read_only_dir}" in line and "policy:" not in out  # before the policy was loaded


@pytest.mark.parametrize("size", ["100000x100000", "10x10", "4097x360"])
def test_render_refuses_a_frame_size_out_of_bounds_before_the_episode(run_copy, tmp_path, size):
    """A real process: TinyRenderer aborts it (std::bad_alloc, exit 134) on a 100 000² image."""
    cmd = [sys.executable, "-m", "tscli", "render", "--robot", "crx10ia", "--run", str(run_copy),
           "--set", "env.episode_length=5", "-o", str(tmp_path / "episode.gif"), "--size", size]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=300,
                          env=dict(os.environ, XDG_DATA_HOME=str(tmp_path / "xdg"), COLUMNS="200",
                                   PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])))
    line = one_line_error(proc.returncode, proc.stdout, proc.stderr)
    assert proc.returncode == 2 and f"--size {size}: each side must be 16 to 4096 pixels" in line
    assert "policy:" not in proc.stdout and not (tmp_path / "episode.gif").exists()


def test_render_to_a_folder_is_refused(run_copy, tmp_path, capsys, monkeypatch):
    code, out, err = run_main(capsys, monkeypatch, "render", "--robot", "crx10ia", "--run", run_copy,
                              "-o", tmp_path, "--force")
    line = one_line_error(code, out, err)
    assert f"{tmp_path} is a folder" in line


def test_report_into_a_read_only_folder_fails_before_the_work(run_copy, read_only_dir, capsys, monkeypatch):
    before = files_of(run_copy)
    code, out, err = run_main(capsys, monkeypatch, "report", run_copy, "--episodes", "1",
                              "-o", read_only_dir / "report.md")
    line = one_line_error(code, out, err)
    assert f"cannot write in {read_only_dir}" in line
    assert files_of(run_copy) == before  # no short eval saved, no figures


def _train_refused_before_the_env(capsys, monkeypatch, *args) -> str:
    """`taskspace train ARGS` that must fail before an env is built: its one error line."""
    from tscli.train import trainer

    def no_env(*_args, **_kwargs):
        raise AssertionError("the env was built: the check came after the work started")

    monkeypatch.setattr(trainer, "build_env", no_env)
    code, out, err = run_main(capsys, monkeypatch, "train", *args)
    line = one_line_error(code, out, err)
    assert code == 2, err
    return line


def test_train_into_a_read_only_output_dir_fails_before_any_work(read_only_dir, capsys, monkeypatch):
    for target in (read_only_dir, read_only_dir / "runs"):
        line = _train_refused_before_the_env(capsys, monkeypatch, ROOT / "recipes/quickstart.toml",
                                             "--set", f"run.output_dir={json.dumps(str(target))}")
        assert f"run.output_dir = {str(target)!r}: cannot write in {read_only_dir}" in line and "fix: " in line
    assert not list(read_only_dir.iterdir())


@pytest.mark.parametrize("under", [False, True], ids=["a-file", "under-a-file"])
def test_train_with_a_file_as_output_dir_fails_before_any_work(tmp_path, capsys, monkeypatch, under):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file, not a folder")
    target = blocker / "runs" if under else blocker
    line = _train_refused_before_the_env(capsys, monkeypatch, ROOT / "recipes/quickstart.toml",
                                         "--set", f"run.output_dir={json.dumps(str(target))}")
    assert line.startswith(f"error: {ROOT / 'recipes/quickstart.toml'}: run.output_dir = {str(target)!r}: "
                           f"{blocker} is a file, not a folder; fix: "), line
    assert blocker.read_text() == "a file, not a folder"


def test_resume_of_a_read_only_run_folder_fails_before_any_work(tmp_path, capsys, monkeypatch):
    from test_train import _interrupted_run

    run = _interrupted_run(tmp_path).run_dir
    before = files_of(run)
    with read_only(run):
        line = _train_refused_before_the_env(capsys, monkeypatch, "--resume", run)
    assert f"--resume {run}: cannot write in {run}" in line and files_of(run) == before


def test_report_into_a_read_only_run_folder_names_no_option_that_was_not_given(run_copy, capsys, monkeypatch):
    """Without -o the report goes into the run folder: the error says so and offers -o as the fix."""
    before = files_of(run_copy)
    with read_only(run_copy):
        code, out, err = run_main(capsys, monkeypatch, "report", run_copy, "--episodes", "1")
    line = one_line_error(code, out, err)
    assert line.startswith(f"error: the report is written to {run_copy / 'report.md'}: cannot write in {run_copy}")
    assert "-o " not in line.split("fix:")[0] and "fix: make the run folder writable, or pass -o FILE.md" in line
    assert files_of(run_copy) == before


# ---------------------------------------------------------------- row 19 and the hint: policy files


def test_onnx_checkpoint_says_what_is_accepted_and_what_to_pass(run_copy, capsys, monkeypatch):
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia",
                              "--checkpoint", run_copy / "export" / "policy.onnx")
    line = one_line_error(code, out, err)
    assert "ONNX" in line and "TorchScript export (RUN/export/policy.pt)" in line and "rsl-rl checkpoint" in line
    assert f"fix: pass --run {run_copy}" in line and "Unpickling" not in line


def test_truncated_checkpoint_says_what_is_accepted_and_what_to_pass(run_copy, capsys, monkeypatch):
    ckpt = run_copy / "checkpoints" / "latest.pt"
    ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--checkpoint", ckpt)
    line = one_line_error(code, out, err)
    assert "truncated or corrupt" in line and "the policy must be a TorchScript export" in line
    assert f"--checkpoint {run_copy / 'export' / 'policy.pt'}" in line


def test_render_of_a_truncated_checkpoint_names_no_other_command(run_copy, tmp_path, capsys, monkeypatch):
    ckpt = run_copy / "checkpoints" / "latest.pt"
    ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    code, out, err = run_main(capsys, monkeypatch, "render", "--robot", "crx10ia", "--checkpoint", ckpt,
                              "-o", tmp_path / "episode.gif")
    line = one_line_error(code, out, err)
    assert "truncated or corrupt" in line and "the policy must be a TorchScript export" in line
    assert "eval" not in line.replace(str(tmp_path), "")


def test_a_run_folder_given_as_checkpoint_points_to_run(run_copy, capsys, monkeypatch):
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--checkpoint", run_copy)
    line = one_line_error(code, out, err)
    assert f"{run_copy} is a run folder, not a file; fix: pass --run {run_copy}" in line


def test_no_export_and_no_checkpoints_suggests_no_missing_file(run_copy, capsys, monkeypatch):
    shutil.rmtree(run_copy / "export")
    shutil.rmtree(run_copy / "checkpoints")
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run_copy)
    line = one_line_error(code, out, err)
    assert "export/policy.pt is missing" in line and "no checkpoints either" in line
    assert "latest.pt" not in line and "--resume" not in line
    assert f"taskspace train {run_copy / 'recipe.toml'}" in line


def test_no_export_with_only_numbered_checkpoints_names_the_newest(run_copy, capsys, monkeypatch):
    shutil.rmtree(run_copy / "export")
    (run_copy / "checkpoints" / "latest.pt").unlink()
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run_copy)
    line = one_line_error(code, out, err)
    assert f"--checkpoint {run_copy / 'checkpoints' / 'model_3.pt'}" in line and "latest.pt" in line
    assert "--resume" not in line


# ---------------------------------------------------------------- ik


def test_ik_exits_1_on_an_unsolved_pose_unless_allowed(capsys, monkeypatch):
    far = ["ik", "--robot", "crx10ia", "--pose", "5", "0", "0.5", "0", "0", "0", "1"]
    code, out, err = run_main(capsys, monkeypatch, *far)
    assert code == 1 and "1 of 1 poses not solved" in out and "Traceback" not in out + err
    code, out, err = run_main(capsys, monkeypatch, *far, "--json")
    assert code == 1 and json.loads(out)[0]["converged"] is False
    code, out, err = run_main(capsys, monkeypatch, *far, "--json", "--allow-unsolved")
    assert code == 0 and json.loads(out)[0]["converged"] is False


# ---------------------------------------------------------------- issue 28, rows 7-9: robots asked for


@pytest.mark.parametrize("value", ["", ",", " ", " , "])
def test_eval_with_no_robot_in_robot_is_refused(value, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", value, "--episodes", "1")
    line = one_line_error(code, out, err)
    assert code == 2 and f"--robot {value!r}: no robot given; fix: --robot ID" in line and "--robot all" in line
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("command", [["robots"], ["robots", "show", "gofa5"], ["eval", "--robot", "gofa5"],
                                     ["ik", "--robot", "gofa5", "--pose", "0.5", "0", "0.5", "0", "0", "0", "1"]],
                         ids=["robots", "robots-show", "eval", "ik"])
def test_a_robot_path_that_is_no_folder_is_refused_by_every_command(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("not a folder")
    for path, says in (("nonexist", "--robot-path nonexist: no such folder"),
                       ("notes.txt", "--robot-path notes.txt: is a file, not a folder")):
        code, out, err = run_main(capsys, monkeypatch, *command, "--robot-path", path)
        line = one_line_error(code, out, err)
        assert code == 2 and says in line and "fix: give a folder that holds robot packs" in line
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_eval_all_says_which_packs_it_skipped_and_why(run_copy, tmp_path, capsys, monkeypatch):
    says = broken_packs(tmp_path / "packs")
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "all", "--robot-path", tmp_path / "packs",
                              "--run", run_copy, *EPISODE)
    assert code == 0, err
    lines = [line for line in out.splitlines() if line.startswith("skipped broken pack")]
    assert len(lines) == 4, out
    for (name, reason), line in zip(sorted(says.items()), lines):
        assert line.startswith(f"skipped broken pack (folder {tmp_path / 'packs' / name}): ") and reason in line
    assert "success rate" in out  # the good robots were evaluated


# ---------------------------------------------------------------- issue 28: the framework's usage errors


@pytest.mark.parametrize("args, option, bound", [
    (["eval", "--robot", "crx10ia", "--workers", "0"], "'--workers' / '-w'", "greater than or equal to 1"),
    (["eval", "--robot", "crx10ia", "-n", "0"], "'--episodes' / '-n'", "greater than or equal to 1"),
    (["simulate", "process.toml", "--grid", "1"], "'--grid'", "greater than or equal to 2"),
    (["bench", "ik", "--batch", "0"], "'--batch'", "greater than or equal to 3"),
], ids=["workers", "episodes", "grid", "bench-batch"])
def test_out_of_range_options_get_one_line_naming_the_option(args, option, bound, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(capsys, monkeypatch, *args)
    line = one_line_error(code, out, err)
    assert code == 2 and "Usage:" not in err
    command = "taskspace " + " ".join(a for a in args[:2] if a in ("eval", "simulate", "bench", "ik"))
    assert line.startswith(f"error: {command}: Invalid value for {option}") and bound in line, line
    assert line.endswith(f"fix: see {command} --help")


def test_unknown_options_and_missing_ones_get_one_line(capsys, monkeypatch):
    code, out, err = run_main(capsys, monkeypatch, "sweep", "x.toml", "--bogus")
    assert one_line_error(code, out, err) == "error: taskspace sweep: No such option: --bogus; fix: see taskspace sweep --help"
    code, out, err = run_main(capsys, monkeypatch, "eval")
    assert one_line_error(code, out, err) == "error: taskspace eval: Missing option '--robot'; fix: see taskspace eval --help"
    assert code == 2


def test_a_group_without_its_command_still_prints_its_help(capsys, monkeypatch):
    code, out, err = run_main(capsys, monkeypatch, "bench")
    assert "Usage: taskspace bench" in out + err and "collision" in out + err


# ---------------------------------------------------------------- issue 28: bench env sizes


def test_bench_env_refuses_more_envs_than_training_allows_before_any_run(capsys, monkeypatch):
    from tscli.bench import env_bench

    monkeypatch.setattr(env_bench, "ReachEnv", lambda *a, **k: pytest.fail("built an env"))
    code, out, err = run_main(capsys, monkeypatch, "bench", "env", "--envs", "25", "--envs", "1000000000")
    line = one_line_error(code, out, err)
    assert code == 2 and "--envs 1000000000: more than 1048576 envs" in line


def test_bench_env_refuses_an_env_count_larger_than_memory(capsys, monkeypatch):
    from tscli.bench import env_bench
    from tscli.train import trainer

    monkeypatch.setattr(trainer, "_available_memory", lambda: 2**30)
    monkeypatch.setattr(env_bench, "ReachEnv", lambda *a, **k: pytest.fail("built an env"))
    code, out, err = run_main(capsys, monkeypatch, "bench", "env", "--envs", "100000")
    line = one_line_error(code, out, err)
    assert "--envs 100000 needs ~122.1 GiB, and this machine has 1.0 GiB available; fix: lower --envs" in line
    env_bench.check_env_count(256)  # the default sizes fit that memory
