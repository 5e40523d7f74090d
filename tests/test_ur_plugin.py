"""The taskspace-ur plugin: UR5e/UR10e packs built from UR's DH parameters, found via its entry point.

The DH reference is tests/data/ur_dh.toml (a copy of Universal Robots' published parameters);
the forward kinematics we compare against is the DH product computed here with numpy.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import tomllib
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import numpy as np
import pybullet
import pytest
import pytorch_kinematics as pk
import torch

from tscli.robots import registry
from tscli.robots.pack import load_pack
from tscli.robots.registry import PATH_ENV, discover

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parent.parent
PLUGIN = REPO / "plugins" / "taskspace-ur"
PACKS = PLUGIN / "taskspace_ur" / "packs"
DH = tomllib.loads((DATA / "ur_dh.toml").read_text())
UR_IDS = ("ur5e", "ur10e")
BUILTINS = ("lrmate200id4s", "crx10ia", "gofa5")


def plugin_installed() -> bool:
    try:
        distribution("taskspace-ur")
    except PackageNotFoundError:
        return False
    return True


needs_plugin = pytest.mark.skipif(not plugin_installed(), reason="taskspace-ur not installed (make test installs it)")


@pytest.fixture(autouse=True)
def isolated(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv(PATH_ENV, raising=False)


def dh_fk(params: dict, q: np.ndarray) -> np.ndarray:
    """(B, 4, 4) pose of DH frame 6 in frame 0 for q (B, 6): prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    B = q.shape[0]
    T = np.broadcast_to(np.eye(4), (B, 4, 4)).copy()
    for i in range(6):
        c, s = np.cos(q[:, i]), np.sin(q[:, i])
        rz = np.zeros((B, 4, 4))
        rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1] = c, -s, s, c
        rz[:, 2, 2] = rz[:, 3, 3] = 1.0
        ca, sa = math.cos(params["alpha"][i]), math.sin(params["alpha"][i])
        fixed = np.array([[1, 0, 0, params["a"][i]], [0, ca, -sa, 0], [0, sa, ca, params["d"][i]], [0, 0, 0, 1.0]])
        T = T @ rz @ fixed  # Tz(d) Tx(a) Rx(alpha) folded into one matrix
    return T


def test_dh_fk_sanity():
    """The reference itself: UR5e at zero is stretched along -x at height d1 - d5."""
    p = DH["ur5e"]
    T = dh_fk(p, np.zeros((1, 6)))[0]
    expected = [p["a"][1] + p["a"][2], -(p["d"][3] + p["d"][5]), p["d"][0] - p["d"][4]]
    np.testing.assert_allclose(T[:3, 3], expected, atol=1e-8)


@pytest.mark.parametrize("robot_id", UR_IDS)
def test_tool0_fk_matches_dh(robot_id):
    pack = load_pack(PACKS / robot_id)
    chain = pk.build_serial_chain_from_urdf(pack.urdf.read_text(), "tool0", "base_link").to(dtype=torch.float64)
    assert tuple(chain.get_joint_parameter_names()) == pack.joint_names
    rng = np.random.default_rng(11)
    q = np.concatenate([np.zeros((1, 6)), rng.uniform(pack.lower, pack.upper, size=(200, 6))])
    got = chain.forward_kinematics(torch.as_tensor(q)).get_matrix().numpy()
    want = dh_fk(DH[robot_id], q)
    assert np.abs(got[:, :3, 3] - want[:, :3, 3]).max() <= 1e-6
    assert np.abs(got[:, :3, :3] - want[:, :3, :3]).max() <= 1e-6


@pytest.mark.parametrize("robot_id", UR_IDS)
def test_tool0_pybullet_matches_dh(robot_id):
    pack = load_pack(PACKS / robot_id)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(pack.urdf), useFixedBase=True, physicsClientId=client)
        infos = [pybullet.getJointInfo(body, j, physicsClientId=client)
                 for j in range(pybullet.getNumJoints(body, physicsClientId=client))]
        movable = [i for i, info in enumerate(infos) if info[1].decode() in pack.joint_names]
        tool0 = next(i for i, info in enumerate(infos) if info[12].decode() == "tool0")
        q = np.random.default_rng(5).uniform(pack.lower, pack.upper, size=(20, 6))
        want = dh_fk(DH[robot_id], q)
        for b in range(len(q)):
            for j, value in zip(movable, q[b]):
                pybullet.resetJointState(body, j, value, physicsClientId=client)
            state = pybullet.getLinkState(body, tool0, computeForwardKinematics=True, physicsClientId=client)
            assert np.abs(np.array(state[4]) - want[b, :3, 3]).max() <= 1e-4
            rot = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            assert np.abs(rot - want[b, :3, :3]).max() <= 1e-4
    finally:
        pybullet.disconnect(client)


