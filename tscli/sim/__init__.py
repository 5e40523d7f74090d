"""Headless PyBullet side of taskspace: a world of robots, obstacles and markers.

Used for the optional dynamic mode, to cross-check the batched torch feasibility verdicts
(`tscli.sim.verify`), for rendered snapshots and GIFs (`tscli.sim.render`), and as the naive
per-env baselines of `taskspace bench env` (`tscli.sim.naive_baseline`, the minimal loop, and
`tscli.sim.matched_baseline`, the same job as our env step done one env at a time).
"""

from tscli.sim.quiet import quiet_fds

with quiet_fds():
    # PyBullet's C module prints a build banner to stdout on first import; later imports reuse it.
    import pybullet  # noqa: F401
