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

from tscli.collision.config import FeasibilityConfig
from tscli.collision.model import CollisionModel
from tscli.errors import PackError
from tscli.kinematics import Kinematics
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
SIDE_OFFSETS = {"ur5e": (0.138, 0.007), "ur10e": (0.1762, 0.0393)}
"""ur_description's (shoulder_offset, elbow_offset): upper arm tube and forearm tube beside the DH line (m)."""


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
    # the tubes sit beside the DH line, as on the real arm: upper arm at z = shoulder_offset,
    # forearm at z = elbow_offset of their link frames; each link keeps its own capsules
    shoulder, elbow = SIDE_OFFSETS["ur5e"]
    assert upper_arm.p0[2] == pytest.approx(shoulder) and upper_arm.p1[2] == pytest.approx(shoulder)
    forearm = capsules["forearm_link"]
    assert forearm.p0[2] == pytest.approx(elbow) and forearm.p1[2] == pytest.approx(elbow)
    assert math.dist(forearm.p0, forearm.p1) == pytest.approx(abs(DH["ur5e"]["a"][2]), abs=1e-6)
    assert [len(link.capsules) for link in pack.links] == [1, 1, 2, 1, 2, 1, 1]


@needs_plugin
def test_generator_refuses_capsules_that_do_not_enclose_the_mesh(tmp_path):
    import dataclasses

    from taskspace_ur.dh import load_dh
    from taskspace_ur import generate
    from tscli.importer.pack_builder import finish_pack

    params = load_dh(DATA / "ur_dh.toml")["ur5e"]
    capsules = {link: generate.link_capsules(link, segments, generate.RADII_M["ur5e"][link])
                for link, segments in generate.link_segments(params).items()}
    (tmp_path / "meshes").mkdir()
    for link, caps in capsules.items():
        generate.link_mesh(caps).export(tmp_path / generate.MESH_PATHS[link])
    (tmp_path / "robot.urdf").write_text(generate.urdf_text(params))
    thin = dict(capsules, forearm_link=tuple(dataclasses.replace(c, radius=c.radius - 0.01)
                                             for c in capsules["forearm_link"]))
    with pytest.raises(PackError, match="forearm_link.*do not enclose its mesh"):
        finish_pack(tmp_path, generate.pack_spec(params, acm_samples=20, capsules=thin))


def _self_check(robot_id: str, q_deg, pairs=None) -> tuple[torch.Tensor, torch.Tensor, dict, torch.Tensor]:
    """On the committed pack: self-collision flags, minimum self distances, the capsule distances of
    `pairs` (default: the checked pairs) and the floor flags, all (B,), for configurations q_deg (B, 6)."""
    from tscli.collision.geometry import segment_segment_distance

    pack = load_pack(PACKS / robot_id)
    kin = Kinematics.from_pack(pack, dtype=torch.float64)
    model = CollisionModel.from_pack(pack, kin.link_names, config=FeasibilityConfig(floor_z=0.0), dtype=torch.float64)
    q = torch.as_tensor(np.radians(np.asarray(q_deg, dtype=np.float64)).reshape(-1, 6))
    poses = kin.link_poses(q)
    report = model.check(poses, q=q)
    index = {name: i for i, name in enumerate(kin.link_names)}

    def world(link):
        T = poses[:, index[link.link]]
        return [(T[:, :3, :3] @ torch.tensor(c.p0, dtype=T.dtype) + T[:, :3, 3],
                 T[:, :3, :3] @ torch.tensor(c.p1, dtype=T.dtype) + T[:, :3, 3], c.radius) for c in link.capsules]

    caps = {link.link: world(link) for link in pack.links}
    distances = {}
    for a, b in pairs or pack.checked_pairs():
        distances[(a, b)] = torch.stack([segment_segment_distance(p0.T, p1.T, q0.T, q1.T) - ra - rb
                                         for p0, p1, ra in caps[a] for q0, q1, rb in caps[b]]).amin(dim=0)
    return report.self_collision, report.min_self_distance, distances, report.floor_violation


@pytest.mark.parametrize("robot_id", UR_IDS)
def test_folded_elbow_passes_beside_the_upper_arm(robot_id):
    """Elbow at +-150 deg with the wrist-2 housing turned back over the forearm: free on the real arm
    (the wrist sits d_4 beside the forearm tube). The planar DH-line capsules flagged it
    (forearm-wrist_2 overlap of 63 mm on the UR5e); the offset tubes leave > 2 cm."""
    flags, distance, _, floor = _self_check(robot_id, [[0, -90, 150, 90, 0, 0], [0, -90, -150, 90, 0, 0],
                                                       [0, -90, 150, -90, -90, 0], [0, -90, 90, -90, -90, 0]])
    assert not flags.any() and not floor.any()
    assert (distance > 0.02).all()


@pytest.mark.parametrize("robot_id", UR_IDS)
def test_forearm_folded_onto_the_base_is_a_self_collision(robot_id):
    """Elbow at 175 deg with the upper arm up: the forearm and wrist come down onto the shoulder and base."""
    flags, distance, pairs, floor = _self_check(robot_id, [[0, -90, 175, 0, -90, 0], [0, -180, 170, 0, -90, 0]])
    assert flags.all() and (distance < -0.03).all() and not floor.any()
    assert (pairs[("base_link", "forearm_link")] < 0).all()


@pytest.mark.parametrize("robot_id", UR_IDS)
def test_allowed_pairs_follow_the_offset_geometry(robot_id):
    pack = load_pack(PACKS / robot_id)
    allowed = pack.allowed_pairs
    assert ("forearm_link", "upper_arm_link") in allowed  # adjacent
    assert ("base_link", "upper_arm_link") in allowed  # never: the tube runs shoulder_offset beside the base axis
    # the folded forearm and wrist reach the base, shoulder and upper arm: these pairs are checked
    for pair in [("base_link", "forearm_link"), ("base_link", "wrist_1_link"), ("forearm_link", "shoulder_link"),
                 ("shoulder_link", "wrist_1_link"), ("upper_arm_link", "wrist_1_link"),
                 ("forearm_link", "wrist_2_link"), ("forearm_link", "wrist_3_link")]:
        assert pair not in allowed, pair
    q = np.degrees(np.random.default_rng(7).uniform(pack.lower, pack.upper, size=(2000, 6)))
    _, _, pairs, _ = _self_check(robot_id, q, pairs=[("base_link", "upper_arm_link")])
    assert (pairs[("base_link", "upper_arm_link")] > 0).all()  # the planar capsules overlapped in every one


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
