"""A sweep's results: one row per trial, `results.csv`, `results.json`, `report.md` and `best`.

Rows come from the trial records in SWEEP/trials/ (`tscli.sweep.trial`); a trial without one has
not run to its end ("not run": the sweep was interrupted before it finished). Columns: trial,
the swept values (one column per [search] key), the metric, success per robot, the run folder
(relative to the sweep folder), wall time (s), status ("finished", "stopped early", "error",
"not run"). `report.md` has the table and, per swept key, a plot of the metric against its
values (`report-figures/<key>.png`); `best` links to the best finished trial's run folder (a
copy where links are not possible), which `taskspace eval --run` and `taskspace report` accept.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import shutil
from pathlib import Path

from tscli.recipe.toml_text import toml_value
from tscli.sweep.spec import SweepSpec, grid
from tscli.sweep.trial import SweepPlan, finite, record_path

RESULTS_CSV = "results.csv"
RESULTS_JSON = "results.json"
REPORT_MD = "report.md"
FIGURES_DIR = "report-figures"
BEST_LINK = "best"


def trial_rows(plan: SweepPlan) -> list[dict]:
    """One dict per trial, in grid order: trial, values, metric, success, run_dir, wall_time_s, status."""
    rows = []
    for trial in grid(plan.spec):
        path = record_path(plan.sweep_dir, trial)
        record = {}
        if path.is_file():
            try:
                record = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                record = {"status": "error", "error": f"unreadable record {path.name}"}
        rows.append({"trial": trial.index, "name": trial.name, "values": trial.values,
                     "metric": record.get("metric"), "success": record.get("success") or {},
                     "per_robot": record.get("per_robot") or {}, "run_dir": record.get("run_dir"),
                     "wall_time_s": record.get("wall_time_s"), "status": record.get("status", "not run"),
                     "error": record.get("error"), "iterations": record.get("iterations"),
                     "train_success_rate": record.get("train_success_rate")})
    return rows


def best_row(rows: list[dict], mode: str) -> dict | None:
    """The finished trial with the best metric (max or min; ties: the lower trial index)."""
    done = [r for r in rows if r["status"] == "finished" and isinstance(r["metric"], (int, float))
            and math.isfinite(r["metric"])]
    if not done:
        return None
    sign = -1.0 if mode == "max" else 1.0
    return min(done, key=lambda r: (sign * r["metric"], r["trial"]))


def _robots(plan: SweepPlan, rows: list[dict]) -> list[str]:
    robots = list(plan.spec.eval.robots)
    for row in rows:
        robots += [r for r in row["success"] if r not in robots]
    return robots


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "" if not math.isfinite(x) else f"{x:.6g}"
    return str(x)


def results_csv(plan: SweepPlan, rows: list[dict]) -> str:
    """The CSV text (see the module docstring)."""
    keys, robots = list(plan.spec.search), _robots(plan, rows)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["trial", *keys, plan.spec.eval.metric, *(f"success_{r}" for r in robots), "run_dir",
                     "wall_time_s", "status"])
    for row in rows:
        writer.writerow([row["trial"], *(toml_value(row["values"][k]) if isinstance(row["values"][k], (list, dict))
                                         else row["values"][k] for k in keys),
                         _fmt(row["metric"]), *(_fmt(row["success"].get(r)) for r in robots), row["run_dir"] or "",
                         _fmt(row["wall_time_s"]), row["status"]])
    return buf.getvalue()


def results_document(plan: SweepPlan, rows: list[dict], wall_time_s: float | None = None) -> dict:
    """The results.json document."""
    spec = plan.spec
    best = best_row(rows, spec.eval.mode)
    return {"schema": "taskspace-sweep/1", "sweep": spec.name, "sweep_file": str(spec.path),
            "recipe": str(spec.recipe_path), "search": spec.search, "set": spec.fixed,
            "metric": spec.eval.metric, "mode": spec.eval.mode, "robots": spec.eval.robots,
            "episodes": spec.eval.episodes, "seed": spec.eval.seed,
            "scheduler": None if spec.scheduler is None else vars(spec.scheduler),
            "wall_time_s": wall_time_s,
            "best": None if best is None else {"trial": best["trial"], "metric": best["metric"], "run_dir": best["run_dir"],
                                               "values": best["values"]},
            "trials": rows}


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key).strip("_") or "key"


def plot_metric(plan: SweepPlan, rows: list[dict], key: str, path: Path) -> Path:
    """metric against the values of swept `key` (one point per finished trial; numbers on a numeric
    axis, log-scaled when they span more than a factor 20, other values as categories)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = plan.spec.search[key]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    fig, ax = plt.subplots(figsize=(5, 3.4), dpi=110)
    xs, ys = [], []
    for row in rows:
        if row["status"] == "finished" and isinstance(row["metric"], (int, float)):
            v = row["values"][key]
            xs.append(v if numeric else values.index(v) if v in values else toml_value(v))
            ys.append(row["metric"])
    ax.plot(xs, ys, "o", color="tab:blue")
    if numeric:
        by: dict = {}
        for x, y in zip(xs, ys):
            by.setdefault(x, []).append(y)
        line = sorted((x, sum(v) / len(v)) for x, v in by.items())
        if line:
            ax.plot([p[0] for p in line], [p[1] for p in line], "-", color="tab:blue", alpha=0.5, label="mean")
        positive = [v for v in values if v > 0]
        if len(positive) == len(values) and max(values) / min(values) > 20:
            ax.set_xscale("log")
    else:
        ax.set_xticks(range(len(values)), [toml_value(v) for v in values], rotation=20)
    ax.set_xlabel(key)
    ax.set_ylabel(f"{plan.spec.eval.metric} (mean over robots)")
    ax.set_title(f"{plan.spec.name}: {plan.spec.eval.metric} vs {key}", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def report_markdown(plan: SweepPlan, rows: list[dict], figures: dict[str, str], wall_time_s: float | None) -> str:
    """report.md: what was swept, the best trial, the table and the plots."""
    spec = plan.spec
    robots = _robots(plan, rows)
    best = best_row(rows, spec.eval.mode)
    counts = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    out = [f"# Sweep {spec.name}", "",
           f"Recipe `{spec.recipe_path}`, {len(rows)} trials over " + ", ".join(f"`{k}`" for k in spec.search)
           + (f" (every trial also sets {', '.join(f'`{k} = {toml_value(v)}`' for k, v in spec.fixed.items())})"
              if spec.fixed else "") + ".",
           f"Metric: `{spec.eval.metric}` ({'higher' if spec.eval.mode == 'max' else 'lower'} is better), the mean over "
           f"{', '.join(robots) or 'the recipe robots'}, {spec.eval.episodes} eval episodes per robot, scene seed "
           f"{spec.eval.seed}." + (f" Early stopping: ASHA on the training {spec.scheduler.metric} (grace period "
                                   f"{spec.scheduler.grace_period} iterations, reduction factor "
                                   f"{spec.scheduler.reduction_factor:g})." if spec.scheduler else ""),
           "Trials: " + ", ".join(f"{n} {status}" for status, n in counts.items())
           + (f"; sweep wall time {wall_time_s:.0f} s." if wall_time_s is not None else "."), ""]
    if best is not None:
        values = ", ".join(f"`{k} = {toml_value(v)}`" for k, v in best["values"].items())
        out += [f"**Best: {best['name']}** ({values}): {spec.eval.metric} = {best['metric']:.4g}; run folder "
                f"`{best['run_dir']}` (also `{BEST_LINK}/`: `taskspace eval --run {BEST_LINK}`, "
                f"`taskspace report {BEST_LINK}`).", ""]
    head = ["trial", *(f"`{k}`" for k in spec.search), spec.eval.metric, *(f"success {r}" for r in robots),
            "wall (s)", "status", "run folder"]
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [row["name"], *(toml_value(row["values"][k]) for k in spec.search), _fmt(row["metric"]) or "–",
                 *(_fmt(row["success"].get(r)) or "–" for r in robots),
                 f"{row['wall_time_s']:.0f}" if isinstance(row["wall_time_s"], (int, float)) else "–",
                 row["status"] + (f": {row['error']}" if row.get("error") else ""),
                 f"`{row['run_dir']}`" if row["run_dir"] else "–"]
        out.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    out.append("")
    for key, rel in figures.items():
        out += [f"## {spec.eval.metric} against `{key}`", "", f"![{key}]({rel})", ""]
    return "\n".join(out)


def link_best(plan: SweepPlan, row: dict | None) -> Path | None:
    """SWEEP/best → the best trial's run folder (a relative symlink, else a copy); None without one."""
    link = Path(plan.sweep_dir) / BEST_LINK
    if link.is_symlink() or link.is_file():
        link.unlink()
    elif link.is_dir():
        shutil.rmtree(link)
    if row is None or not row["run_dir"]:
        return None
    target = Path(plan.sweep_dir) / row["run_dir"]
    try:
        os.symlink(os.path.relpath(target, link.parent), link, target_is_directory=True)
    except OSError:
        shutil.copytree(target, link)
    return link


def write_results(plan: SweepPlan, wall_time_s: float | None = None) -> dict:
    """Write results.csv, results.json, report.md (with its figures) and best; return the results document."""
    from tscli.train.run_folder import atomic_write_text

    sweep_dir = Path(plan.sweep_dir)
    rows = trial_rows(plan)
    figures = {}
    if any(r["status"] == "finished" for r in rows):
        for key in plan.spec.search:
            rel = f"{FIGURES_DIR}/{_slug(key)}.png"
            plot_metric(plan, rows, key, sweep_dir / rel)
            figures[key] = rel
    doc = results_document(plan, rows, wall_time_s)
    atomic_write_text(sweep_dir / RESULTS_JSON, json.dumps(finite(doc), indent=1, allow_nan=False, default=str) + "\n")
    atomic_write_text(sweep_dir / RESULTS_CSV, results_csv(plan, rows))
    atomic_write_text(sweep_dir / REPORT_MD, report_markdown(plan, rows, figures, wall_time_s))
    link_best(plan, best_row(rows, plan.spec.eval.mode))
    return doc


def describe(spec: SweepSpec) -> list[tuple[str, dict]]:
    """(trial name, values) of every trial, for a dry run."""
    return [(t.name, t.values) for t in grid(spec)]
