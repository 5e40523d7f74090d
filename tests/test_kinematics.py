"""Kinematics: FK against reference poses, pytorch-kinematics and PyBullet; Jacobian against
finite differences; URDF chain reading; heterogeneous batches."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from tscli.errors import TaskspaceError
from tscli.kinematics import Kinematics, KinematicsError, MultiRobotKinematics
from tscli.kinematics.rotations import matrix_to_quat, pose_error, quat_to_matrix, rotation_log
from tscli.robots.registry import get_pack

DATA = Path(__file__).parent / "data"
ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")
F64 = torch.float64


def quat_angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle (rad) between unit quaternions, sign-independent (accurate for small angles)."""
    d = torch.minimum((a - b).norm(dim=-1), (a + b).norm(dim=-1))
    return 4 * torch.arcsin((d / 2).clamp(max=1.0))


@pytest.fixture(scope="module")
def kins64() -> dict[str, Kinematics]:
    return {r: Kinematics.from_pack(get_pack(r), dtype=F64) for r in ROBOTS}


@pytest.fixture(scope="module")
def reference() -> dict:
    return json.loads((DATA / "fk_reference.json").read_text())


# ------------------------------------------------------------------------------------- FK
@pytest.mark.parametrize("robot", ROBOTS)
def test_fk_matches_reference_poses(robot, kins64, reference):
    kin, ref = kins64[robot], reference[robot]
    assert list(kin.joint_names) == ref["joint_names"]
    q = torch.tensor([c["joints_rad"] for c in ref["configs"]], dtype=F64)
    poses = kin.link_poses(q)
    # the CRX reference 'tool0' is FANUC's fanuc_flange; the pack's tool0 is the same frame
    links = {"flange": [ref["flange_link"]], "tool0": [ref["tool0_link"], "tool0"]}
    for key, names in links.items():
        pos = torch.tensor([c[key]["position_m"] for c in ref["configs"]], dtype=F64)
        quat = torch.tensor([c[key]["quat_xyzw"] for c in ref["configs"]], dtype=F64)
        for name in names:
            T = poses[:, kin.link_index([name])[0]]
            assert (T[:, :3, 3] - pos).norm(dim=-1).max() <= 1e-6, (robot, name)
            assert quat_angle(matrix_to_quat(T[:, :3, :3]), quat).max() <= 1e-5, (robot, name)
    assert torch.allclose(kin.fk(q), poses[:, kin.link_index(["tool0"])[0]], atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_fused_matches_pytorch_kinematics(robot, kins64):
    kin = kins64[robot]
    q = kin.random_q(200, torch.Generator().manual_seed(1))
    chain = kin.pk_chain()
    T_pk = chain.forward_kinematics(q).get_matrix()
    T, J = kin.fk_and_jacobian(q)
    assert (T[:, :3, 3] - T_pk[:, :3, 3]).norm(dim=-1).max() <= 1e-6
    assert (T[:, :3, :3] - T_pk[:, :3, :3]).abs().max() <= 1e-6
    assert (J - chain.jacobian(q)).abs().max() <= 1e-6
    # every link frame, against pytorch-kinematics' full forward kinematics
    frames = chain.forward_kinematics(q, end_only=False)
    poses = kin.link_poses(q)
    checked = 0
    for i, name in enumerate(kin.link_names):
        if name in frames:
            assert (poses[:, i] - frames[name].get_matrix()).abs().max() <= 1e-6, name
            checked += 1
    assert checked >= kin.dof + 1


@pytest.mark.parametrize("robot", ROBOTS)
def test_float32_close_to_float64(robot, kins64):
    kin64 = kins64[robot]
    kin32 = kin64.to(torch.float32)
    q = kin64.random_q(500, torch.Generator().manual_seed(2))
    T64, J64 = kin64.fk_and_jacobian(q)
    T32, J32 = kin32.fk_and_jacobian(q.float())
    assert T32.dtype == torch.float32
    assert (T32.double() - T64).abs().max() <= 5e-6
    assert (J32.double() - J64).abs().max() <= 5e-6


@pytest.mark.parametrize("robot", ROBOTS)
def test_fk_matches_pybullet(robot, kins64):
    pybullet = pytest.importorskip("pybullet")
    kin = kins64[robot]
    pack = get_pack(robot)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(pack.urdf), useFixedBase=True, physicsClientId=client)
        n_joints = pybullet.getNumJoints(body, physicsClientId=client)
        index = {}
        for j in range(n_joints):
            info = pybullet.getJointInfo(body, j, physicsClientId=client)
            index[info[1].decode()] = j  # joint name -> joint index
            index["link:" + info[12].decode()] = j  # child link name -> link index
        q = kin.random_q(20, torch.Generator().manual_seed(3))
        T = kin.link_poses(q)
        for b in range(q.shape[0]):
            for name, value in zip(kin.joint_names, q[b].tolist()):
                pybullet.resetJointState(body, index[name], value, physicsClientId=client)
            for link in ("flange", "tool0"):
                state = pybullet.getLinkState(body, index["link:" + link], computeForwardKinematics=True,
                                              physicsClientId=client)
                pos = torch.tensor(state[4], dtype=F64)  # worldLinkFramePosition (URDF link frame)
                quat = torch.tensor(state[5], dtype=F64)
                mine = T[b, kin.link_index([link])[0]]
                assert (mine[:3, 3] - pos).norm() <= 1e-4, (robot, link)
                assert quat_angle(matrix_to_quat(mine[None, :3, :3])[0], quat) <= 1e-4, (robot, link)
    finally:
        pybullet.disconnect(client)


