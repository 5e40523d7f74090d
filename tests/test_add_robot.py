"""`taskspace add-robot`: import URDFs that these tests write themselves (arms with STL/OBJ meshes,
package:// paths, parser-breaking tags, mimic grippers) and reject each kind of bad input with a
one-line error, a non-zero exit code and nothing left on disk.

The CLI runs in-process through `tscli.cli.app.main` (the console script's entry), with HOME and
XDG_DATA_HOME pointed at tmp_path so the user's real pack folder is never touched.
"""

from __future__ import annotations

import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet
import pytest
import torch
import trimesh

import pytorch_kinematics as pk
from conftest import run_main
from tscli.importer.analysis import colliding_pairs, load_chain_model, load_link_meshes
from tscli.importer.meshes import resolve_mesh
from tscli.importer.simplify import enclosing_convex, simplify_parts
from tscli.robots.pack import load_pack
from tscli.robots.registry import discover, user_pack_dir

SAMPLES = "300"
CHECK_SAMPLES = "100"
ARM6 = {  # axis, link length (m), radius (m) per movable joint
    "axes": ["0 0 1", "0 1 0", "0 1 0", "0 0 1", "0 1 0", "0 0 1"],
    "lengths": [0.15, 0.40, 0.35, 0.12, 0.10, 0.08],
}
ARM7 = {
    "axes": ["0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1"],
    "lengths": [0.15, 0.25, 0.25, 0.22, 0.20, 0.10, 0.08],
}


# ---------------------------------------------------------------- URDF factory


def link_mesh(length: float, radius: float, dense: bool = False) -> trimesh.Trimesh:
    """A cylinder along +z from 0 to `length` in the link frame; `dense` adds a 20k-face ball."""
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=48)
    mesh.apply_translation([0, 0, length / 2])
    if dense:
        ball = trimesh.creation.icosphere(subdivisions=5, radius=radius * 1.2)
        ball.apply_translation([0, 0, length / 2])
        mesh = trimesh.util.concatenate([mesh, ball])
    return mesh


def write_arm(folder: Path, arm: dict, *, mesh_ref: str = "meshes/{file}", name: str = "test_arm",
              extra_xml: str = "", world: bool = True, continuous_last: bool = False,
              no_velocity: tuple[int, ...] = (), joint_types: dict[int, str] | None = None,
              tool_children: str = "", mesh_dir: Path | None = None) -> Path:
    """Write a serial arm URDF (+ STL/OBJ meshes) and return the URDF path.

    Movable joint i (1-based) is `joint{i}` between `link{i-1}` and `link{i}` (`link0` is
    `base_link`); then flange (fixed) and tool0 (fixed). Odd links use STL, even links OBJ;
    link 2 is dense (over 20 000 faces). `mesh_ref` formats the mesh filename in the URDF.
    """
    mesh_dir = mesh_dir or folder / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    folder.mkdir(parents=True, exist_ok=True)
    n = len(arm["axes"])
    links = ["base_link"] + [f"link{i}" for i in range(1, n + 1)]
    parts = [f'<robot name="{name}">']
    if world:
        parts.append('<link name="world"/>')
        parts.append('<joint name="world_joint" type="fixed"><parent link="world"/><child link="base_link"/>'
                     '<origin xyz="0 0 0"/></joint>')
    parts.append('<link name="base_link"><collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/>'
                 '</geometry></collision></link>')
    z = 0.1
    for i in range(1, n + 1):
        length = arm["lengths"][i - 1]
        radius = 0.06 - 0.005 * i
        ext = "stl" if i % 2 else "obj"
        file = f"link{i}.{ext}"
        link_mesh(length, radius, dense=(i == 2)).export(mesh_dir / file)
        ref = mesh_ref.format(file=file)
        parts.append(f'<link name="link{i}"><inertial><mass value="2"/><inertia ixx="0.1" ixy="0" ixz="0" '
                     f'iyy="0.1" iyz="0" izz="0.1"/></inertial>'
                     f'<visual><geometry><mesh filename="{ref}"/></geometry><material name="m{i}">'
                     f'<color rgba="0.2 0.3 0.8 1"/></material></visual>'
                     f'<collision><geometry><mesh filename="{ref}"/></geometry></collision></link>')
        kind = (joint_types or {}).get(i, "continuous" if (continuous_last and i == n) else "revolute")
        limit = "" if kind == "continuous" else 'lower="-2.9" upper="2.9" '
        velocity = "" if i in no_velocity else 'velocity="3.1" '
        parts.append(f'<joint name="joint{i}" type="{kind}"><parent link="{links[i - 1]}"/><child link="link{i}"/>'
                     f'<origin xyz="0 0 {z}" rpy="0 0 0"/><axis xyz="{arm["axes"][i - 1]}"/>'
                     f'<limit {limit}{velocity}effort="100"/><dynamics damping="0.1"/></joint>')
        z = length
    parts.append('<link name="flange"/><link name="tool0"/>')
    parts.append(f'<joint name="flange_joint" type="fixed"><parent link="link{n}"/><child link="flange"/>'
                 f'<origin xyz="0 0 {z}" rpy="0 1.5707963 0"/></joint>')
    parts.append('<joint name="tool0_joint" type="fixed"><parent link="flange"/><child link="tool0"/>'
                 '<origin xyz="0 0 0" rpy="0 -1.5707963 0"/></joint>')
    parts.append(tool_children)
    parts.append(extra_xml)
    parts.append("</robot>")
    urdf = folder / f"{name}.urdf"
    urdf.write_text("\n".join(parts))
    return urdf


TRANSMISSION = """
<transmission name="trans1"><type>transmission_interface/SimpleTransmission</type>
  <joint name="joint1"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
  <actuator name="motor1"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
<gazebo reference="link1"><material>Gazebo/Orange</material></gazebo>
<ros2_control name="sys" type="system"><hardware><plugin>mock_components/GenericSystem</plugin></hardware>
  </ros2_control>
"""


