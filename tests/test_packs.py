"""Robot packs: the built-ins load with the facts' frames and limits, and broken packs are refused.

Reference values come from tests/data/builtin_facts.toml (copied from the facts file).
"""

from __future__ import annotations

import math
import re
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet
import pytest
import pytorch_kinematics as pk
import torch

import robot_packs
from tscli.errors import PackError
from tscli.robots.pack import PACK_FILE, RobotPack, load_pack

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parent.parent
FACTS = tomllib.loads((DATA / "builtin_facts.toml").read_text())
BUILTINS = ("lrmate200id4s", "crx10ia", "gofa5")
UR_PACKS = REPO / "plugins" / "taskspace-ur" / "taskspace_ur" / "packs"
ALL_FOLDERS = {p.name: p for p in robot_packs.pack_folders()} | {i: UR_PACKS / i for i in ("ur5e", "ur10e")}


@pytest.fixture(scope="module")
def packs() -> dict[str, RobotPack]:
    return {robot_id: load_pack(folder) for robot_id, folder in ALL_FOLDERS.items()}


def test_builtins_are_registered_in_order():
    assert tuple(p.name for p in robot_packs.pack_folders()) == BUILTINS
    assert all((p / PACK_FILE).is_file() for p in robot_packs.pack_folders())


@pytest.mark.parametrize("robot_id", BUILTINS)
def test_builtin_matches_facts(packs, robot_id):
    pack, facts = packs[robot_id], FACTS[robot_id]
    assert pack.id == robot_id and pack.dof == 6 and pack.model == facts["model"]
    assert (pack.base_link, pack.flange_link, pack.tool_link) == ("base_link", "flange", "tool0")
    assert pack.urdf.is_absolute() and pack.urdf.is_file()
    assert pack.joint_names == tuple(facts["joint_names"])
    np.testing.assert_allclose(pack.lower, np.radians(facts["lower_deg"]), atol=1e-8)
    np.testing.assert_allclose(pack.upper, np.radians(facts["upper_deg"]), atol=1e-8)
    np.testing.assert_allclose(pack.velocity, np.radians(facts["max_velocity_deg_s"]), atol=1e-8)
    assert pack.datasheet.reach_m == pytest.approx(facts["reach_mm"] / 1000)
    assert pack.datasheet.payload_kg == pytest.approx(facts["payload_kg"])
    assert pack.datasheet.repeatability_mm == pytest.approx(facts["repeatability_mm_plusminus"])
    assert all(lo <= q <= hi for lo, q, hi in zip(pack.lower, pack.home, pack.upper))


def test_limits_beyond_180_deg_are_not_wrapped(packs):
    lrmate, crx = packs["lrmate200id4s"], packs["crx10ia"]
    assert lrmate.lower[5] == pytest.approx(-2 * math.pi) and lrmate.upper[5] == pytest.approx(2 * math.pi)
    assert crx.lower[5] == pytest.approx(math.radians(-225)) and crx.upper[5] == pytest.approx(math.radians(225))
    assert crx.upper[2] == pytest.approx(math.radians(251))  # J3 up to 251 deg
    for robot_id, pack in packs.items():  # the URDF says the same as robot.toml
        limits = {j.get("name"): j.find("limit") for j in ET.parse(pack.urdf).getroot().findall("joint")}
        for i, name in enumerate(pack.joint_names):
            assert float(limits[name].get("lower")) == pytest.approx(pack.lower[i], abs=1e-8), (robot_id, name)
            assert float(limits[name].get("upper")) == pytest.approx(pack.upper[i], abs=1e-8), (robot_id, name)


@pytest.mark.parametrize("robot_id", list(ALL_FOLDERS))
def test_pybullet_loads_urdf(packs, robot_id):
    pack = packs[robot_id]
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(pack.urdf), useFixedBase=True, physicsClientId=client)
        infos = [pybullet.getJointInfo(body, j, physicsClientId=client)
                 for j in range(pybullet.getNumJoints(body, physicsClientId=client))]
        movable = [info for info in infos if info[2] == pybullet.JOINT_REVOLUTE]
        assert tuple(info[1].decode() for info in movable) == pack.joint_names
        np.testing.assert_allclose([info[8] for info in movable], pack.lower, atol=1e-8)
        np.testing.assert_allclose([info[9] for info in movable], pack.upper, atol=1e-8)
        links = {info[12].decode() for info in infos}
        assert {pack.flange_link, pack.tool_link} <= links
        for link in pack.links:  # every collision link got its mesh as a collision shape
            index = [info[12].decode() for info in infos].index(link.link) if link.link in links else -1
            assert pybullet.getCollisionShapeData(body, index, physicsClientId=client), link.link
    finally:
        pybullet.disconnect(client)