# ------------------------------------------------------------------------------- Jacobian
@pytest.mark.parametrize("robot", ROBOTS)
def test_jacobian_matches_finite_differences(robot, kins64):
    kin = kins64[robot]
    q = kin.random_q(50, torch.Generator().manual_seed(4))
    T, J = kin.fk_and_jacobian(q)
    h = 1e-6
    for j in range(kin.dof):
        dq = torch.zeros_like(q)
        dq[:, j] = h
        Tp, Tm = kin.fk(q + dq), kin.fk(q - dq)
        lin = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        ang = rotation_log(Tp[:, :3, :3] @ Tm[:, :3, :3].transpose(1, 2)) / (2 * h)
        assert (J[:, :3, j] - lin).abs().max() <= 1e-6
        assert (J[:, 3:, j] - ang).abs().max() <= 1e-6


# --------------------------------------------------------------------------- rotations
def test_rotation_helpers_round_trip():
    g = torch.Generator().manual_seed(5)
    quat = torch.randn(300, 4, generator=g, dtype=F64)
    quat = quat / quat.norm(dim=-1, keepdim=True)
    R = quat_to_matrix(quat)
    assert quat_angle(matrix_to_quat(R), quat).max() <= 1e-7
    # rotation_log near 0, mid-range and at pi gives back the rotation
    axis = torch.randn(300, 3, generator=g, dtype=F64)
    axis = axis / axis.norm(dim=-1, keepdim=True)
    for angle in (0.0, 1e-6, 1.0, 2.5, math.pi - 1e-5, math.pi):
        w = axis * angle
        K = torch.zeros(300, 3, 3, dtype=F64)
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
        K = K - K.transpose(1, 2)
        R = torch.linalg.matrix_exp(K)
        back = rotation_log(R)
        assert (torch.linalg.matrix_exp(_skew(back)) - R).abs().max() <= 1e-9
        assert (back.norm(dim=-1) - angle).abs().max() <= 1e-9
    e, pe, ae = pose_error(torch.eye(4, dtype=F64)[None], torch.eye(4, dtype=F64)[None])
    assert float(pe) == 0 and float(ae) == 0 and e.abs().max() == 0


def _skew(w: torch.Tensor) -> torch.Tensor:
    K = torch.zeros(w.shape[0], 3, 3, dtype=w.dtype)
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    return K - K.transpose(1, 2)


# --------------------------------------------------------------------------- URDF reading
TOY_URDF = """<?xml version="1.0"?>
<robot name="toy">
  <link name="world"/><link name="base"/><link name="a"/><link name="b"/><link name="c"/>
  <link name="tip"/><link name="camera"/><link name="marker"/><link name="finger"/>
  <joint name="fix0" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0.1"/></joint>
  <joint name="j1" type="continuous"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.2" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 0 0"/><axis xyz="1 1 0"/><limit lower="-0.2" upper="0.3" velocity="0.5" effort="1"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0 0.3 0" rpy="1.5707963 0 0"/><axis xyz="0 -1 0"/><limit lower="-2" upper="2" velocity="3" effort="1"/></joint>
  <joint name="fix1" type="fixed"><parent link="c"/><child link="tip"/><origin xyz="0.05 0 0.1" rpy="0 1.5707963 0"/></joint>
  <joint name="fix2" type="fixed"><parent link="b"/><child link="camera"/><origin xyz="0 0 0.05"/></joint>
  <joint name="fix3" type="fixed"><parent link="camera"/><child link="marker"/><origin xyz="0.01 0 0"/></joint>
  <joint name="j4" type="revolute"><parent link="b"/><child link="finger"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <transmission name="t"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m"><mechanicalReduction>50</mechanicalReduction></actuator></transmission>
  <gazebo reference="a"><material>Gazebo/Orange</material></gazebo>
</robot>
"""


@pytest.fixture()
def toy_urdf(tmp_path) -> Path:
    path = tmp_path / "toy.urdf"
    path.write_text(TOY_URDF)
    return path