def gripper_xml(mimic: bool) -> str:
    """A gripper fixed under tool0 (a cylinder and a sphere): two prismatic fingers, the second
    mimicking the first when `mimic`."""
    finger = ('<link name="{n}"><collision><origin xyz="0 {y} 0.04"/><geometry><box size="0.01 0.01 0.08"/>'
              '</geometry></collision></link>')
    mimic_tag = '<mimic joint="finger_left_joint" multiplier="1" offset="0"/>' if mimic else ""
    return "\n".join([
        '<link name="gripper_base"><collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.04" '
        'length="0.04"/></geometry></collision><collision><origin xyz="0 0 0.02"/><geometry>'
        '<sphere radius="0.03"/></geometry></collision></link>',
        '<joint name="gripper_mount" type="fixed"><parent link="tool0"/><child link="gripper_base"/>'
        '<origin xyz="0 0 0.01"/></joint>',
        finger.format(n="finger_left", y="0.02"), finger.format(n="finger_right", y="-0.02"),
        '<joint name="finger_left_joint" type="prismatic"><parent link="gripper_base"/><child link="finger_left"/>'
        '<origin xyz="0 0 0.04"/><axis xyz="0 1 0"/><limit lower="0" upper="0.03" velocity="0.1" effort="10"/>'
        '</joint>',
        '<joint name="finger_right_joint" type="prismatic"><parent link="gripper_base"/>'
        '<child link="finger_right"/><origin xyz="0 0 0.04"/><axis xyz="0 -1 0"/>'
        f'<limit lower="0" upper="0.03" velocity="0.1" effort="10"/>{mimic_tag}</joint>',
    ])


# ---------------------------------------------------------------- helpers


