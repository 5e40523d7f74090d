"""Find robot packs: Python entry points (group `taskspace.robots`) and pack folders.

An entry point names a callable that returns an iterable of pack folders; the built-in packs are
registered that way too (see `robot_packs/__init__.py`). Pack folders are also searched, in this
order, on the paths given by the caller (`--robot-path`), in `TASKSPACE_ROBOT_PATH`
(os.pathsep-separated), and in the per-user data folder (`user_pack_dir()`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Iterable

from tscli.errors import PackError, RegistryError
from tscli.robots.pack import PACK_FILE, RobotPack, load_pack

ENTRY_POINT_GROUP = "taskspace.robots"
PATH_ENV = "TASKSPACE_ROBOT_PATH"


def user_pack_dir() -> Path:
    """Per-user pack folder: `$XDG_DATA_HOME/taskspace/robots` (default `~/.local/share/...`)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "taskspace" / "robots"


def search_path(extra: Iterable[str | Path] = ()) -> list[Path]:
    """The folders searched for packs, in priority order."""
    paths = [Path(p) for p in extra]
    paths += [Path(p) for p in os.environ.get(PATH_ENV, "").split(os.pathsep) if p]
    paths.append(user_pack_dir())
    return paths


def pack_folders_under(path: Path) -> list[Path]:
    """`path` itself if it is a pack, else its immediate sub-folders that are packs."""
    if (path / PACK_FILE).is_file():
        return [path]
    if not path.is_dir():
        return []
    return sorted(p for p in path.iterdir() if (p / PACK_FILE).is_file())


@dataclass
class Registry:
    """The packs found, by id, and the ones that failed to load (source, reason)."""

    packs: dict[str, RobotPack] = field(default_factory=dict)
    broken: list[tuple[str, str]] = field(default_factory=list)

    def get(self, robot_id: str) -> RobotPack:
        """The pack with this id, or RegistryError listing the known ids."""
        if robot_id in self.packs:
            return self.packs[robot_id]
        known = ", ".join(sorted(self.packs)) or "none"
        hint = ""
        for source, reason in self.broken:
            if robot_id in source or robot_id in reason:
                hint = f"; a pack that may be it is broken: {reason}"
        raise RegistryError(f"unknown robot {robot_id!r}; known robots: {known}{hint}")


def _candidates(extra_paths: Iterable[str | Path]) -> Iterable[tuple[str, Path | Exception]]:
    """(source, pack folder or the error that prevented listing it)."""
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        source = f"entry point {ep.name} ({ep.value})"
        try:
            folders = list(ep.load()())
        except Exception as exc:  # a broken plugin must not hide the others
            yield source, exc
            continue
        for folder in folders:
            yield source, Path(folder)
    for path in search_path(extra_paths):
        for folder in pack_folders_under(path):
            yield f"folder {folder}", folder


def _same_folder_key(folder: Path) -> Path:
    """A pack folder's identity: its resolved path (`P`, `./P/`, a symlink to it are one folder)."""
    try:
        return folder.resolve()
    except OSError:
        return folder.absolute()


def discover(extra_paths: Iterable[str | Path] = ()) -> Registry:
    """Load every pack that can be found; raise RegistryError if two different folders share one id.

    A folder reached more than once (`--robot-path P --robot-path ./P/`, `P` both in
    `TASKSPACE_ROBOT_PATH` and on the command line, an entry point's folder also on the path) is
    loaded once, from its first (highest-priority) source.
    """
    registry = Registry()
    sources: dict[str, str] = {}
    seen: set[Path] = set()
    for source, folder in _candidates(extra_paths):
        if isinstance(folder, Exception):
            registry.broken.append((source, f"{source}: {type(folder).__name__}: {folder}"))
            continue
        key = _same_folder_key(folder)
        if key in seen:
            continue
        seen.add(key)
        try:
            pack = load_pack(folder, source=source)
        except PackError as exc:
            registry.broken.append((source, str(exc)))
            continue
        if pack.id in registry.packs:
            first = registry.packs[pack.id]
            raise RegistryError(
                f"two packs have the id {pack.id!r}: {first.root} ({sources[pack.id]}) and "
                f"{pack.root} ({source}); rename one (robot.id in {PACK_FILE}) or remove it"
            )
        registry.packs[pack.id] = pack
        sources[pack.id] = source
    return registry


def get_pack(robot_id: str, extra_paths: Iterable[str | Path] = ()) -> RobotPack:
    """Shorthand: discover the packs and return the one with this id."""
    return discover(extra_paths).get(robot_id)