def test_urdf_chain_with_prismatic_continuous_and_fixed_branches(toy_urdf):
    kin = Kinematics.from_urdf(toy_urdf, "world", "tip", dtype=F64)
    assert kin.joint_names == ("j1", "j2", "j3")
    assert kin.revolute.tolist() == [True, False, True]
    # links fixed off the chain are included, links behind a joint that is not on the chain are not
    assert kin.link_names == ("world", "base", "a", "b", "camera", "marker", "c", "tip")
    assert math.isinf(float(kin.lower[0])) and float(kin.upper[1]) == pytest.approx(0.3)
    q = torch.stack([torch.linspace(-3, 3, 40, dtype=F64), torch.linspace(-0.2, 0.3, 40, dtype=F64),
                     torch.linspace(-2, 2, 40, dtype=F64)], dim=1)
    chain = kin.pk_chain()  # pytorch-kinematics parses the stripped URDF
    T, J = kin.fk_and_jacobian(q)
    assert (T - chain.forward_kinematics(q).get_matrix()).abs().max() <= 1e-6
    assert (J - chain.jacobian(q)).abs().max() <= 1e-6
    frames = chain.forward_kinematics(q, end_only=False)
    poses = kin.link_poses(q)
    for name in ("a", "b", "c", "tip"):
        assert (poses[:, kin.link_index([name])[0]] - frames[name].get_matrix()).abs().max() <= 1e-6
    # camera/marker: fixed to b
    b, marker = poses[:, kin.link_index(["b"])[0]], poses[:, kin.link_index(["marker"])[0]]
    expected = b[:, :3, 3] + 0.05 * b[:, :3, 2] + 0.01 * b[:, :3, 0]
    assert (marker[:, :3, 3] - expected).abs().max() <= 1e-12


def test_urdf_chain_errors(toy_urdf, tmp_path):
    with pytest.raises(KinematicsError, match="'nope' is not a link"):
        Kinematics.from_urdf(toy_urdf, "world", "nope")
    with pytest.raises(KinematicsError, match="not below"):
        Kinematics.from_urdf(toy_urdf, "c", "finger")
    kin = Kinematics.from_urdf(toy_urdf, "world", "tip")
    with pytest.raises(KinematicsError, match="finger"):
        kin.link_index(["finger"])
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><joint name='x' type='revolute'>")
    with pytest.raises(TaskspaceError, match="not valid XML"):
        Kinematics.from_urdf(bad, "a", "b")
    with pytest.raises(TaskspaceError, match="not found"):
        Kinematics.from_urdf(tmp_path / "missing.urdf", "a", "b")


def test_pack_sub_chain_and_limits_from_pack():
    pack = get_pack("gofa5")
    kin = Kinematics.from_pack(pack, tool_link="link_3")
    assert kin.joint_names == pack.joint_names[:3]
    assert kin.lower.tolist() == pytest.approx(list(pack.lower[:3]))
    assert kin.velocity.tolist() == pytest.approx(list(pack.velocity[:3]))
    full = Kinematics.from_pack(pack)
    assert full.tip_link == pack.tool_link and full.dof == pack.dof
    assert all(name in full.link_names for name in pack.link_names)
    assert full.link_index(pack.link_names) == [full.link_names.index(n) for n in pack.link_names]


# --------------------------------------------------------------------- heterogeneous batches
def test_multi_robot_batch_matches_single_robots(kins64):
    short = Kinematics.from_pack(get_pack("gofa5"), tool_link="link_3", dtype=F64)
    kins = [kins64[r] for r in ROBOTS] + [short]
    g = torch.Generator().manual_seed(6)
    robot_index = torch.randint(0, len(kins), (400,), generator=g)
    multi = MultiRobotKinematics(kins, robot_index)
    assert multi.dof == 6 and multi.joint_mask.sum(1).tolist() == [kins[r].dof for r in robot_index.tolist()]
    q = torch.zeros(400, multi.dof, dtype=F64)
    for r, kin in enumerate(kins):
        sel = robot_index == r
        q[sel, : kin.dof] = kin.random_q(int(sel.sum()), g)
    T, J = multi.fk_and_jacobian(q)
    links = multi.link_poses(q)
    for r, kin in enumerate(kins):
        sel = robot_index == r
        T1, J1 = kin.fk_and_jacobian(q[sel, : kin.dof])
        assert (T[sel] - T1).abs().max() <= 1e-12
        assert (J[sel, :, : kin.dof] - J1).abs().max() <= 1e-12
        assert J[sel, :, kin.dof :].abs().max() == 0 if kin.dof < multi.dof else True
        L = len(kin.link_names)
        assert (links[sel, :L] - kin.link_poses(q[sel, : kin.dof])).abs().max() <= 1e-12
        assert multi.link_mask[sel].sum(1).eq(L).all()
    assert multi.within_limits(q).all()


def test_multi_robot_rejects_bad_index(kins64):
    with pytest.raises(KinematicsError):
        MultiRobotKinematics([kins64["gofa5"]], torch.tensor([0, 1]))