@pytest.fixture(autouse=True)
def isolated_home(tmp_path, monkeypatch):
    """HOME and XDG_DATA_HOME inside tmp_path; no robot path or ROS variables from outside."""
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    for var in ("TASKSPACE_ROBOT_PATH", "ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
        monkeypatch.delenv(var, raising=False)
    return tmp_path


def run_cli(capsys, monkeypatch, *args: str) -> tuple[int, str, str]:
    """Run `taskspace ARGS` through the console-script entry; (exit code, stdout, stderr)."""
    return run_main(capsys, monkeypatch, *args)


def add(capsys, monkeypatch, urdf: Path, *args: str) -> tuple[int, str, str]:
    return run_cli(capsys, monkeypatch, "add-robot", urdf, "--samples", SAMPLES, "--check-samples", CHECK_SAMPLES, *args)


def leftovers(folder: Path) -> list[str]:
    """Everything under `folder` (recursively), as relative paths."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def chain_fk(urdf_text: str, base: str, tip: str, q: np.ndarray) -> np.ndarray:
    chain = pk.build_serial_chain_from_urdf(urdf_text, tip, base).to(dtype=torch.float64)
    return chain.forward_kinematics(torch.as_tensor(q)).get_matrix().numpy()


def stripped_original(urdf: Path) -> str:
    """The original URDF minus what pytorch-kinematics cannot parse (reference for FK)."""
    root = ET.parse(urdf).getroot()
    for child in list(root):
        if child.tag not in ("link", "joint", "material"):
            root.remove(child)
    for limit in root.iter("limit"):
        limit.set("velocity", limit.get("velocity", "1"))
    return ET.tostring(root, encoding="unicode")


def assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code != 0
    text = err.strip()
    assert text.startswith("error:"), err
    assert "\n" not in text, err
    for needle in needles:
        assert needle in text, f"{needle!r} not in {text!r}"


# ---------------------------------------------------------------- good imports


def test_six_dof_arm_with_stl_obj_meshes_and_parser_breaking_tags(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6, extra_xml=TRANSMISSION, continuous_last=True, no_velocity=(3,))
    code, out, err = add(capsys, monkeypatch, urdf)
    assert code == 0, err
    dest = user_pack_dir() / "test_arm"
    assert dest.is_dir() and str(dest) in out.replace("\n", "")
    assert [p.name for p in dest.parent.iterdir()] == ["test_arm"]  # no staging folder left

    pack = load_pack(dest)
    assert pack.dof == 6
    assert pack.joint_names == tuple(f"joint{i}" for i in range(1, 7))
    assert (pack.base_link, pack.flange_link, pack.tool_link) == ("base_link", "flange", "tool0")
    assert pack.lower[5] == pytest.approx(-2 * math.pi) and pack.upper[5] == pytest.approx(2 * math.pi)
    assert pack.lower[0] == pytest.approx(-2.9) and pack.upper[0] == pytest.approx(2.9)
    assert pack.velocity[2] == pytest.approx(1.0) and pack.velocity[0] == pytest.approx(3.1)
    assert pack.datasheet.reach_measured_m == pytest.approx(sum(ARM6["lengths"][1:]), rel=0.05)
    toml_text = (dest / "robot.toml").read_text()
    for phrase in ("continuous joints joint6", "joint3: <limit velocity> missing", "transmission", "gazebo",
                   "ros2_control"):
        assert phrase in toml_text

    # The pack's URDF parses, has no parser-breaking tags and keeps the original kinematics.
    pack_urdf = pack.urdf.read_text()
    for tag in ("<transmission", "<gazebo", "<ros2_control", "world"):
        assert tag not in pack_urdf
    q = np.random.default_rng(0).uniform(-2.5, 2.5, size=(16, 6))
    np.testing.assert_allclose(chain_fk(pack_urdf, "base_link", "tool0", q),
                               chain_fk(stripped_original(urdf), "base_link", "tool0", q), atol=1e-9)

    # PyBullet loads it too, with the chain's joints movable and the frames fixed.
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(pack.urdf), physicsClientId=client)
        infos = [pybullet.getJointInfo(body, i, physicsClientId=client)
                 for i in range(pybullet.getNumJoints(body, physicsClientId=client))]
    finally:
        pybullet.disconnect(client)
    assert [i[1].decode() for i in infos if i[2] != pybullet.JOINT_FIXED] == list(pack.joint_names)
    assert {i[12].decode() for i in infos} == {f"link{i}" for i in range(1, 7)} | {"flange", "tool0"}

    # One simplified mesh per link with geometry, small, enclosing the original geometry.
    assert [link.link for link in pack.links] == ["base_link"] + [f"link{i}" for i in range(1, 7)]
    dense = link_mesh(ARM6["lengths"][1], 0.05, dense=True)
    assert len(dense.faces) > 20000
    simplified = trimesh.load(dest / "meshes" / "link2.stl", force="mesh")
    assert len(simplified.faces) <= 2000
    assert_encloses(simplified, dense.vertices)
    for link in pack.links:
        assert len(trimesh.load(link.mesh, force="mesh").faces) <= 2000

    # The home pose is collision-free for the checked pairs.
    meshes = load_link_meshes(dest, {link.link: str(link.mesh) for link in pack.links})
    model = load_chain_model(pack_urdf, pack.base_link, pack.tool_link, meshes,
                             np.array(pack.lower), np.array(pack.upper))
    touching = colliding_pairs(model, np.array(pack.home)[None])[0]
    assert not touching - pack.allowed_pairs
    assert ("link1", "link2") in pack.allowed_pairs  # adjacent

    # It shows up in `taskspace robots`.
    assert "test_arm" in discover().packs
    code, out, _ = run_cli(capsys, monkeypatch, "robots", "--json")
    assert code == 0 and "test_arm" in [r["id"] for r in json.loads(out)["robots"]]


def assert_encloses(mesh: trimesh.Trimesh, points: np.ndarray, tol: float = 1e-7) -> None:
    """Every point lies inside the union of the mesh's convex pieces (here: one convex piece)."""
    normals = mesh.face_normals
    offsets = (normals * mesh.triangles[:, 0]).sum(axis=1)
    assert (points @ normals.T - offsets).max() <= tol


def test_seven_dof_arm_with_package_paths_and_out_dir(tmp_path, capsys, monkeypatch):
    # A ROS-style package whose folder name differs from its package.xml name.
    package = tmp_path / "ws" / "src" / "arm7_desc_src"
    package.mkdir(parents=True)
    (package / "package.xml").write_text("<package format='3'><name>arm7_description</name></package>")
    urdf = write_arm(package / "urdf", ARM7, name="arm7", mesh_ref="package://arm7_description/meshes/{file}",
                     mesh_dir=package / "meshes")
    out_dir = tmp_path / "packs"
    code, out, err = add(capsys, monkeypatch, urdf, "--out", out_dir, "--id", "arm7")
    assert code == 0, err
    assert leftovers(out_dir)[0] == "arm7" and not any(".staging" in p for p in leftovers(out_dir))
    assert not user_pack_dir().exists()
    pack = load_pack(out_dir / "arm7")
    assert pack.dof == 7 and pack.tool_link == "tool0"
    assert "package://" not in pack.urdf.read_text()
    q = np.random.default_rng(1).uniform(-2.5, 2.5, size=(8, 7))
    np.testing.assert_allclose(chain_fk(pack.urdf.read_text(), "base_link", "tool0", q),
                               chain_fk(stripped_original(urdf), "base_link", "tool0", q), atol=1e-9)
    assert "arm7" not in discover().packs
    code, out, _ = run_cli(capsys, monkeypatch, "robots", "--json", "--robot-path", out_dir)
    assert code == 0 and "arm7" in [r["id"] for r in json.loads(out)["robots"]]


def test_vendor_and_j23_factor_go_to_the_pack_and_pick_its_program(tmp_path, capsys, monkeypatch):
    from tscli.programs.formats import program_format

    urdf = write_arm(tmp_path / "src", ARM6)
    out_dir = tmp_path / "packs"
    code, _, err = add(capsys, monkeypatch, urdf, "--out", out_dir, "--id", "arm_fanuc", "--vendor", "FANUC",
                       "--j23-factor", "1")
    assert code == 0, err
    pack = load_pack(out_dir / "arm_fanuc")
    assert pack.vendor == "FANUC" and pack.j23_factor == 1
    assert "j23_factor = 1" in (out_dir / "arm_fanuc" / "robot.toml").read_text()
    assert program_format(pack, "auto") == ("fanuc", None)
    code, _, err = add(capsys, monkeypatch, urdf, "--out", out_dir, "--id", "arm_plain")
    assert code == 0, err
    plain = load_pack(out_dir / "arm_plain")
    assert plain.vendor == "unknown" and plain.j23_factor is None
    fmt, note = program_format(plain, "auto")
    assert fmt is None and "add-robot --vendor" in note
    code, _, err = add(capsys, monkeypatch, urdf, "--out", out_dir, "--id", "arm_bad", "--j23-factor", "2")
    assert code == 2 and "--j23-factor" in err and not (out_dir / "arm_bad").exists()


def test_package_found_on_ros_package_path(tmp_path, monkeypatch):
    package = tmp_path / "ws" / "src" / "group" / "my_pkg"
    (package / "meshes").mkdir(parents=True)
    (package / "package.xml").write_text("<package><name>my_pkg</name></package>")
    (package / "meshes" / "a.stl").write_bytes(b"solid a\nendsolid a\n")
    urdf = tmp_path / "elsewhere" / "r.urdf"
    urdf.parent.mkdir()
    with pytest.raises(Exception, match="ROS package 'my_pkg' not found"):
        resolve_mesh("package://my_pkg/meshes/a.stl", urdf, "link 'x'")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws"))
    assert resolve_mesh("package://my_pkg/meshes/a.stl", urdf, "link 'x'") == package / "meshes" / "a.stl"
    assert resolve_mesh(f"file://{package}/meshes/a.stl", urdf, "x") == package / "meshes" / "a.stl"


def test_mimic_gripper_off_the_chain_is_baked_into_the_tool(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6, name="arm_gripper", tool_children=gripper_xml(mimic=True))
    code, out, err = add(capsys, monkeypatch, urdf)
    assert code == 0, err
    pack = load_pack(user_pack_dir() / "arm_gripper")
    assert pack.dof == 6 and pack.tool_link == "tool0"
    assert "finger" not in " ".join(pack.joint_names)
    pack_urdf = pack.urdf.read_text()
    assert "finger" not in pack_urdf and "<mimic" not in pack_urdf and "gripper_base" in pack_urdf
    tool_mesh = trimesh.load(pack.root / "meshes" / "tool0.stl", force="mesh")
    # gripper base (z 0.01..0.05 under tool0) and fingers (to z 0.13) are in tool0's mesh
    assert tool_mesh.bounds[1][2] == pytest.approx(0.01 + 0.04 + 0.08, abs=1e-6)
    assert "finger_left, finger_right" in (pack.root / "robot.toml").read_text()

    # A mimic joint on the chain is refused.
    code, _, err = add(capsys, monkeypatch, urdf, "--tip-link", "finger_right", "--id", "fr")
    assert_one_line_error(code, err, "finger_right_joint", "mimic")
    assert not (user_pack_dir() / "fr").exists()


def branches_xml() -> str:
    """Two revolute branches under tool0 whose names do not look like a gripper's."""
    link = '<link name="{n}"><collision><geometry><box size="0.02 0.02 0.05"/></geometry></collision></link>'
    joint = ('<joint name="{n}_joint" type="revolute"><parent link="tool0"/><child link="{n}"/>'
             '<origin xyz="0 {y} 0.03"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/>'
             '</joint>')
    return "\n".join([link.format(n="branch_a"), link.format(n="branch_b"),
                      joint.format(n="branch_a", y="0.04"), joint.format(n="branch_b", y="-0.04")])


def test_ambiguous_chain_lists_candidates_then_tip_link_picks_five_dof(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6, name="two_branches", tool_children=branches_xml())
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, "2 chains of 7 movable joints", "branch_a", "branch_b", "--tip-link")
    assert leftovers(tmp_path / "xdg") == []
    code, out, err = add(capsys, monkeypatch, urdf, "--tip-link", "link5", "--id", "five")
    assert code == 0, err
    pack = load_pack(user_pack_dir() / "five")
    assert pack.dof == 5 and pack.tool_link == "link5" and pack.flange_link == "link5"
    assert "link6" not in pack.urdf.read_text()