def _rotation(rpy) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


@pytest.mark.parametrize("robot_id", list(ALL_FOLDERS))
def test_tool0_z_is_flange_x(packs, robot_id):
    pack = packs[robot_id]
    text = pack.urdf.read_text()
    rng = np.random.default_rng(3)
    q = torch.as_tensor(rng.uniform(pack.lower, pack.upper, size=(32, pack.dof)))
    poses = {}
    for frame in (pack.flange_link, pack.tool_link):
        chain = pk.build_serial_chain_from_urdf(text, frame, pack.base_link).to(dtype=torch.float64)
        assert tuple(chain.get_joint_parameter_names()) == pack.joint_names
        poses[frame] = chain.forward_kinematics(q).get_matrix().numpy()
    flange, tool0 = poses[pack.flange_link], poses[pack.tool_link]
    # 1e-6: pytorch-kinematics turns URDF rpy into rotations in float32 even for a float64 chain.
    np.testing.assert_allclose(tool0[:, :3, 2], flange[:, :3, 0], atol=1e-6)  # tool0 z = flange x
    np.testing.assert_allclose(tool0[:, :3, 3], flange[:, :3, 3], atol=1e-9)  # same origin
    if robot_id in FACTS:  # and the fixed rotation is the facts' tool0-in-flange rpy
        relative = np.swapaxes(flange[:, :3, :3], 1, 2) @ tool0[:, :3, :3]
        expected = _rotation(FACTS[robot_id]["tool0_rpy_in_flange_rad"])
        np.testing.assert_allclose(relative, np.broadcast_to(expected, relative.shape), atol=1e-6)


# ---- broken packs --------------------------------------------------------------------------------


@pytest.fixture
def pack_copy(tmp_path) -> Path:
    """A private copy of the LR Mate pack to break."""
    folder = tmp_path / "lrmate200id4s"
    shutil.copytree(ALL_FOLDERS["lrmate200id4s"], folder)
    return folder


