"""Pack discovery: entry points, the search path (--robot-path, TASKSPACE_ROBOT_PATH, user folder),
duplicate ids and broken packs."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

import robot_packs
from tscli.errors import RegistryError
from tscli.robots import registry
from tscli.robots.pack import PACK_FILE
from tscli.robots.registry import ENTRY_POINT_GROUP, PATH_ENV, discover, get_pack, search_path, user_pack_dir

BUILTINS = ("lrmate200id4s", "crx10ia", "gofa5")
TEMPLATE = {p.name: p for p in robot_packs.pack_folders()}["gofa5"]


@pytest.fixture(autouse=True)
def isolated(tmp_path, monkeypatch):
    """No pack folders from the real user or environment leak into these tests."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv(PATH_ENV, raising=False)


def make_pack(folder: Path, robot_id: str) -> Path:
    """A valid pack at `folder` (a copy of the GoFa pack) with id `robot_id`."""
    shutil.copytree(TEMPLATE, folder)
    path = folder / PACK_FILE
    path.write_text(re.sub(r'^id = ".*"$', f'id = "{robot_id}"', path.read_text(), count=1, flags=re.MULTILINE))
    return folder


def test_builtins_come_from_the_entry_point():
    reg = discover()
    for robot_id in BUILTINS:
        assert reg.packs[robot_id].source.startswith("entry point builtin (robot_packs:pack_folders)")
    assert not [b for b in reg.broken if "builtin" in b[0]]


def test_search_path_order(tmp_path, monkeypatch):
    env_a, env_b = tmp_path / "env_a", tmp_path / "env_b"
    monkeypatch.setenv(PATH_ENV, os.pathsep.join([str(env_a), "", str(env_b)]))
    assert search_path([tmp_path / "cli"]) == [tmp_path / "cli", env_a, env_b, tmp_path / "xdg" / "taskspace" / "robots"]
    assert user_pack_dir() == tmp_path / "xdg" / "taskspace" / "robots"


def test_user_folder_default_is_under_home(monkeypatch, tmp_path):
    monkeypatch.delenv("XDG_DATA_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert user_pack_dir() == tmp_path / "home" / ".local" / "share" / "taskspace" / "robots"


def test_robot_path_folder_of_packs_and_pack_itself(tmp_path):
    make_pack(tmp_path / "many" / "extra_a", "extra_a")
    make_pack(tmp_path / "many" / "extra_b", "extra_b")
    (tmp_path / "many" / "not_a_pack").mkdir()
    single = make_pack(tmp_path / "single", "extra_c")
    reg = discover([tmp_path / "many", single])
    assert {"extra_a", "extra_b", "extra_c"} <= set(reg.packs)
    assert reg.packs["extra_a"].source == f"folder {tmp_path / 'many' / 'extra_a'}"
    assert reg.packs["extra_c"].root == single.resolve()
    assert set(BUILTINS) <= set(reg.packs)
    assert get_pack("extra_b", [tmp_path / "many"]).id == "extra_b"


def test_env_path_and_user_folder(tmp_path, monkeypatch):
    make_pack(tmp_path / "env_a" / "from_env_a", "from_env_a")
    make_pack(tmp_path / "env_b" / "from_env_b", "from_env_b")
    make_pack(user_pack_dir() / "from_user", "from_user")
    monkeypatch.setenv(PATH_ENV, os.pathsep.join([str(tmp_path / "env_a"), str(tmp_path / "env_b")]))
    reg = discover()
    assert {"from_env_a", "from_env_b", "from_user"} <= set(reg.packs)
    assert reg.packs["from_user"].source == f"folder {user_pack_dir() / 'from_user'}"
    monkeypatch.delenv(PATH_ENV)
    assert "from_env_a" not in discover().packs


def test_duplicate_ids_name_both_sources(tmp_path, monkeypatch):
    first = make_pack(tmp_path / "cli" / "one", "twin")
    second = make_pack(tmp_path / "env" / "two", "twin")
    monkeypatch.setenv(PATH_ENV, str(tmp_path / "env"))
    with pytest.raises(RegistryError) as info:
        discover([tmp_path / "cli"])
    message = str(info.value)
    assert "'twin'" in message and str(first.resolve()) in message and str(second.resolve()) in message


def test_duplicate_of_a_builtin_names_the_entry_point(tmp_path):
    shutil.copytree(TEMPLATE, tmp_path / "cli" / "gofa5_copy")
    with pytest.raises(RegistryError) as info:
        discover([tmp_path / "cli"])
    message = str(info.value)
    assert "'gofa5'" in message and "entry point builtin" in message
    assert str((tmp_path / "cli" / "gofa5_copy").resolve()) in message and str(TEMPLATE) in message


def test_broken_pack_is_reported_and_hides_nothing(tmp_path):
    make_pack(tmp_path / "cli" / "good", "good")
    broken = make_pack(tmp_path / "cli" / "bad", "bad")
    toml = broken / PACK_FILE
    toml.write_text(toml.read_text().replace("payload_kg =", "payload =", 1))
    reg = discover([tmp_path / "cli"])
    assert {"good", *BUILTINS} <= set(reg.packs) and "bad" not in reg.packs
    [(source, reason)] = [b for b in reg.broken if "bad" in b[0]]
    assert source == f"folder {broken}"
    assert str(toml.resolve()) in reason and "datasheet.payload_kg" in reason and "missing" in reason
    with pytest.raises(RegistryError, match="unknown robot 'bad'.*broken.*datasheet.payload_kg"):
        reg.get("bad")


def test_broken_entry_point_is_reported_and_hides_nothing(monkeypatch):
    real = registry.entry_points
    bad = EntryPoint(name="zz_broken", value="no_such_module_xyz:pack_folders", group=ENTRY_POINT_GROUP)

    def with_broken(group):
        return list(real(group=group)) + [bad]

    monkeypatch.setattr(registry, "entry_points", with_broken)
    reg = discover()
    assert set(BUILTINS) <= set(reg.packs)
    [(source, reason)] = [b for b in reg.broken if "zz_broken" in b[0]]
    assert "no_such_module_xyz" in reason and "ModuleNotFoundError" in reason


def test_unknown_id_lists_known(tmp_path):
    with pytest.raises(RegistryError, match=r"unknown robot 'nope'; known robots: .*crx10ia.*gofa5"):
        get_pack("nope")


def test_installed_distribution_entry_point_is_discovered(tmp_path):
    """A real (fake) installed distribution on sys.path: its entry point adds its pack; no pip involved."""
    site = tmp_path / "site"
    make_pack(site / "fakebot_data" / "fakebot6", "fakebot6")
    (site / "fakebot.py").write_text(
        "from pathlib import Path\n\n"
        "def pack_folders():\n"
        "    return [Path(__file__).parent / 'fakebot_data' / 'fakebot6']\n"
    )
    dist = site / "fakebot-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakebot\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nfake = fakebot:pack_folders\n")
    env = dict(os.environ, PYTHONPATH=str(site), XDG_DATA_HOME=str(tmp_path / "xdg"))
    env.pop(PATH_ENV, None)
    out = subprocess.run([sys.executable, "-m", "tscli", "robots", "--json"], capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    robots = {r["id"]: r for r in json.loads(out.stdout)["robots"]}
    assert robots["fakebot6"]["source"] == "entry point fake (fakebot:pack_folders)"
    assert set(BUILTINS) <= set(robots)


# ---------------------------------------------------------------- one folder reached twice (issue 15, row 14)


def test_a_folder_reached_twice_is_loaded_once(tmp_path, monkeypatch):
    folder = tmp_path / "packs"
    make_pack(folder / "extra_a", "extra_a")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "alias").symlink_to(folder)
    for extra, env in (([folder, folder], None),                   # --robot-path P --robot-path P
                       ([folder, "./packs/"], None),               # P and ./P/
                       ([folder], str(folder)),                    # TASKSPACE_ROBOT_PATH=P and --robot-path P
                       ([folder, folder / "extra_a"], None),       # the folder of packs and the pack itself
                       ([tmp_path / "alias", folder], None)):      # a symlink to P
        if env is None:
            monkeypatch.delenv(PATH_ENV, raising=False)
        else:
            monkeypatch.setenv(PATH_ENV, env)
        reg = discover(extra)
        assert reg.packs["extra_a"].source == f"folder {Path(extra[0]) / 'extra_a'}"  # the first source wins
        assert not reg.broken


