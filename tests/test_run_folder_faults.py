"""Damaged run folders (issue 15): each file of the tiny run of tests/test_eval.py is cut short, emptied
or overwritten with binary junk in turn, and `taskspace eval --run`, `taskspace eval --checkpoint` and
`taskspace report` run on it.

Each command either fails with a one-line error naming the damaged file (exit != 0, no traceback,
nothing written anywhere in the run folder) or tolerates the damage as docs/eval-and-report.md
("Damaged run folders") says; in both cases every file that was there keeps its bytes.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from conftest import run_main

from tscli.robots.registry import PATH_ENV

FILES = ("run.json", "recipe.toml", "metrics.jsonl", "checkpoints/latest.pt", "export/policy.pt",
         "export/policy.json")
DAMAGE = ("truncated", "empty", "junk")

# (file, damage) → what each command does: "error" (names the file) or "ok" (tolerated)
EVAL_RUN_OK = {"metrics.jsonl", "checkpoints/latest.pt"}  # eval --run does not read them
REPORT_OK = {("checkpoints/latest.pt", d) for d in DAMAGE} | {("metrics.jsonl", "truncated")}


@pytest.fixture(autouse=True)
def isolated(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv(PATH_ENV, raising=False)
    monkeypatch.chdir(tmp_path)


def run_copy(tiny_run: Path, tmp_path: Path) -> Path:
    run = tmp_path / "runs" / tiny_run.name
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("eval", "report*", "tensorboard"))
    return run


def damaged_copy(tiny_run: Path, tmp_path: Path, name: str, damage: str) -> Path:
    run = run_copy(tiny_run, tmp_path)
    path = run / name
    data = path.read_bytes()
    path.write_bytes({"truncated": data[: len(data) // 2], "empty": b"",
                      "junk": bytes(range(256)) * 4}[damage])
    return run


def files_of(folder: Path) -> dict[str, bytes]:
    """Every file (its bytes) and folder (b"<folder>") under `folder`, by relative path."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() if p.is_file() else b"<folder>"
            for p in sorted(folder.rglob("*"))}


def check(code: int, out: str, err: str, run: Path, before: dict[str, bytes], expect_error: bool,
          name: str) -> None:
    assert "Traceback" not in out + err
    after = files_of(run)
    assert {k: after.get(k) for k in before} == before, "a file of the run folder changed"
    if expect_error:
        assert code != 0, out
        lines = err.strip().splitlines()
        assert len(lines) == 1 and name.split("/")[-1] in lines[0], err
        assert set(after) == set(before), f"the failed command wrote {sorted(set(after) - set(before))}"
    else:
        assert code == 0, err


@pytest.mark.parametrize("damage", DAMAGE)
@pytest.mark.parametrize("name", FILES)
def test_eval_run_on_a_damaged_run_folder(name, damage, tiny_run, tmp_path, capsys, monkeypatch):
    run = damaged_copy(tiny_run, tmp_path, name, damage)
    before = files_of(run)
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--run", run, "--episodes", "1",
                              "--set", "env.episode_length=5")
    check(code, out, err, run, before, name not in EVAL_RUN_OK, name)


@pytest.mark.parametrize("damage", DAMAGE)
@pytest.mark.parametrize("name", ["checkpoints/latest.pt", "export/policy.pt"])
def test_eval_checkpoint_on_a_damaged_file(name, damage, tiny_run, tmp_path, capsys, monkeypatch):
    run = damaged_copy(tiny_run, tmp_path, name, damage)
    before = files_of(run)
    code, out, err = run_main(capsys, monkeypatch, "eval", "--robot", "crx10ia", "--checkpoint", run / name,
                              "--episodes", "1", "--set", "env.episode_length=5")
    check(code, out, err, run, before, True, name)
    assert "the policy must be a TorchScript export" in err and "fix:" in err


@pytest.mark.parametrize("damage", DAMAGE)
@pytest.mark.parametrize("name", FILES)
def test_report_on_a_damaged_run_folder(name, damage, tiny_run, tmp_path, capsys, monkeypatch):
    run = damaged_copy(tiny_run, tmp_path, name, damage)
    before = files_of(run)
    code, out, err = run_main(capsys, monkeypatch, "report", run, "--episodes", "1")
    tolerated = (name, damage) in REPORT_OK
    check(code, out, err, run, before, not tolerated, name)
    if tolerated:
        assert (run / "report.md").is_file() and (run / "report-figures" / "fig6_training.png").is_file()
    if name == "metrics.jsonl" and tolerated:  # the cut-short last line is named, not skipped silently
        assert "warning:" in out and "metrics.jsonl" in out and "cut short" in out
        assert "cut short" in (run / "report.md").read_text()


def test_report_with_a_corrupt_metrics_line_in_the_middle_leaves_nothing(tiny_run, tmp_path, capsys, monkeypatch):
    run = run_copy(tiny_run, tmp_path)
    lines = (tiny_run / "metrics.jsonl").read_text().splitlines(keepends=True)
    (run / "metrics.jsonl").write_text(lines[0] + "{not json\n" + "".join(lines[1:]))
    before = files_of(run)
    code, out, err = run_main(capsys, monkeypatch, "report", run, "--episodes", "1")
    check(code, out, err, run, before, True, "metrics.jsonl")
    assert "metrics.jsonl:2: not JSON" in err and not (run / "report-figures").exists()


def test_report_with_a_damaged_eval_file_leaves_nothing(tiny_run, tmp_path, capsys, monkeypatch):
    run = run_copy(tiny_run, tmp_path)
    (run / "eval").mkdir()
    (run / "eval" / "crx10ia-seed1000-n3.json").write_text('{"schema": "taskspace-eval/1", "robots": {"crx')
    before = files_of(run)
    code, out, err = run_main(capsys, monkeypatch, "report", run, "--episodes", "1")
    check(code, out, err, run, before, True, "crx10ia-seed1000-n3.json")


def test_report_into_a_new_folder_that_fails_leaves_no_folder(tiny_run, tmp_path, capsys, monkeypatch):
    run = damaged_copy(tiny_run, tmp_path, "export/policy.pt", "truncated")
    code, out, err = run_main(capsys, monkeypatch, "report", run, "--episodes", "1", "-o",
                              tmp_path / "reports" / "deep" / "r.md")
    assert code != 0 and "policy.pt" in err
    assert not (tmp_path / "reports").exists()