def one_finger_xml() -> str:
    """A gripper under tool0 with one prismatic finger and no mimic joint."""
    return "\n".join(gripper_xml(mimic=False).split("\n")[:3] + [
        '<joint name="slide" type="prismatic"><parent link="gripper_base"/><child link="finger_left"/>'
        '<origin xyz="0 0 0.04"/><axis xyz="0 1 0"/><limit lower="0" upper="0.03" velocity="0.1" effort="10"/>'
        '</joint>'])


def test_gripper_joints_end_the_automatic_chain(tmp_path, capsys, monkeypatch):
    """A 6-axis arm with a one-finger prismatic gripper (no mimic) is 6 DOF, not 7; two independent
    fingers are not an ambiguous chain; --tip-link takes the finger in."""
    urdf = write_arm(tmp_path / "src", ARM6, name="one_finger", tool_children=one_finger_xml())
    code, out, err = add(capsys, monkeypatch, urdf)
    assert code == 0, err
    pack = load_pack(user_pack_dir() / "one_finger")
    assert pack.dof == 6 and pack.tool_link == "tool0" and "slide" not in pack.joint_names
    flat = " ".join(out.split())
    assert "chain stopped before the gripper joints slide" in flat and "--tip-link finger_left" in flat
    code, out, err = add(capsys, monkeypatch, urdf, "--tip-link", "finger_left", "--id", "with_finger")
    assert code == 0, err
    pack = load_pack(user_pack_dir() / "with_finger")
    assert pack.dof == 7 and pack.joint_names[-1] == "slide" and "chain stopped" not in " ".join(out.split())

    urdf = write_arm(tmp_path / "src2", ARM6, name="two_fingers", tool_children=gripper_xml(mimic=False))
    code, out, err = add(capsys, monkeypatch, urdf)
    assert code == 0, err
    assert load_pack(user_pack_dir() / "two_fingers").dof == 6
    assert "finger_left_joint, finger_right_joint" in " ".join(out.split())


def test_jaw_joint_of_a_five_axis_arm_is_left_out(tmp_path, capsys, monkeypatch):
    """A revolute joint named like a jaw ends the chain: a 5-axis arm with its jaw stays 5 DOF."""
    five = {"axes": ARM6["axes"][:5] + ["1 0 0"], "lengths": ARM6["lengths"]}
    urdf = write_arm(tmp_path / "src", five, name="jaw_arm")
    text = urdf.read_text().replace('"joint6"', '"jaw_joint"')
    urdf.write_text(text)
    code, out, err = add(capsys, monkeypatch, urdf)
    assert code == 0, err
    pack = load_pack(user_pack_dir() / "jaw_arm")
    assert pack.dof == 5 and pack.joint_names == tuple(f"joint{i}" for i in range(1, 6))
    assert pack.tool_link == "link5"
    assert "jaw_joint" in " ".join(out.split())


