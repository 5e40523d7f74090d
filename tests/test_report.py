"""`taskspace report` and `taskspace render` on the tiny run of tests/test_eval.py."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from test_eval import SHORT

from tscli.output_paths import OutputPathError
from tscli.policy.errors import PolicyError
from tscli.policy.loaded import load_run
from tscli.report import write_report
from tscli.report.markdown import table
from tscli.report.plots import plot_training
from tscli.report.training_log import read_training_log


def image_links(markdown: str) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)


def test_report_writes_markdown_and_readable_pngs(run_copy):
    result = write_report(run_copy, short_eval_episodes=3)
    assert result.path == run_copy / "report.md"
    assert result.ran_eval == ["crx10ia"]
    assert (run_copy / "eval" / "crx10ia-seed1000-n3.json").is_file()
    text = result.path.read_text()
    for needle in ("## Provenance (run.json)", "paper: best model A", "0.0082", "5.5473", "74.9877", "0.9995",
                   "**ours: crx10ia**", "this report ran a short evaluation", "### Feasibility", "IK failure",
                   "cycle time"):
        assert needle in text, needle
    links = image_links(text)
    names = {Path(link).name for link in links}
    assert {"fig6_training.png", "fig7_pose_error.png", "final_errors.png", "snapshots-crx10ia.png"} <= names
    for link in links:
        png = result.path.parent / link
        assert png.is_file(), link
        with Image.open(png) as im:
            assert im.format == "PNG" and im.width > 300 and im.height > 200
            pixels = np.asarray(im.convert("L"), dtype=np.float64)
        assert pixels.std() > 5.0, f"{link} looks blank"


def test_report_refuses_to_overwrite_reuses_eval_files_and_cli_takes_newest_run(run_copy, tmp_path, monkeypatch):
    from tscli.cli.app import app

    write_report(run_copy, short_eval_episodes=3, snapshot_episodes=0)
    with pytest.raises(OutputPathError, match="--force"):
        write_report(run_copy)
    monkeypatch.chdir(run_copy.parent.parent)  # holds runs/<the copy>
    runner = CliRunner()
    result = runner.invoke(app, ["report"], env={"COLUMNS": "200"})
    assert result.exit_code != 0 and "--force" in str(result.exception)
    result = runner.invoke(app, ["report", "--force"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "newest under runs/" in result.output and run_copy.name in result.output
    assert "ran a" not in result.output and "crx10ia-seed1000-n3.json" in result.output  # reused, no new eval
    elsewhere = write_report(run_copy, tmp_path / "out" / "summary.md", snapshot_episodes=0)
    assert elsewhere.ran_eval == []
    assert (tmp_path / "out" / "summary-figures" / "fig6_training.png").is_file()
    assert elsewhere.path.read_text().count("summary-figures/") == 3


def test_report_names_a_missing_training_log(run_copy):
    (run_copy / "metrics.jsonl").unlink()
    with pytest.raises(PolicyError, match=r"metrics\.jsonl is missing"):
        write_report(run_copy)


def test_training_log_and_plot_from_a_hand_written_log(tmp_path):
    lines = [
        '{"steps": 100, "phase": "coarse", "robots": {"a": {"return": 1.0, "episode_length": 50, "success_rate": 0.1}}}',
        '{"steps": 200, "phase": "fine", "robots": {"a": {"return": 2.0, "episode_length": 40, "success_rate": 0.3},'
        ' "b": {"return": 0.5, "episode_length": 60, "success_rate": 0.0}}}',
        '{"steps": 300, "phase": "fi',  # a run killed while writing
    ]
    path = tmp_path / "metrics.jsonl"
    path.write_text("\n".join(lines))
    log = read_training_log(path)
    assert log.steps.tolist() == [100, 200]
    assert log.robots["a"]["return"].tolist() == [1.0, 2.0]
    assert np.isnan(log.robots["b"]["return"][0]) and log.robots["b"]["return"][1] == 0.5
    assert log.phase_changes() == [(200.0, "fine")]
    png = plot_training(log, tmp_path / "fig6.png", "hand")
    with Image.open(png) as im:
        assert im.format == "PNG"


def test_markdown_table():
    assert table(("a", "b"), [(1, None), ("x|y", 2.5)]).splitlines() == [
        "| a | b |", "| :--- | ---: |", "| 1 | – |", "| x\\|y | 2.5 |"]


def test_render_gif_of_one_episode(tiny_run, tmp_path):
    from tscli.report.gif import render_episode_gif
    from tscli.robots.registry import discover

    out = tmp_path / "episode.gif"
    result = render_episode_gif(load_run(tiny_run), "crx10ia", discover(), out, seed=4, overrides=SHORT,
                                width=160, height=120, every=5)
    assert result.trajectory.steps >= 1
    assert result.frames == len(set(range(0, result.trajectory.steps + 1, 5)) | {result.trajectory.steps})
    with Image.open(out) as im:
        assert im.format == "GIF" and im.size == (160, 120)
        assert getattr(im, "n_frames", 1) >= min(2, result.frames)
    with pytest.raises(OutputPathError, match="--force"):
        render_episode_gif(load_run(tiny_run), "crx10ia", discover(), out, seed=4, overrides=SHORT)


def test_report_prefers_the_recipes_own_eval_over_a_newer_filter_or_tolerance_override(tmp_path):
    import json
    import os
    from tscli.eval.results import SCHEMA
    from tscli.report.build import pick_eval_files
    eval_dir = tmp_path / "eval"
    eval_dir.mkdir()
    for i, (name, overrides) in enumerate([("own", []), ("filteroff", ["eval.safety_filter=false"]),
                                           ("tol", ["env.pos_tolerance_m=0.01"]),
                                           ("scenes", ["scenes={}"])]):
        path = eval_dir / f"crx10ia-{name}.json"
        path.write_text(json.dumps({"schema": SCHEMA, "overrides": overrides,
                                    "robots": {"crx10ia": {"episodes": 2000}}}))
        os.utime(path, (1000 + i, 1000 + i))  # the overrides are the newer files
    assert pick_eval_files(tmp_path)["crx10ia"][0].name == "crx10ia-own.json"
