"""The three robot packs that ship with taskspace, registered like any plugin's packs.

Each sub-folder is a pack (`robot.toml`, URDF, meshes). They were generated from kinematic
facts by `robot_packs/generate.py`; re-run it to rebuild them.
"""

from pathlib import Path

BUILTIN_IDS = ("lrmate200id4s", "crx10ia", "gofa5")


def pack_folders() -> list[Path]:
    """Entry point of group `taskspace.robots`: the built-in pack folders."""
    here = Path(__file__).resolve().parent
    return [here / robot_id for robot_id in BUILTIN_IDS]
