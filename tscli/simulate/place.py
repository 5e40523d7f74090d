"""`simulate --place`: where should one robot stand? A reachability map over base positions.

    scores = reachability(process, pack, placement, env_cfg, region, grid)   # (M, M) targets with free IK
    best = best_positions(scores, count=3)

Candidate base positions lie on an M × M grid over the region [x0, x1] × [y0, y1] (the
placement's height and yaw kept). Each is scored fast by the number of targets that have a
collision-free IK solution there (`tscli.simulate.targets`, few restarts), 0 where the start
joints collide; the controllers then run on the best few (ROS-Industrial REACH's idea).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from tscli.simulate.setup import SimulationError, blocked, build_setups
from tscli.simulate.targets import target_solutions


@dataclass
class PlaceMap:
    """The reachability map.

    Attributes:
        xs, ys: (M,) grid coordinates (m). scores: (M, M) targets with a collision-free IK
            solution, scores[j, i] at (xs[i], ys[j]); -1 where the start joints collide.
        poses: (M, M, 4, 4) the candidate base poses. targets: the number of targets.
    """

    xs: np.ndarray
    ys: np.ndarray
    scores: np.ndarray
    poses: np.ndarray
    targets: int

    def best(self, count: int) -> list[tuple[int, int]]:
        """Grid indices (j, i) of the `count` best candidates: most targets, then nearest the
        region's centre."""
        M = self.xs.size
        jj, ii = np.meshgrid(np.arange(M), np.arange(M), indexing="ij")
        centre = (M - 1) / 2
        distance = ((jj - centre) ** 2 + (ii - centre) ** 2).ravel()
        order = np.lexsort((distance, -self.scores.ravel()))  # the last key sorts first
        return [(int(k // M), int(k % M)) for k in order[:count]]


def parse_region(text: str) -> tuple[float, float, float, float]:
    """"X0,X1,Y0,Y1" → floats with X0 < X1, Y0 < Y1; SimulationError otherwise."""
    try:
        x0, x1, y0, y1 = (float(v) for v in text.split(","))
    except ValueError:
        raise SimulationError(f"--place {text}: need four numbers X0,X1,Y0,Y1 (metres, cell frame); "
                              f"fix: e.g. --place -0.5,0.5,-0.5,0.5") from None
    if not (x0 < x1 and y0 < y1) or not all(np.isfinite([x0, x1, y0, y1])):
        raise SimulationError(f"--place {text}: need X0 < X1 and Y0 < Y1 (finite); fix: e.g. --place -0.5,0.5,-0.5,0.5")
    return x0, x1, y0, y1


def reachability(process, pack, placement, env_cfg, region: tuple[float, float, float, float], grid: int,
                 seed: int = 0, seeds: int = 8) -> PlaceMap:
    """Score every grid position (see the module docstring)."""
    from tscli.simulate.cell import base_pose

    x0, x1, y0, y1 = region
    xs, ys = np.linspace(x0, x1, grid), np.linspace(y0, y1, grid)
    origin = base_pose(placement)
    poses = np.repeat(np.repeat(origin[None, None], grid, 0), grid, 1)
    poses[..., 0, 3] = xs[None, :]
    poses[..., 1, 3] = ys[:, None]
    flat = list(poses.reshape(-1, 4, 4))
    setups = build_setups(process, [pack] * len(flat), [placement] * len(flat), env_cfg, base_poses=flat)
    scores = np.zeros(len(flat), dtype=np.int64)
    generator = torch.Generator().manual_seed(seed)
    for k, setup in enumerate(setups):
        if bool(blocked(setup.check(setup.start_q[None]))[0]):
            scores[k] = -1
            continue
        scores[k] = sum(s.reason is None for s in target_solutions(setup, generator, seeds=seeds))
    return PlaceMap(xs, ys, scores.reshape(grid, grid), poses, len(process.targets))


def heat_map(place: PlaceMap, path, title: str, best: list[tuple[int, int]]) -> None:
    """The reachability map as a PNG: targets with collision-free IK per base position."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.6, 4.0))
    dx = (place.xs[1] - place.xs[0]) / 2 if place.xs.size > 1 else 0.05
    dy = (place.ys[1] - place.ys[0]) / 2 if place.ys.size > 1 else 0.05
    data = np.ma.masked_less(place.scores, 0)
    im = ax.imshow(data, origin="lower", cmap="viridis", vmin=0, vmax=place.targets,
                   extent=(place.xs[0] - dx, place.xs[-1] + dx, place.ys[0] - dy, place.ys[-1] + dy))
    for j, i in best:
        ax.plot(place.xs[i], place.ys[j], "r+", markersize=10)
    ax.set_xlabel("base x (m)")
    ax.set_ylabel("base y (m)")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label="targets with collision-free IK")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
