"""The live progress bar of `taskspace train`, fed by the trainer's per-iteration callback dict."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, ProgressColumn, Task, TextColumn
from rich.text import Text


def _fmt(value: Any, spec: str, unit: str = "") -> str:
    """A metric for display, or "–" while none is known yet (no episode has ended)."""
    if value is None:
        return "–"
    return f"{value:{spec}}{unit}"


def _eta_seconds(fields: dict[str, Any], completed: float, total: float | None) -> float | None:
    fps = fields.get("fps_value")
    if not total or not fps or fps <= 0:
        return None
    return max(0.0, (total - completed) / fps)


class EtaColumn(ProgressColumn):
    """Time left from the trainer's own fps (steps/s, collection and update together)."""

    def render(self, task: Task) -> Text:
        eta = _eta_seconds(task.fields, task.completed, task.total)
        if eta is None:
            return Text("ETA –", style="progress.remaining")
        minutes, seconds = divmod(int(round(eta)), 60)
        hours, minutes = divmod(minutes, 60)
        return Text(f"ETA {hours:d}:{minutes:02d}:{seconds:02d}", style="progress.remaining")


class TrainProgress:
    """A rich Progress showing steps, fps, success rate, final distance and angle, phase and ETA.

    Use as a context manager; pass `update` as the trainer's `on_progress` callback. The dict
    carries: step, total_steps, fps, success_rate, final_distance_m, final_angle_deg, phase,
    iteration (missing or None values show as "–").
    """

    def __init__(self, console: Console, total_steps: int, start_phase: str = "", every: int = 1) -> None:
        """Args: every: redraw every this many iterations (`run.log_interval`), and at the end."""
        self.every = max(1, every)
        self.last: dict[str, Any] = {}
        self.trained = False  # an iteration of this call was shown (not only where a resumed run starts)
        self.progress = Progress(
            TextColumn("{task.fields[phase]}", style="bold", markup=False),
            BarColumn(bar_width=20),
            TextColumn("{task.completed:,.0f}/{task.total:,.0f} steps"),
            TextColumn("{task.fields[fps]}/s"),
            TextColumn("succ {task.fields[success]}"),
            TextColumn("dist {task.fields[dist]}"),
            TextColumn("angle {task.fields[angle]}"),
            TextColumn("it {task.fields[iteration]}"),
            EtaColumn(),
            console=console,
            transient=False,
        )
        self.task = self.progress.add_task("train", total=total_steps, phase=start_phase, fps="–", success="–",
                                           dist="–", angle="–", iteration="0", fps_value=None)

    def __enter__(self) -> "TrainProgress":
        self.progress.start()
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is not None and not self.trained:  # refused before the first iteration: no bar left behind
            self.progress.live.transient = True
        self.progress.stop()

    def summary(self) -> str:
        """The last iteration's metrics in one line ("–" where none are known)."""
        i = self.last
        dist = i.get("final_distance_m")
        return (f"success {_fmt(i.get('success_rate'), '.3f')}, final distance "
                f"{_fmt(None if dist is None else 1000 * dist, '.1f', ' mm')}, final angle "
                f"{_fmt(i.get('final_angle_deg'), '.2f', '°')}")

    def start_at(self, info: dict[str, Any]) -> None:
        """Show where a resumed run continues from: the progress dict of its checkpoint's iteration
        (`tscli.train.resume.resumed_progress`), also its `summary` if no iteration is left."""
        self.last = info
        self._show(info)

    def update(self, info: dict[str, Any]) -> None:
        """Show one iteration's numbers (the trainer's on_progress callback)."""
        self.last = info
        self.trained = True
        iteration, step, total = info.get("iteration") or 0, info.get("step", 0), info.get("total_steps")
        if iteration % self.every and not (total and step >= total):
            return
        self._show(info)

    def _show(self, info: dict[str, Any]) -> None:
        fps = info.get("fps")
        self.progress.update(
            self.task,
            completed=info.get("step", 0),
            total=info.get("total_steps") or self.progress.tasks[0].total,
            phase=str(info.get("phase") or ""),
            fps=_fmt(fps, ",.0f"),
            fps_value=fps,  # EtaColumn reads the number
            success=_fmt(info.get("success_rate"), ".2f"),
            dist=_fmt(None if info.get("final_distance_m") is None else 1000 * info["final_distance_m"], ".1f", " mm"),
            angle=_fmt(info.get("final_angle_deg"), ".1f", "°"),
            iteration=str(info.get("iteration", "")),
        )