@pytest.mark.parametrize("robot_id", UR_IDS)
def test_pack_limits_and_datasheet_from_dh(robot_id):
    pack, p = load_pack(PACKS / robot_id), DH[robot_id]
    assert pack.vendor == "Universal Robots" and pack.model == p["model"] and pack.dof == p["dof"]
    assert (pack.base_link, pack.flange_link, pack.tool_link) == ("base_link", "flange", "tool0")
    np.testing.assert_allclose(pack.lower, np.radians(p["lower_deg"]), atol=1e-8)
    np.testing.assert_allclose(pack.upper, np.radians(p["upper_deg"]), atol=1e-8)
    assert pack.lower[0] == pytest.approx(-2 * math.pi)  # +-360 kept, not wrapped
    assert (pack.lower[2], pack.upper[2]) == pytest.approx((-math.pi, math.pi))  # elbow +-180
    np.testing.assert_allclose(pack.velocity, np.radians(p["max_velocity_deg_s"]), atol=1e-8)
    assert pack.datasheet.reach_m == pytest.approx(p["reach_mm"] / 1000)
    assert pack.datasheet.payload_kg == pytest.approx(p["payload_kg"])
    assert pack.datasheet.repeatability_mm == pytest.approx(p["repeatability_mm_plusminus"])
    assert [link.link for link in pack.links] == ["base_link", "shoulder_link", "upper_arm_link", "forearm_link",
                                                    "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    assert pack.checked_pairs()  # some pairs stay checked


@needs_plugin
def test_committed_urdf_is_what_the_generator_writes():
    from taskspace_ur.dh import load_dh
    from taskspace_ur.generate import urdf_text

    arms = load_dh(DATA / "ur_dh.toml")
    for robot_id in UR_IDS:
        assert (PACKS / robot_id / "robot.urdf").read_text() == urdf_text(arms[robot_id]), robot_id


@needs_plugin
def test_generator_builds_a_loadable_pack(tmp_path):
    from taskspace_ur.dh import load_dh
    from taskspace_ur.generate import build

    folder = build(load_dh(DATA / "ur_dh.toml")["ur5e"], tmp_path, acm_samples=200)
    pack = load_pack(folder)
    assert pack.id == "ur5e" and [p.name for p in tmp_path.iterdir()] == ["ur5e"]  # no staging left
    capsules = {link.link: link.capsules[0] for link in pack.links}
    upper_arm = capsules["upper_arm_link"]
    assert upper_arm.radius == pytest.approx(0.06, abs=1e-3)
    assert math.dist(upper_arm.p0, upper_arm.p1) == pytest.approx(abs(DH["ur5e"]["a"][1]), abs=1e-3)


@needs_plugin
def test_installed_plugin_registers_both_robots():
    reg = discover()
    for robot_id in UR_IDS:
        assert reg.packs[robot_id].source == "entry point ur (taskspace_ur:pack_folders)"
        assert reg.packs[robot_id].root == (PACKS / robot_id).resolve()
    assert set(BUILTINS) <= set(reg.packs)


def _without_plugin(group):
    """`entry_points` as if taskspace-ur were uninstalled: its distribution's entry points are gone."""
    from importlib.metadata import entry_points

    return [ep for ep in entry_points(group=group)
            if ep.dist is None or ep.dist.name.replace("_", "-").lower() != "taskspace-ur"]


def test_uninstalled_plugin_robots_are_gone(monkeypatch):
    monkeypatch.setattr(registry, "entry_points", _without_plugin)
    reg = discover()
    assert not set(UR_IDS) & set(reg.packs)
    assert set(BUILTINS) <= set(reg.packs) and not reg.broken


@needs_plugin
def test_cli_lists_ur_with_plugin_and_not_without(tmp_path):
    env = dict(os.environ, XDG_DATA_HOME=str(tmp_path / "xdg"))
    env.pop(PATH_ENV, None)
    with_plugin = subprocess.run([sys.executable, "-m", "tscli", "robots", "--json"], capture_output=True,
                                 text=True, env=env, timeout=300)
    assert with_plugin.returncode == 0, with_plugin.stderr
    assert set(UR_IDS) <= {r["id"] for r in json.loads(with_plugin.stdout)["robots"]}
    # The same CLI in a process whose entry-point lookup hides the plugin's distribution.
    script = textwrap.dedent("""
        import sys
        from importlib.metadata import entry_points
        from tscli.robots import registry
        registry.entry_points = lambda group: [
            ep for ep in entry_points(group=group)
            if ep.dist is None or ep.dist.name.replace("_", "-").lower() != "taskspace-ur"]
        from tscli.cli.app import main
        sys.argv = ["taskspace", "robots", "--json"]
        main()
    """)
    without = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300)
    assert without.returncode == 0, without.stderr
    ids = {r["id"] for r in json.loads(without.stdout)["robots"]}
    assert not set(UR_IDS) & ids and set(BUILTINS) <= ids