def write_small_jaw_arm(folder: Path, pan_z: float = 0.005) -> Path:
    """A desk arm of the SO-100's shape (0.25 m reach): 5 axes and a jaw, each link a box (STL)
    whose hull overlaps its parent's at the joint. J1 turns about the vertical through a frame
    rolled by rpy "1.5708 0 0" (pi/2 to 4 decimals, as such URDFs write it), so the shoulder
    block's height drifts by about a micrometre over J1's range; its mesh starts `pan_z` m above
    the floor, and its capsule, rounder than the block, reaches below it."""
    folder.mkdir(parents=True, exist_ok=True)
    boxes = {  # link-frame (lower corner, upper corner), m
        "base": ((-0.05, -0.05, 0.0), (0.05, 0.05, 0.03)),
        "shoulder": ((-0.03, 0.0, -0.025), (0.03, 0.06, 0.025)),  # +y is up in the rolled J1 frame
        "upper_arm": ((-0.015, -0.015, -0.02), (0.015, 0.015, 0.13)),
        "lower_arm": ((-0.015, -0.015, -0.02), (0.015, 0.015, 0.12)),
        "wrist": ((-0.015, -0.015, -0.02), (0.015, 0.015, 0.05)),
        "hand": ((-0.02, -0.015, -0.01), (0.02, 0.015, 0.07)),
        "moving_jaw": ((-0.005, -0.01, -0.01), (0.005, 0.01, 0.06)),
    }
    joints = [  # name, parent, child, xyz, rpy, axis, lower, upper
        ("pan", "base", "shoulder", f"0 0 {pan_z}", "1.5708 0 0", "0 1 0", -2.0, 2.0),
        ("lift", "shoulder", "upper_arm", "0 0.05 0", "-1.5708 0 0", "1 0 0", 0.0, 3.5),
        ("elbow", "upper_arm", "lower_arm", "0 0 0.11", "0 0 0", "1 0 0", -3.14158, 0.0),
        ("wrist_flex", "lower_arm", "wrist", "0 0 0.1", "0 0 0", "1 0 0", -2.5, 1.2),
        ("wrist_roll", "wrist", "hand", "0 0 0.04", "0 0 0", "0 0 1", -3.14158, 3.14158),
        ("jaw", "hand", "moving_jaw", "0.015 0 0.01", "0 0 0", "0 1 0", -0.2, 2.0),
    ]
    parts = ['<robot name="small_jaw_arm">']
    for name, (lo, hi) in boxes.items():
        box = trimesh.creation.box(extents=np.subtract(hi, lo))
        box.apply_translation(np.add(hi, lo) / 2)
        box.export(folder / f"{name}.stl")
        parts.append(f'<link name="{name}"><collision><geometry><mesh filename="{name}.stl"/></geometry>'
                     f'</collision></link>')
    for name, parent, child, xyz, rpy, axis, lower, upper in joints:
        parts.append(f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                     f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
                     f'<limit lower="{lower}" upper="{upper}" velocity="1" effort="1"/></joint>')
    urdf = folder / "small_jaw_arm.urdf"
    urdf.write_text("\n".join(parts + ["</robot>"]))
    return urdf


def test_small_jaw_arm_with_a_rounded_right_angle_at_j1_imports(tmp_path, capsys, monkeypatch):
    """The shoulder turned by J1 keeps its height to a micrometre and its mesh clears the floor:
    it is not floor-checked, though its capsule reaches below the floor (checked, it would flag
    every configuration and no home pose would be found)."""
    from tscli.collision.model import CollisionModel
    from tscli.collision.pk_poses import PkLinkPoses
    from tscli.collision.tool import ToolGeometry

    urdf = write_small_jaw_arm(tmp_path / "src")
    out_dir = tmp_path / "packs"
    code, out, err = add(capsys, monkeypatch, urdf, "--out", out_dir)
    assert code == 0, err
    pack = load_pack(out_dir / "small_jaw_arm")
    assert pack.dof == 5 and pack.joint_names == ("pan", "lift", "elbow", "wrist_flex", "wrist_roll")
    assert pack.tool_link == "hand" and "jaw" in " ".join(out.split())
    fk = PkLinkPoses(pack)
    model = CollisionModel.from_pack(pack, fk.link_names, tool=ToolGeometry.none())
    assert model.floor_links == ("upper_arm", "lower_arm", "wrist", "hand")
    # the shoulder's capsules do reach below the floor in the home pose (the slack the rule skips)
    pose = fk(torch.tensor([pack.home], dtype=torch.float64))[0, fk.link_names.index("shoulder")].numpy()
    shoulder = next(link for link in pack.links if link.link == "shoulder")
    lowest = min(min((pose[:3, :3] @ np.array(end) + pose[:3, 3])[2] for end in (c.p0, c.p1)) - c.radius
                 for c in shoulder.capsules)
    assert lowest < 0.0
    report = model.check(fk(torch.tensor([pack.home], dtype=torch.float64)).float())
    assert not bool(report.self_collision[0]) and not bool(report.floor_violation[0])


def test_no_home_pose_names_the_urdf_the_cause_and_the_fix(tmp_path, capsys, monkeypatch):
    """J1 1 cm below the base origin: the shoulder block reaches below the floor in every pose.
    The error names the user's URDF (not the deleted staging folder), the link and a fix."""
    urdf = write_small_jaw_arm(tmp_path / "src", pan_z=-0.01)
    out_dir = tmp_path / "packs"
    code, _, err = add(capsys, monkeypatch, urdf, "--out", out_dir)
    assert code == 2
    assert_one_line_error(code, err, f"{urdf}: no home pose found", "below the floor", "shoulder", "--base-link")
    assert "staging" not in err and leftovers(out_dir) == []


