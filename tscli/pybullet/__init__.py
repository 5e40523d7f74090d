"""The PyBullet side of taskspace, and the only package that imports `pybullet`.

A headless world of robots, obstacles and markers (`world`, `robot_body`, `shapes`, `markers`)
serves the env's optional dynamic mode (`dynamics`) and its per-step cross-check of the torch
verdicts (`cross_check`), rendered episode replays, snapshots and GIFs (`render`, `replay`,
`cell_snapshots`), and the naive per-env baselines of `taskspace bench env`, which use the
module as `from tscli.pybullet import bullet`.
"""

from tscli.pybullet.quiet import quiet_fds

with quiet_fds():
    # PyBullet's C module prints a build banner to stdout on first import; later imports reuse it.
    import pybullet as bullet

__all__ = ["bullet"]
