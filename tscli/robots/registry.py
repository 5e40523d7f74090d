"""Find robot packs: Python entry points (group `taskspace.robots`) and pack folders.

An entry point names a callable that returns an iterable of pack folders; the built-in packs are
registered that way too (see `robot_packs/__init__.py`). Pack folders are also searched, in this
order, on the paths given by the caller (`--robot-path`), in `TASKSPACE_ROBOT_PATH`
(os.pathsep-separated), and in the per-user data folder (`user_pack_dir()`). A path the user
named (`--robot-path`, `TASKSPACE_ROBOT_PATH`) must be a folder; the user folder may be absent.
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
    return [path for path, _ in _named_search_path(extra)]


def _named_search_path(extra: Iterable[str | Path]) -> list[tuple[Path, str | None]]:
    """(folder, where the user named it: "--robot-path" or PATH_ENV; None for the user folder)."""
    env = [Path(p) for p in os.environ.get(PATH_ENV, "").split(os.pathsep) if p]
    env_keys = {_same_folder_key(p) for p in env}
    # the caller's paths may hold the environment's entries too (a Ray worker's, `worker_robot_paths`)
    paths = [(Path(p), PATH_ENV if _same_folder_key(Path(p)) in env_keys else "--robot-path") for p in extra]
    paths += [(p, PATH_ENV) for p in env]
    paths.append((user_pack_dir(), None))
    return paths


def check_search_folder(path: Path, named_by: str) -> None:
    """RegistryError unless `path`, a folder the user named (`named_by`: "--robot-path" or
    PATH_ENV), is a folder: a missing path or a file there would add no pack, silently."""
    if path.is_dir():
        return
    if path.name == PACK_FILE and path.is_file():
        fix = f"give the pack's folder, {path.parent}"
    elif named_by == PATH_ENV:
        fix = f"remove it from {PATH_ENV}, or make it a folder of robot packs"
    else:
        fix = f"give a folder that holds robot packs, or a pack folder (one with {PACK_FILE})"
    what = "is a file, not a folder" if path.exists() else "no such folder"
    label = f"{PATH_ENV} entry" if named_by == PATH_ENV else named_by
    raise RegistryError(f"{label} {path}: {what}; fix: {fix}")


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
    for path, named_by in _named_search_path(extra_paths):
        if named_by is not None:
            check_search_folder(path, named_by)
        for folder in pack_folders_under(path):
            yield f"folder {folder}", folder


def _same_folder_key(folder: Path) -> Path:
    """A pack folder's identity: its resolved path (`P`, `./P/`, a symlink to it are one folder)."""
    try:
        return folder.resolve()
    except OSError:
        return folder.absolute()


def discover(extra_paths: Iterable[str | Path] = ()) -> Registry:
    """Load every pack that can be found; raise RegistryError if two different folders share one id,
    or if a folder of `extra_paths` or `TASKSPACE_ROBOT_PATH` is missing or a file
    (`check_search_folder`; the user folder may be absent).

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


def robot_ids(value: str, registry_ids: Iterable[str], option: str = "--robot") -> list[str]:
    """The robots a `--robot ID,ID|all` value names: `all` → `registry_ids`; else the
    comma-separated ids, blanks dropped (not checked against the registry here).

    Raises:
        RegistryError: the value names no robot ("", ",", " ").
    """
    if value == "all":
        return list(registry_ids)
    ids = [r.strip() for r in value.split(",") if r.strip()]
    if not ids:
        raise RegistryError(f"{option} {value!r}: no robot given; fix: {option} ID (several comma-separated) or "
                            f"{option} all (`taskspace robots` lists the ids)")
    return ids


def get_pack(robot_id: str, extra_paths: Iterable[str | Path] = ()) -> RobotPack:
    """Shorthand: discover the packs and return the one with this id."""
    return discover(extra_paths).get(robot_id)
