"""taskspace plugin: Universal Robots UR5e and UR10e packs.

The packs in `packs/<id>/` were generated from Universal Robots' published standard DH
parameters by `taskspace_ur/generate.py`; re-run it to rebuild them. Installing this
distribution registers `pack_folders` in the entry-point group `taskspace.robots`, which is all
taskspace needs to find the robots.
"""

from pathlib import Path

UR_IDS = ("ur5e", "ur10e")


def pack_folders() -> list[Path]:
    """Entry point of group `taskspace.robots`: the UR pack folders."""
    here = Path(__file__).resolve().parent / "packs"
    return [here / robot_id for robot_id in UR_IDS]