def test_no_home_message_names_what_flags_every_configuration():
    from tscli.importer.analysis import NoFreeHome
    from tscli.importer.pack_builder import PackSpec, no_home_message

    spec = PackSpec(id="a", vendor="v", model="m", base_link="base", flange_link="t", tool_link="t",
                    joint_names=("j",), lower=(0.0,), upper=(1.0,), velocity=(1.0,), mesh_paths={}, max_capsules=6)
    # the floor flags every configuration: only it is named
    text = no_home_message(NoFreeHome(2003, 0.56, ("a", "b"), 1.0, "shoulder"), spec)
    assert "shoulder" in text and "100 %" in text and "a-b" not in text and "--max-capsules" not in text
    # neither flags all: both are named, with both fixes
    text = no_home_message(NoFreeHome(2003, 0.7, ("lower_arm", "base"), 0.4, "wrist"), spec)
    assert "lower_arm-base" in text and "70 %" in text and "wrist" in text and "40 %" in text
    assert "--max-capsules 12" in text and "--tip-link" in text and "--base-link" in text


@pytest.mark.parametrize("where", ["file", "file/packs"])
def test_out_that_cannot_be_a_folder_is_refused_first(where, tmp_path, capsys, monkeypatch):
    """A regular file in the way of --out (tests run as root, so permission bits do not stop
    them): one line naming --out, exit 2, before any import work."""
    (tmp_path / "file").write_text("keep me")
    out_dir = tmp_path / where
    urdf = write_small_jaw_arm(tmp_path / "src")
    code, _, err = add(capsys, monkeypatch, urdf, "--out", out_dir)
    assert code == 2
    assert_one_line_error(code, err, f"--out {out_dir}", "is a file, not a folder")
    assert (tmp_path / "file").read_text() == "keep me"


def test_staging_folder_that_cannot_be_created_is_a_pack_error(tmp_path, monkeypatch):
    """The library's own check: an OSError making the staging folder (a read-only folder, here a
    refused mkdtemp) is a one-line PackError naming the folder."""
    import tempfile

    from tscli.errors import PackError
    from tscli.importer import ImportOptions, import_robot

    urdf = write_small_jaw_arm(tmp_path / "src")

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    with pytest.raises(PackError, match=r"packs: cannot create the pack folder there \(Permission denied\)"):
        import_robot(ImportOptions(urdf=urdf, out_dir=tmp_path / "packs", acm_samples=50, check_samples=0))
    (tmp_path / "file").write_text("")
    with pytest.raises(PackError, match="Not a directory"):
        import_robot(ImportOptions(urdf=urdf, out_dir=tmp_path / "file" / "packs", acm_samples=50, check_samples=0))


PLATE_ARM = """<robot name="plate_arm">
<link name="base_link"><collision><origin xyz="0 0 0.01"/><geometry><box size="0.5 0.5 0.02"/></geometry></collision>
</link>
<link name="link1">
  <collision><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.2" length="0.02"/></geometry></collision>
  <collision><origin xyz="0 0 0.15"/><geometry><box size="0.05 0.05 0.25"/></geometry></collision>
</link>
<link name="link2"><collision><origin xyz="0 0 0.2"/><geometry><box size="0.05 0.05 0.35"/></geometry></collision>
</link>
<joint name="j1" type="revolute"><parent link="base_link"/><child link="link1"/><origin xyz="0 0 0.02"/>
  <axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" velocity="1" effort="1"/></joint>
<joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.3"/>
  <axis xyz="0 1 0"/><limit lower="-2.9" upper="2.9" velocity="1" effort="1"/></joint>
</robot>
"""
"""A 2-axis arm on a wide flat plate (0.5 x 0.5 x 0.02 m): J1 (vertical) turns a flat disc
(r 0.2 m, 5 mm above the plate) with a column, J2 (0.32 m up) a 0.35 m bar. One capsule per link
puts the plate in a capsule of radius 0.25 m and lets the disc's reach below the floor."""


def _plate_check(pack, q_rows):
    """(capsule report, FCL result) of configurations q_rows on the pack, floor at z = 0, no tool."""
    from tscli.collision.config import FeasibilityConfig
    from tscli.collision.fcl_reference import FclReference
    from tscli.collision.model import CollisionModel
    from tscli.collision.pk_poses import PkLinkPoses
    from tscli.collision.tool import ToolGeometry

    fk = PkLinkPoses(pack)
    model = CollisionModel.from_pack(pack, fk.link_names, tool=ToolGeometry.none(), config=FeasibilityConfig())
    poses = fk(torch.tensor(q_rows, dtype=torch.float64))
    return model, model.check(poses.float()), FclReference(pack, model).check(poses.numpy())