def test_a_builtin_folder_on_the_search_path_is_not_a_duplicate():
    reg = discover([TEMPLATE])
    assert reg.packs["gofa5"].source.startswith("entry point builtin")


def test_a_real_clash_names_two_different_folders(tmp_path):
    one = make_pack(tmp_path / "a" / "twin", "twin")
    two = make_pack(tmp_path / "b" / "twin", "twin")
    with pytest.raises(RegistryError) as info:
        discover([tmp_path / "a", tmp_path / "a", one, tmp_path / "b"])
    assert str(info.value).startswith(f"two packs have the id 'twin': {one.resolve()} (folder {one}) and "
                                      f"{two.resolve()} (folder {two});")


# ---------------------------------------------------------------- a named path that is no folder (issue 28, row 8)


def test_a_robot_path_that_is_missing_or_a_file_is_refused_naming_it(tmp_path):
    pack = make_pack(tmp_path / "packs" / "extra_a", "extra_a")
    (tmp_path / "notes.txt").write_text("x")
    cases = [(tmp_path / "nope", f"--robot-path {tmp_path / 'nope'}: no such folder; fix: give a folder that holds "
                                 f"robot packs, or a pack folder (one with {PACK_FILE})"),
             (tmp_path / "notes.txt", f"--robot-path {tmp_path / 'notes.txt'}: is a file, not a folder; fix: give a "
                                      "folder that holds robot packs"),
             (pack / PACK_FILE, f"--robot-path {pack / PACK_FILE}: is a file, not a folder; fix: give the pack's "
                                f"folder, {pack}")]
    for path, says in cases:
        with pytest.raises(RegistryError) as info:
            discover([tmp_path / "packs", path])
        assert str(info.value).startswith(says), str(info.value)


def test_an_environment_entry_that_is_no_folder_is_refused_and_the_user_folder_may_be_absent(tmp_path, monkeypatch):
    assert not user_pack_dir().exists()
    assert set(BUILTINS) <= set(discover().packs)  # no user folder: nothing to say
    monkeypatch.setenv(PATH_ENV, str(tmp_path / "gone"))
    message = f"{PATH_ENV} entry {tmp_path / 'gone'}: no such folder; fix: remove it from {PATH_ENV}"
    with pytest.raises(RegistryError, match=re.escape(message)):
        discover()
    # a Ray worker gets the environment's entries among its paths (`worker_robot_paths`): named the same
    with pytest.raises(RegistryError, match=re.escape(message)):
        discover([tmp_path / "gone"])