def _edit(folder: Path, pattern: str, replacement: str) -> None:
    path = folder / PACK_FILE
    text, n = re.subn(pattern, replacement, path.read_text(), count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    path.write_text(text)


def _error(folder: Path) -> str:
    with pytest.raises(PackError) as info:
        load_pack(folder)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_copy_loads(pack_copy):
    assert load_pack(pack_copy).id == "lrmate200id4s"


def test_missing_robot_toml(pack_copy):
    (pack_copy / PACK_FILE).unlink()
    message = _error(pack_copy)
    assert str(pack_copy / PACK_FILE) in message and "not found" in message


def test_bad_toml(pack_copy):
    (pack_copy / PACK_FILE).write_text("format_version = 1\n[robot\nid = 'x'\n")
    message = _error(pack_copy)
    assert str(pack_copy / PACK_FILE) in message and "not valid TOML" in message


@pytest.mark.parametrize(
    "pattern, replacement, field, problem",
    [
        (r"^model = .*$", "", "robot.model", "missing"),
        (r"^format_version = .*$", "", "format_version", "missing"),
        (r"^payload_kg = .*$", "", "datasheet.payload_kg", "missing"),
        (r"^dof = .*$", 'dof = "six"', "robot.dof", "expected int"),
        (r"^reach_m = .*$", 'reach_m = "far"', "datasheet.reach_m", "expected float"),
        (r"^names = .*$", "names = 6", "joints.names", "expected list"),
        (r"^format_version = .*$", "format_version = 99", "format_version", "version 1"),
        (r"^lower_rad = .*$", "lower_rad = [-1.0, -1.0, -1.0, -1.0, -1.0]", "joints.lower_rad", "expected 6 numbers"),
        (r"^velocity_rad_s = .*$", "velocity_rad_s = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]",
         "joints.velocity_rad_s", "expected 6 numbers"),
        (r"^home_rad = .*$", 'home_rad = [0.0, 0.0, 0.0, 0.0, 0.0, "zero"]', "joints.home_rad", "finite numbers"),
        (r"^lower_rad = \[-2.967059728", "lower_rad = [2.967059728", "joints.lower_rad", "not below upper"),
        (r"^velocity_rad_s = \[8.028514559", "velocity_rad_s = [0.0", "joints.velocity_rad_s", "> 0"),
        (r"^home_rad = \[0.0", "home_rad = [4.0", "joints.home_rad", "outside"),
        (r'^tool_link = .*$', 'tool_link = "tool9"', "robot.tool_link", "'tool9' is not in robot.urdf"),
        (r'^base_link = .*$', 'base_link = "world"', "robot.base_link", "not in robot.urdf"),
        (r'^names = \["joint_1"', 'names = ["joint_9"', "joints.names", "'joint_9' is not a movable joint"),
        (r'^names = \["joint_1"', 'names = ["flange-tool0"', "joints.names", "not a movable joint"),
        (r'^name = "link_3"$', 'name = "link_33"', "collision.links[3].name", "'link_33' is not in robot.urdf"),
        (r'^capsules = \[\n  \{ p0 = \[[^\]]*\]', "capsules = [\n  { p0 = [0.0, 0.0]",
         "collision.links[0].capsules[0].p0", "expected 3 numbers"),
        (r"radius = [0-9.]+", "radius = -0.1", "collision.links[0].capsules[0].radius", "> 0"),
        (r'^  \["link_1", "link_2"\]', '  ["link_1", "link_99"]', "collision.allowed_pairs[", "'link_99'"),
        (r'^  \["link_1", "link_2"\]', '  ["link_1"]', "collision.allowed_pairs[", "expected [link, link]"),
    ],
)
def test_broken_field(pack_copy, pattern, replacement, field, problem):
    _edit(pack_copy, pattern, replacement)
    message = _error(pack_copy)
    assert str(pack_copy / PACK_FILE) in message
    assert f"field '{field}" in message and problem in message, message


def test_exact_pairs_load_and_leave_the_capsule_check(pack_copy):
    _edit(pack_copy, r"^allowed_pairs = \[", 'exact_pairs = [["link_2", "link_6"]]\nallowed_pairs = [')
    pack = load_pack(pack_copy)
    assert pack.exact_pairs == frozenset({("link_2", "link_6")})
    assert ("link_2", "link_6") in pack.checked_pairs()  # still checked: by the exact check


@pytest.mark.parametrize("pair, problem", [
    ('["link_1", "link_2"]', "also in collision.allowed_pairs"),
    ('["link_2", "link_66"]', "'link_66' has no collision geometry"),
    ('["link_2"]', "expected [link, link]"),
])
def test_broken_exact_pairs(pack_copy, pair, problem):
    _edit(pack_copy, r"^allowed_pairs = \[", f"exact_pairs = [{pair}]\nallowed_pairs = [")
    message = _error(pack_copy)
    assert "field 'collision.exact_pairs" in message and problem in message, message


def test_missing_urdf(pack_copy):
    (pack_copy / "robot.urdf").unlink()
    message = _error(pack_copy)
    assert str(pack_copy / PACK_FILE) in message and "'robot.urdf'" in message
    assert str(pack_copy / "robot.urdf") in message and "does not exist" in message


def test_urdf_not_xml(pack_copy):
    (pack_copy / "robot.urdf").write_text("<robot name='x'><link></robot>")
    message = _error(pack_copy)
    assert str(pack_copy / "robot.urdf") in message and "not valid XML" in message


def test_missing_mesh(pack_copy):
    (pack_copy / "meshes" / "link_3.stl").unlink()
    message = _error(pack_copy)
    assert str(pack_copy / PACK_FILE) in message and "collision.links[3].mesh" in message
    assert str(pack_copy / "meshes" / "link_3.stl") in message and "does not exist" in message


def test_home_outside_limits_names_joint(pack_copy):
    _edit(pack_copy, r"^home_rad = \[0.0, 0.0, 0.0, 0.0, -1.570796327, 0.0\]",
          "home_rad = [0.0, 0.0, 0.0, 0.0, -1.570796327, 7.0]")
    message = _error(pack_copy)
    assert "joints.home_rad" in message and "joint_6" in message and "outside" in message


FCL_CHECK = """
[collision.fcl_check]
samples = 100
seed = 0
self_collision = { fcl = 10, capsules = 12, missed = 0, false_alarms = 2 }
floor_violation = { fcl = 20, capsules = 20, missed = 0, false_alarms = 0 }
"""


def test_recorded_fcl_check_loads(pack_copy):
    assert load_pack(pack_copy).fcl_check is None  # the built-ins record none
    with open(pack_copy / PACK_FILE, "a") as fh:
        fh.write(FCL_CHECK)
    check = load_pack(pack_copy).fcl_check
    assert check.samples == 100 and check.self_collision.false_alarms == 2
    assert check.false_alarm_rate("self_collision") == pytest.approx(2 / 90)


TWO_LEVEL = """obstacles = 6
obstacle_collision = { fcl = 30, capsules = 33, missed = 0, false_alarms = 3, exact_missed = 0, exact_false_alarms = 0 }
bloat_mm = { base_link = 12.5, link_6 = 3.0 }
"""


def test_recorded_two_level_figures_load(pack_copy):
    with open(pack_copy / PACK_FILE, "a") as fh:
        fh.write(FCL_CHECK + TWO_LEVEL)
    check = load_pack(pack_copy).fcl_check
    assert check.categories() == ("self_collision", "floor_violation", "obstacle_collision")
    assert check.self_collision.exact_missed is None and check.obstacle_collision.exact_false_alarms == 0
    assert check.obstacles == 6 and check.bloat_mm == {"base_link": 12.5, "link_6": 3.0}


@pytest.mark.parametrize("old, new, field, problem", [
    ("base_link = 12.5", "base_link = -1", "collision.fcl_check.bloat_mm.base_link", "distance in mm"),
    ("exact_missed = 0", "exact_missed = 31", "collision.fcl_check.obstacle_collision", "must not exceed"),
    ("obstacles = 6", "obstacles = true", "collision.fcl_check.obstacles", "expected int"),
])
def test_broken_two_level_figures(pack_copy, old, new, field, problem):
    with open(pack_copy / PACK_FILE, "a") as fh:
        fh.write(FCL_CHECK + TWO_LEVEL.replace(old, new, 1))
    message = _error(pack_copy)
    assert f"field '{field}" in message and problem in message, message


@pytest.mark.parametrize("old, new, field, problem", [
    ("samples = 100", "samples = 0", "collision.fcl_check.samples", "at least 1"),
    ("missed = 0, false_alarms = 2", "missed = 11, false_alarms = 2", "collision.fcl_check.self_collision",
     "must not exceed"),
    ("fcl = 10, capsules", "capsules", "collision.fcl_check.self_collision.fcl", "missing"),
    ("fcl = 20", "fcl = 200", "collision.fcl_check.floor_violation.fcl", "whole number in [0, 100]"),
])
def test_broken_fcl_check(pack_copy, old, new, field, problem):
    with open(pack_copy / PACK_FILE, "a") as fh:
        fh.write(FCL_CHECK.replace(old, new, 1))
    message = _error(pack_copy)
    assert f"field '{field}" in message and problem in message, message


# ---- the URDF's root (robot.root_link, root_to_base_*) ------------------------------------------


def test_root_defaults_to_the_base(packs):
    for pack in packs.values():  # no pack in the repository records a root: the base is the root
        assert pack.root_frame == pack.base_link
        np.testing.assert_array_equal(pack.root_to_base(), np.eye(4))


def _root_fields(folder: Path, lines: str) -> None:
    _edit(folder, r'^tool_link = "tool0"$', 'tool_link = "tool0"\n' + lines)


def test_root_fields_load_and_map_poses(pack_copy):
    _root_fields(pack_copy, 'root_link = "pedestal"\nroot_to_base_xyz_m = [0.1, 0.0, 0.9]\n'
                            "root_to_base_quat_xyzw = [0.0, 0.0, 0.707106781, 0.707106781]")
    pack = load_pack(pack_copy)
    assert pack.root_frame == "pedestal"
    assert math.isclose(sum(q * q for q in pack.root_to_base_quat_xyzw), 1.0, abs_tol=1e-15)  # normalised
    point = np.eye(4)
    point[:3, 3] = (0.1, 1.0, 0.9)  # 1 m along the root's y = 1 m along the base's x
    np.testing.assert_allclose(pack.to_base_frame(point)[:3, 3], (1.0, 0.0, 0.0), atol=1e-8)


@pytest.mark.parametrize("lines, field, problem", [
    ('root_link = "pedestal"\nroot_to_base_quat_xyzw = [0.0, 0.0, 0.0, 2.0]', "robot.root_to_base_quat_xyzw",
     "norm 2"),
    ('root_link = "pedestal"\nroot_to_base_xyz_m = [0.0, 0.9]', "robot.root_to_base_xyz_m", "expected 3 numbers"),
    ('root_link = "pedestal"\nroot_to_base_xyz_m = [0.0, 0.0, "up"]', "robot.root_to_base_xyz_m", "finite numbers"),
    ("root_to_base_xyz_m = [0.0, 0.0, 0.9]", "robot.root_to_base_xyz_m", "must be the identity"),
    ('root_link = "link_3"', "robot.root_link", "'link_3' is a link of robot.urdf"),
    ('root_link = ""', "robot.root_link", "non-empty"),
    ("root_link = 3", "robot.root_link", "expected str"),
])
def test_broken_root_fields(pack_copy, lines, field, problem):
    _root_fields(pack_copy, lines)
    message = _error(pack_copy)
    assert str(pack_copy / PACK_FILE) in message
    assert f"field '{field}'" in message and problem in message, message