def test_capsules_agree_with_fcl_and_the_check_is_recorded(tmp_path, capsys, monkeypatch):
    urdf = tmp_path / "plate_arm.urdf"
    urdf.write_text(PLATE_ARM)
    out_dir = tmp_path / "packs"
    code, out, err = add(capsys, monkeypatch, urdf, "--out", out_dir, "--check-samples", "400")
    assert code == 0, err
    pack = load_pack(out_dir / "plate_arm")
    caps = {link.link: link.capsules for link in pack.links}
    assert len(caps["base_link"]) > 1 and max(c.radius for c in caps["base_link"]) < 0.08  # slabs (one: 0.25)
    check = pack.fcl_check
    assert check is not None and check.samples == 400
    for category in check.CATEGORIES:
        assert getattr(check, category).missed == 0
        assert getattr(check, category).fcl > 0  # the sample has real collisions to agree on
        assert check.false_alarm_rate(category) <= 0.05, (category, check)
    # the final verdict (capsule contacts decided on the meshes) agrees with FCL exactly, obstacles too
    assert check.obstacle_collision is not None and check.obstacle_collision.fcl > 0
    for category in check.categories():
        counts = getattr(check, category)
        assert counts.exact_missed == 0 and counts.exact_false_alarms == 0, (category, counts)
    assert set(check.bloat_mm) == set(caps) and all(v > 0 for v in check.bloat_mm.values())
    flat = " ".join(out.split())
    assert "collision check vs FCL on the meshes, 400 random configurations" in flat and "warning" not in flat
    assert "two-level verdict: missed 0, false alarms 0 = 0.0 %" in flat and "capsule bloat over the mesh" in flat

    # link1 turns about the vertical J1 above the floor: never floor-checked; the bar is.
    model, report, ref = _plate_check(pack, [[0.0, 0.0], [0.0, 2.0], [0.0, 2.9]])
    assert model.floor_links == ("link2",)
    # bar up: free; bar 115 deg down (its lowest point 0.16 m up): free for FCL and the capsules,
    # though a capsule around the whole plate reaches 0.26 m; bar nearly down: into plate and floor
    assert ref.self_collision.tolist() == [False, False, True] == report.self_collision.tolist()
    assert ref.floor_violation.tolist() == [False, False, True] == report.floor_violation.tolist()

    # `robots show` prints the recorded figures, --json carries them
    code, shown, _ = run_cli(capsys, monkeypatch, "robots", "show", "plate_arm", "--robot-path", out_dir)
    shown_flat = " ".join(shown.split())
    assert code == 0 and "collision check vs FCL on the meshes, 400 random configurations" in shown_flat
    assert "two-level verdict: missed 0" in shown_flat and "capsule bloat over the mesh" in shown_flat
    code, shown, _ = run_cli(capsys, monkeypatch, "robots", "show", "plate_arm", "--json", "--robot-path", out_dir)
    doc = json.loads(shown)["fcl_check"]
    assert doc["samples"] == 400 and doc["self_collision"]["missed"] == 0
    assert doc["obstacle_collision"]["exact_false_alarms"] == 0 and set(doc["bloat_mm"]) == set(caps)
    assert doc["floor_violation"]["false_alarm_rate"] == pytest.approx(check.false_alarm_rate("floor_violation"))


def test_coarse_capsules_are_warned_about(tmp_path, capsys, monkeypatch):
    """One capsule per link: the plate's capsule false-alarms against the bar; add-robot warns
    and names what to do."""
    urdf = tmp_path / "plate_arm.urdf"
    urdf.write_text(PLATE_ARM)
    code, out, err = add(capsys, monkeypatch, urdf, "--out", tmp_path / "packs", "--max-capsules", "1",
                         "--check-samples", "300")
    assert code == 0, err
    check = load_pack(tmp_path / "packs" / "plate_arm").fcl_check
    assert check.false_alarm_rate("self_collision") > 0.05 and check.self_collision.missed == 0
    flat = " ".join(out.split())
    assert "warning: self-collision:" in flat and "--max-capsules" in flat and "--tip-link" in flat
    code, shown, _ = run_cli(capsys, monkeypatch, "robots", "show", "plate_arm", "--robot-path", tmp_path / "packs")
    assert "warning: self-collision:" in " ".join(shown.split())


def test_force_replaces_an_existing_pack(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6, name="again")
    assert add(capsys, monkeypatch, urdf)[0] == 0
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, "already exists", "--force")
    code, _, err = add(capsys, monkeypatch, urdf, "--force")
    assert code == 0, err
    assert leftovers(user_pack_dir()) == sorted(
        ["again", "again/meshes", "again/robot.toml", "again/robot.urdf"]
        + [f"again/meshes/{n}.stl" for n in ["base_link"] + [f"link{i}" for i in range(1, 7)]])


# ---------------------------------------------------------------- bad input


def _bad(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / "src" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


BAD_CASES = {
    "missing file": (None, ["URDF file not found"]),
    "not xml": ("<robot name='x'><link name='a'>", ["not valid XML"]),
    "no robot root": ("<sdf version='1.6'><model name='m'/></sdf>", ["root element is <sdf>", "expected <robot>"]),
    "no movable joint": ("<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='fixed'>"
                         "<parent link='a'/><child link='b'/></joint></robot>", ["no movable joint"]),
    "xacro": ("<robot name='r' xmlns:xacro='http://www.ros.org/wiki/xacro'><xacro:macro name='m'/></robot>",
              ["unexpanded xacro"]),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_files_fail_with_one_line_and_write_nothing(case, tmp_path, capsys, monkeypatch):
    text, needles = BAD_CASES[case]
    urdf = tmp_path / "src" / "nothing.urdf" if text is None else _bad(tmp_path, "r.urdf", text)
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, str(urdf), *needles)
    assert leftovers(tmp_path / "xdg") == []


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_or_planar_joint_on_the_chain(kind, tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6, joint_types={3: kind})
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, "joint3", kind, "only revolute, continuous, prismatic and fixed")
    assert leftovers(tmp_path / "xdg") == []


def test_missing_mesh(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6)
    (tmp_path / "src" / "meshes" / "link4.obj").unlink()
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, "link 'link4'", "link4.obj", "does not exist")
    assert leftovers(tmp_path / "xdg") == []


def test_missing_package(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6, mesh_ref="package://nowhere_description/meshes/{file}")
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, "ROS package 'nowhere_description' not found", "ROS_PACKAGE_PATH")


def test_revolute_joint_without_position_limits(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6)
    urdf.write_text(urdf.read_text().replace('lower="-2.9" upper="2.9" ', "", 1))
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, "joint 'joint1'", "lower=... upper=...")
    assert leftovers(tmp_path / "xdg") == []


def test_id_of_a_registered_robot_is_refused(tmp_path, capsys, monkeypatch):
    builtin = sorted(discover().packs)[0]
    urdf = write_arm(tmp_path / "src", ARM6)
    code, _, err = add(capsys, monkeypatch, urdf, "--id", builtin, "--force")
    assert_one_line_error(code, err, f"robot id {builtin!r} already exists", "--id")
    assert leftovers(tmp_path / "xdg") == []


