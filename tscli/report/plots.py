"""Report figures as PNG (matplotlib's Agg canvas, no pyplot state, no display needed).

    fig6_training.png   cumulative reward, episode length, success rate vs env steps, per robot
    fig7_pose_error.png final distance and final angle vs env steps, per robot
    final_errors.png    histograms of the evaluation's final distance and angle, per robot
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tscli.report.paper import PAPER_TABLE4
from tscli.report.training_log import TrainingLog

DPI = 110


def _figure(width: float, height: float, cols: int) -> tuple[Figure, list]:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, cols, i + 1) for i in range(cols)]
    return fig, axes


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average of y (I,) over `window` points, ignoring NaN (NaN where all are)."""
    y = np.asarray(y, dtype=np.float64)
    if window <= 1 or y.size < 3:
        return y
    ok = np.isfinite(y)
    kernel = np.ones(window)
    num = np.convolve(np.where(ok, y, 0.0), kernel, mode="same")
    den = np.convolve(ok.astype(np.float64), kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1), np.nan)


def _window(n: int) -> int:
    return max(1, n // 25) | 1  # odd, about 4 % of the run


def _series(ax, log: TrainingLog, key: str, ylabel: str, title: str, scale: float = 1.0) -> None:
    w = _window(len(log.steps))
    for i, (rid, metrics) in enumerate(log.robots.items()):
        if key not in metrics:
            continue
        y = metrics[key] * scale
        color = f"C{i}"
        if w > 1:
            ax.plot(log.steps, y, color=color, alpha=0.25, linewidth=0.8)
        ax.plot(log.steps, smooth(y, w), color=color, linewidth=1.8, label=rid)
    for step, name in log.phase_changes():
        ax.axvline(step, color="0.5", linestyle=":", linewidth=1.0)
        ax.annotate(f"→ {name}", (step, 1.0), xycoords=("data", "axes fraction"), fontsize=7, color="0.35",
                    xytext=(2, -10), textcoords="offset points")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("env steps (all envs)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))


def _caption(fig: Figure, log: TrainingLog) -> None:
    w = _window(len(log.steps))
    note = (f"per PPO iteration (faint) and {w}-iteration moving average (bold)" if w > 1 else "per PPO iteration")
    note += "; over the episodes that finished in the iteration; dotted: phase change"
    fig.text(0.5, -0.02, note, ha="center", va="top", fontsize=8, color="0.3")


def plot_training(log: TrainingLog, path: Path, run_name: str) -> Path:
    """Fig. 6 analogue: (a) return per episode, (b) episode length, (c) success rate vs steps."""
    fig, axes = _figure(13.0, 3.8, 3)
    _series(axes[0], log, "return", "return per episode", "(a) cumulative reward")
    _series(axes[1], log, "episode_length", "steps", "(b) episode length")
    _series(axes[2], log, "success_rate", "fraction of finished episodes", "(c) success rate")
    axes[2].set_ylim(-0.03, 1.03)
    axes[0].legend(fontsize=8, title="robot", title_fontsize=8)
    fig.suptitle(f"Training convergence: {run_name}", fontsize=11)
    _caption(fig, log)
    fig.savefig(path, bbox_inches="tight")
    return Path(path)


def plot_pose_error(log: TrainingLog, path: Path, run_name: str, pos_tol: float, angle_tol: float) -> Path:
    """Fig. 7 analogue: (a) final distance, (b) final angle of finished episodes vs steps."""
    fig, axes = _figure(10.0, 3.8, 2)
    _series(axes[0], log, "final_distance_m", "m", "(a) final distance error")
    _series(axes[1], log, "final_angle_deg", "deg", "(b) final orientation error")
    a = PAPER_TABLE4[0]
    for ax, tol, paper, unit in ((axes[0], pos_tol, a.final_distance_m, "m"), (axes[1], angle_tol, a.final_angle_deg, "°")):
        ax.axhline(tol, color="k", linestyle="--", linewidth=1.0, label=f"success tolerance {tol:g} {unit}")
        ax.axhline(paper, color="0.45", linestyle="-.", linewidth=1.0, label=f"paper model A final {paper:g} {unit}")
        ax.set_ylim(bottom=0)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Final pose error during training: {run_name}", fontsize=11)
    _caption(fig, log)
    fig.savefig(path, bbox_inches="tight")
    return Path(path)


def _log_bins(values: list[np.ndarray], floor: float, count: int = 40) -> tuple[np.ndarray, float]:
    """Log-spaced bins from just below the smallest value (at least `floor`) to just above the largest."""
    allv = np.concatenate([v[np.isfinite(v)] for v in values]) if values else np.zeros(0)
    pos = allv[allv > 0]
    lo = max(float(pos.min()) / 1.2, floor) if pos.size else floor
    hi = max(float(allv.max()) * 1.05 if allv.size else 1.0, lo * 10)
    return np.geomspace(lo, hi, count), lo


def plot_final_errors(details: Mapping[str, Mapping[str, list]], path: Path, pos_tol: float,
                      angle_tol: float, title: str) -> Path:
    """Histograms (log-spaced bins, normalised per robot) of final distance and angle from eval episode details."""
    fig, axes = _figure(11.0, 3.8, 2)
    for ax, key, floor, tol, label in ((axes[0], "final_distance_m", 1e-4, pos_tol, "final distance (m)"),
                                       (axes[1], "final_angle_deg", 1e-2, angle_tol, "final angle (deg)")):
        values = {rid: np.asarray(d[key], dtype=np.float64) for rid, d in details.items()}
        bins, lo = _log_bins(list(values.values()), floor)
        for i, (rid, v) in enumerate(values.items()):
            ax.hist(np.clip(v, lo, None), bins=bins, histtype="step", linewidth=1.6, color=f"C{i}",
                    weights=np.full(v.size, 1.0 / max(v.size, 1)), label=f"{rid} (n={v.size})")
        ax.axvline(tol, color="k", linestyle="--", linewidth=1.0, label=f"tolerance {tol:g}")
        ax.set_xscale("log")
        ax.set_xlabel(f"{label}, log scale")
        ax.set_ylabel("fraction of episodes per bin")
        ax.grid(True, alpha=0.3)
    axes[0].set_title("(a) final distance to target", fontsize=10)
    axes[1].set_title("(b) final orientation error", fontsize=10)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.savefig(path, bbox_inches="tight")
    return Path(path)


def snapshot_grid(rows: list[tuple[str, list[np.ndarray]]], path: Path, title: str) -> Path:
    """A grid of rendered frames: one row per episode (label, [start, middle, end] images)."""
    cols = max(len(images) for _, images in rows)
    h, w = rows[0][1][0].shape[:2]
    fig = Figure(figsize=(cols * w / 100, len(rows) * h / 100 + 0.6), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    names = ("start", "middle", "end")
    for r, (label, images) in enumerate(rows):
        for c, img in enumerate(images):
            ax = fig.add_subplot(len(rows), cols, r * cols + c + 1)
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{label}: {names[c] if c < 3 and cols == 3 else c}", fontsize=9)
    fig.suptitle(title + "\ntarget frame: red/green/blue = x/y/z axes; purple: tool path so far; "
                 "red bodies: obstacles; orange: tool", fontsize=9)
    fig.savefig(path)
    return Path(path)
