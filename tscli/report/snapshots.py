"""Rendered snapshots (start, middle, end) of the recorded evaluation episodes of one robot."""

from __future__ import annotations

from pathlib import Path

from tscli.env.config import EnvConfig
from tscli.eval.trajectory import EpisodeTrajectory
from tscli.report.plots import snapshot_grid
from tscli.pybullet.replay import EpisodeReplay
from tscli.robots.pack import RobotPack


def episode_label(traj: EpisodeTrajectory) -> str:
    o = traj.outcome
    how = "success" if o.get("success") else ("collision" if o.get("collision") else "no success")
    return f"env {traj.env_index} ({how}, {traj.steps} steps)"


def render_snapshots(trajectories: list[EpisodeTrajectory], pack: RobotPack, env_cfg: EnvConfig, path: Path,
                     title: str, width: int = 400, height: int = 300) -> Path | None:
    """One PNG with a row per episode (start, middle, end); None when there is no trajectory."""
    if not trajectories:
        return None
    rows = []
    with EpisodeReplay(pack, env_cfg, width, height) as replay:
        for traj in trajectories:
            rows.append((episode_label(traj), replay.frames(traj, [0, traj.steps // 2, traj.steps])))
    return snapshot_grid(rows, path, title)
