"""Headless PyBullet side of taskspace: a world of robots, obstacles and markers.

Used for the optional dynamic mode, to cross-check the batched torch feasibility verdicts
(`tscli.sim.verify`), for rendered snapshots and GIFs (`tscli.sim.render`), and under the naive
per-env baselines of `taskspace bench env` (`tscli.bench.naive_baseline`,
`tscli.bench.matched_baseline`).
"""

from tscli.sim.quiet import quiet_fds

with quiet_fds():
    # PyBullet's C module prints a build banner to stdout on first import; later imports reuse it.
    import pybullet  # noqa: F401
