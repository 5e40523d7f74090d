"""`write_report(run)`: a markdown report of a run with PNG figures next to it.

Contents: provenance (run.json), recipe summary, per robot a Table-4-style comparison with the
paper, accuracy, feasibility and production tables, Fig. 6 / Fig. 7 analogues from metrics.jsonl,
final-error histograms and rendered snapshots from evaluation episodes. Evaluations come from
RUN/eval/*.json (per robot the one with the most episodes, then the newest); robots the run
trained on without one get a short evaluation (`SHORT_EVAL_EPISODES`), saved to RUN/eval/ and
announced in the report.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from tscli.output_paths import OutputPathError, check_output_file, check_writable_folder, nearest_existing
from tscli.policy.loaded import check_run_folder, load_run, read_run_info
from tscli.policy.recipe import check_run_recipe, eval_recipe
from tscli.eval.results import EVAL_DIR, eval_paths, evaluate, one_robot, read_eval_json
from tscli.eval.settings import DEFAULT_SEED, EvalSettings
from tscli.eval.trajectory import EpisodeTrajectory
from tscli.recipe.load import load_recipe
from tscli.report import markdown as md
from tscli.report.plots import plot_final_errors, plot_pose_error, plot_training
from tscli.report.snapshots import render_snapshots
from tscli.report.training_log import read_training_log
from tscli.robots.registry import discover
from tscli.json_text import dumps
from tscli.train.run_folder import METRICS_FILE, RECIPE_FILE, RUN_FILE, atomic_write_text

REPORT_FILE = "report.md"
SHORT_EVAL_EPISODES = 100
SNAPSHOT_EPISODES = 2
Status = Callable[[str], None]


@dataclass
class ReportResult:
    """What `write_report` wrote.

    Attributes:
        path: the markdown file.
        figures: PNG files (in the figure folder next to it).
        eval_files: eval JSON files used; ran_eval: robots evaluated by the report itself.
        warnings: damage that was tolerated (a cut-short last line of metrics.jsonl), one sentence each.
    """

    path: Path
    figures: list[Path] = field(default_factory=list)
    eval_files: dict[str, Path] = field(default_factory=dict)
    ran_eval: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def figure_dir(report_path: Path) -> Path:
    """`<report stem>-figures/` next to the report."""
    return report_path.parent / f"{report_path.stem}-figures"




def pick_eval_files(run_dir: Path) -> dict[str, tuple[Path, dict]]:
    """Robot → (file, document) of RUN/eval/*.json: the recipe's own evals (no `--set` override)
    first, then the most episodes, then the newest file."""
    best: dict[str, tuple[tuple, Path, dict]] = {}
    for path in sorted((run_dir / EVAL_DIR).glob("*.json")):
        doc = read_eval_json(path)
        own_settings = not doc.get("overrides")
        for rid, r in doc["robots"].items():
            key = (own_settings, r.get("episodes", 0), path.stat().st_mtime)
            if rid not in best or key > best[rid][0]:
                best[rid] = (key, path, {**doc, "robots": {rid: r}})
    return {rid: (p, d) for rid, (_, p, d) in best.items()}


def check_report_paths(run_dir: Path, out: Path | None, force: bool) -> tuple[Path, Path]:
    """(report file, figure folder) after checking they may be written (OutputPathError naming the path,
    and `-o` only where it was given)."""
    if out is None:
        out = Path(run_dir) / REPORT_FILE
        if out.is_dir():
            raise OutputPathError(f"the report is written to {out}, and that is a folder; fix: move it, or pass "
                            f"-o FILE.md")
        if out.exists() and not force:
            raise OutputPathError(f"{out} exists; fix: pass --force to overwrite it, or -o another file")
        check_writable_folder(out.parent, f"the report is written to {out}",
                              "make the run folder writable, or pass -o FILE.md in a folder you can write to")
    else:
        out = check_output_file(Path(out), "-o", force, example=REPORT_FILE)
    figs = figure_dir(out)
    if figs.exists() and not figs.is_dir():
        raise OutputPathError(f"{figs} is a file, but the report's figures go into a folder of that name; fix: move it, "
                        f"or -o another file")
    if figs.exists() and not force:
        raise OutputPathError(f"{figs} exists; fix: pass --force to overwrite it, or -o another file")
    return out, figs


def write_report(run_dir: Path, out: Path | None = None, force: bool = False, seed: int = DEFAULT_SEED,
                 short_eval_episodes: int = SHORT_EVAL_EPISODES, snapshot_episodes: int = SNAPSHOT_EPISODES,
                 on_status: Status | None = None) -> ReportResult:
    """Write the report of `run_dir` (default RUN/report.md); refuse to overwrite without `force`.

    All or nothing: the inputs (recipe.toml, run.json, metrics.jsonl, eval/*.json) are read and
    the outputs checked before any work; figures are drawn into a temporary folder, and only
    when everything succeeded are the short-eval files saved, the figure folder put in place and
    the markdown written. A failed report leaves nothing behind.

    Args:
        snapshot_episodes: recorded evaluation episodes rendered per robot (0: no renders).
    """
    status = on_status or (lambda _msg: None)
    run_dir = Path(run_dir)
    check_run_folder(run_dir, (RECIPE_FILE, RUN_FILE, METRICS_FILE))
    out, figs = check_report_paths(run_dir, out, force)
    check_run_recipe(run_dir / RECIPE_FILE)
    recipe = load_recipe(run_dir / RECIPE_FILE)
    info = read_run_info(run_dir)
    log = read_training_log(run_dir / METRICS_FILE)
    chosen = pick_eval_files(run_dir)
    missing = [rid for rid in recipe.env.robots if rid not in chosen]
    policy = load_run(run_dir) if missing else None
    if missing:
        check_writable_folder(run_dir / EVAL_DIR, f"the short eval is saved in {run_dir / EVAL_DIR}",
                              "make the run folder writable, or report a copy of it")
    result = ReportResult(out, warnings=list(log.warnings))

    first_new = nearest_existing(out.parent)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_figs = Path(tempfile.mkdtemp(prefix=f".{figs.name}.", dir=out.parent))
    try:
        new_evals: dict[Path, str] = {}
        if missing:
            status(f"no eval file for {', '.join(missing)}: running a {short_eval_episodes}-episode eval (seed {seed})")
            doc = evaluate(policy, missing, EvalSettings(episodes=short_eval_episodes, seed=seed))
            for rid, path in eval_paths(doc, run_dir).items():
                new_evals[path] = dumps(one_robot(doc, rid))
                chosen[rid] = (path, json.loads(new_evals[path]))  # as read back from the file
            result.ran_eval = missing
        order = [r for r in recipe.env.robots if r in chosen] + sorted(r for r in chosen if r not in recipe.env.robots)
        robots = {rid: chosen[rid][1]["robots"][rid] for rid in order}
        result.eval_files = {rid: chosen[rid][0] for rid in order}

        status("plotting")
        title = run_dir.name
        drawn = [plot_training(log, tmp_figs / "fig6_training.png", title),
                 plot_pose_error(log, tmp_figs / "fig7_pose_error.png", title, recipe.env.pos_tolerance_m,
                                 recipe.env.angle_tolerance_deg)]
        details = {rid: r["episodes_detail"] for rid, r in robots.items() if r.get("episodes_detail")}
        drawn.append(plot_final_errors(details, tmp_figs / "final_errors.png", recipe.env.pos_tolerance_m,
                                       recipe.env.angle_tolerance_deg,
                                       f"Final errors of the evaluation episodes: {title}"))
        registry = discover()
        snapshots: dict[str, Path] = {}
        for rid, r in robots.items():
            trajs = [EpisodeTrajectory.from_json(t) for t in r.get("trajectories", [])][:snapshot_episodes]
            if not trajs or rid not in registry.packs:
                continue
            status(f"rendering {rid}")
            doc = chosen[rid][1]
            recipe_file = Path(doc.get("recipe") or "-")
            env_cfg = eval_recipe(recipe_file if recipe_file.suffix == ".toml" and recipe_file.is_file() else None,
                                  doc.get("overrides", [])).env
            path = render_snapshots(trajs, registry.get(rid), env_cfg, tmp_figs / f"snapshots-{rid}.png",
                                    f"{rid}: evaluation episodes (seed {doc['seed']})")
            if path:
                snapshots[rid] = figs / path.name
                drawn.append(path)
        result.figures = [figs / p.name for p in drawn]
        text = _markdown(run_dir, out, recipe, info, robots, chosen, result, snapshots, log)

        for path, eval_text in new_evals.items():  # everything worked: put it in place
            atomic_write_text(path, eval_text)
        _replace_folder(tmp_figs, figs)
        atomic_write_text(out, text)
    except BaseException:
        shutil.rmtree(tmp_figs, ignore_errors=True)
        if first_new != out.parent and first_new.resolve() != out.parent.resolve():
            _remove_created(out.parent, first_new)
        raise
    return result


def _replace_folder(new: Path, dest: Path) -> None:
    """Move folder `new` to `dest`, replacing an existing `dest` (renamed aside first, then deleted)."""
    old = None
    if dest.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.old.", dir=dest.parent))
        os.replace(dest, old / dest.name)
    os.replace(new, dest)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _remove_created(folder: Path, existing: Path) -> None:
    """Remove the empty folders from `folder` up to (not including) `existing`, made by the failed report."""
    folder = folder.resolve()
    existing = existing.resolve()
    while folder != existing and existing in folder.parents:
        try:
            folder.rmdir()
        except OSError:
            return
        folder = folder.parent


def _rel(path: Path, out: Path) -> str:
    return path.resolve().relative_to(out.parent.resolve()).as_posix()


def _markdown(run_dir, out, recipe, info, robots, chosen, result, snapshots, log) -> str:
    figs = figure_dir(out)
    parts = [f"# Training report: {run_dir.name}", "",
             f"Run folder `{run_dir}`; report written {time.strftime('%Y-%m-%d %H:%M:%S %z')} by `taskspace report`.", ""]
    parts += ["## Provenance (run.json)", "", md.provenance_section(info), ""]
    parts += ["## Recipe", "", md.recipe_section(recipe), ""]
    parts += ["## Evaluation", ""]
    src_rows = []
    for rid in robots:
        path, doc = chosen[rid]
        src_rows.append((rid, f"`{_rel(path, out) if path.resolve().is_relative_to(out.parent.resolve()) else path}`",
                         f"`{doc.get('policy')}`", doc.get("seed"), doc["robots"][rid]["episodes"]))
    if result.ran_eval:
        parts += [f"**No eval file existed for {', '.join(result.ran_eval)}: this report ran a short evaluation "
                  f"itself** ({robots[result.ran_eval[0]]['episodes']} episodes per robot) and saved it to "
                  f"`{EVAL_DIR}/`. Run `taskspace eval --run {run_dir} --robot all --episodes 2000` for tighter "
                  f"figures.", ""]
    parts += ["Deterministic policy (action mean), fresh seeded scenes; each env contributes its first episodes "
              "(no bias toward short episodes). Definitions: `docs/eval-and-report.md`.", "",
              md.table(("robot", "eval file", "policy", "seed", "episodes"), src_rows, ("l", "l", "l", "r", "r")), ""]
    parts += ["### Final evaluation (the paper's Table 4, with our robots)", "",
              "The paper does not state its success tolerance or episode count; ours are in the accuracy table. "
              "Success rate in brackets: 95 % Wilson interval.", ""]
    for rid, r in robots.items():
        parts += [f"**{rid}**", "", md.table4_section(rid, r), ""]
    parts += ["### Accuracy", "", md.accuracy_section(robots), ""]
    parts += ["### Feasibility (not logged in the paper)", "",
              "Fraction of episodes in which the event happened at least once (any collision = self, obstacle "
              "or tool); time-out = ended by the step limit.", "", md.feasibility_section(robots), ""]
    parts += ["### Production figures", "",
              "Tool path: summed tool-origin displacement. Cycle time: per step the slowest joint at its "
              "velocity limit, max_j |Δq_j| / v_max,j, summed over the episode (no acceleration limits: a lower "
              "bound of the motion time).", "", md.production_section(robots), ""]
    parts += ["## Figures", ""]
    parts += [f"Note: {w}." for w in result.warnings] + ([""] if result.warnings else [])
    parts += ["### Training convergence (Fig. 6 analogue)", "",
              f"![Fig. 6 analogue]({_rel(figs / 'fig6_training.png', out)})", "",
              "### Final pose error during training (Fig. 7 analogue)", "",
              f"![Fig. 7 analogue]({_rel(figs / 'fig7_pose_error.png', out)})", "",
              "Training curves are over the episodes that finished in each PPO iteration (stochastic policy, "
              "training scenes); the tables above are deterministic evaluations on fresh scenes.", "",
              "### Final errors of the evaluation episodes", "",
              f"![final errors]({_rel(figs / 'final_errors.png', out)})", ""]
    if snapshots:
        parts += ["### Evaluation episodes (PyBullet TinyRenderer)", ""]
        for rid, path in snapshots.items():
            parts += [f"![{rid} snapshots]({_rel(path, out)})", ""]
    return "\n".join(parts)