def test_bad_id_and_unknown_links(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6)
    code, _, err = add(capsys, monkeypatch, urdf, "--id", "bad id!")
    assert_one_line_error(code, err, "--id 'bad id!'")
    code, _, err = add(capsys, monkeypatch, urdf, "--tip-link", "nope")
    assert_one_line_error(code, err, "--tip-link 'nope' is not a link")
    code, _, err = add(capsys, monkeypatch, urdf, "--base-link", "link3", "--tip-link", "link1")
    assert_one_line_error(code, err, "'link1' is not below base link 'link3'")
    assert leftovers(tmp_path / "xdg") == []


def test_collada_without_pycollada_names_the_dependency(tmp_path, capsys, monkeypatch):
    import importlib.util

    if importlib.util.find_spec("collada") is not None:
        pytest.skip("pycollada is installed: .dae meshes are readable")
    urdf = write_arm(tmp_path / "src", ARM6)
    (tmp_path / "src" / "meshes" / "link3.dae").write_text("<COLLADA/>")
    urdf.write_text(urdf.read_text().replace("link3.stl", "link3.dae"))
    code, _, err = add(capsys, monkeypatch, urdf)
    assert_one_line_error(code, err, "link3.dae", "pycollada")


def test_collada_mesh_is_read_with_pycollada(tmp_path, capsys, monkeypatch):
    pytest.importorskip("collada")
    urdf = write_arm(tmp_path / "src", ARM6)
    mesh = trimesh.load(tmp_path / "src" / "meshes" / "link3.stl", force="mesh")
    (tmp_path / "src" / "meshes" / "link3.dae").write_bytes(trimesh.exchange.dae.export_collada(mesh))
    urdf.write_text(urdf.read_text().replace("link3.stl", "link3.dae"))
    code, out, err = add(capsys, monkeypatch, urdf, "--samples", "200")
    assert code == 0, err
    pack_mesh = trimesh.load(next((tmp_path / "xdg").rglob("link3.stl")), force="mesh")
    assert pack_mesh.volume >= 0.99 * mesh.convex_hull.volume


# ---------------------------------------------------------------- simplification


def test_enclosing_convex_respects_the_budget_and_contains_every_vertex():
    dense = trimesh.creation.icosphere(subdivisions=4, radius=0.1)  # 5120 faces
    for budget, max_ratio in ((2000, 1.02), (300, 1.1), (60, 1.6)):
        hull = enclosing_convex(dense.vertices, budget)
        assert len(hull.faces) <= budget
        assert_encloses(hull, dense.vertices)
        assert dense.volume < hull.volume < max_ratio * dense.volume
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    assert enclosing_convex(flat, 100).volume > 0
    parts = [trimesh.creation.box(extents=[0.1, 0.1, 0.1]).apply_translation([x, 0, 0]) for x in (0, 1)]
    two = simplify_parts(parts, 2000)
    assert len(two.faces) == 24 and two.volume == pytest.approx(2e-3)  # two pieces, not one hull


def sphere_twin(urdf: Path, radius: float = 0.02) -> Path:
    """The URDF with every arm link's <collision> replaced by three spheres along its axis
    (VAMP-style), too small to hold the link: the importer has to grow them."""
    import re

    text = urdf.read_text()
    for i, length in enumerate(ARM6["lengths"], start=1):
        spheres = "".join(f'<collision><origin xyz="0 0 {z:.4f}"/><geometry><sphere radius="{radius}"/></geometry>'
                          f'</collision>' for z in (0.0, length / 2, length))
        text = re.sub(rf'(<link name="link{i}">.*?)<collision>.*?</collision>', rf"\g<1>{spheres}", text, count=1,
                      flags=re.S)
    twin = urdf.with_name("spheres.urdf")
    twin.write_text(text)
    return twin


def test_collision_urdf_spheres_are_the_fast_model_grown_to_hold_the_meshes(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6)
    link_mesh(ARM6["lengths"][1], 0.05).export(urdf.parent / "meshes" / "link2.obj")  # not the dense one
    code, out, err = add(capsys, monkeypatch, urdf, "--collision-urdf", str(sphere_twin(urdf)), "--samples", "300",
                         "--check-samples", "300", "--out", tmp_path / "packs")
    assert code == 0, err
    pack = load_pack(tmp_path / "packs" / "test_arm")
    caps = {link.link: link.capsules for link in pack.links}
    for i in range(1, 7):
        assert len(caps[f"link{i}"]) == 3 and all(c.p0 == c.p1 for c in caps[f"link{i}"]), caps[f"link{i}"]  # spheres
        assert all(c.radius > 0.02 for c in caps[f"link{i}"])  # grown: 2 cm spheres cannot hold a 3-6 cm link
    assert len(caps["base_link"]) >= 1  # no spheres given for it: fitted to its mesh
    # random configurations and obstacles: the two-level verdict is exact; the capsules miss
    # nothing FCL finds but on the exact pairs, which they skip
    check = pack.fcl_check
    for category in check.categories():
        counts = getattr(check, category)
        assert counts.exact_missed == 0 and counts.exact_false_alarms == 0, (category, counts)
        assert counts.missed == 0 or (category == "self_collision" and pack.exact_pairs), (category, counts)
    assert check.obstacle_collision.fcl > 0
    assert "fast model: the <collision> elements of spheres.urdf" in (tmp_path / "packs" / "test_arm" / "robot.toml").read_text()


def test_collision_urdf_of_another_robot_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    urdf = write_arm(tmp_path / "src", ARM6)
    other = write_arm(tmp_path / "other", ARM6, name="other_arm")
    other.write_text(other.read_text().replace('"link6"', '"link6b"'))
    code, out, err = add(capsys, monkeypatch, urdf, "--collision-urdf", str(other), "--samples", "50",
                         "--out", tmp_path / "packs")
    assert_one_line_error(code, err, "--collision-urdf: no link 'link6'", "fix: give a URDF of the same robot")
    assert not (tmp_path / "packs" / "test_arm").exists()
