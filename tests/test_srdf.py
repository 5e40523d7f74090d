"""`taskspace add-robot --srdf`: MoveIt SRDF parsing (groups, chains, group states, disabled
pairs mapped onto the pack's merged links), the import that uses it, bad SRDF files refused in
one line, and the MotionBenchMaker UR5 (skipped when ../shared/mbm is absent)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from conftest import MBM_UR5
from test_add_robot import ARM6, add, assert_one_line_error, isolated_home, leftovers, write_arm  # noqa: F401
from tscli.errors import PackError
from tscli.kinematics.urdf import parse_urdf
from tscli.importer.srdf import home_from_state, pack_allowed_pairs, parse_srdf
from tscli.robots.pack import load_pack, pair_key


GRIPPER = """
<link name="gripper_base"><collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.04" length="0.04"/>
  </geometry></collision></link>
<joint name="gripper_mount" type="fixed"><parent link="tool0"/><child link="gripper_base"/>
  <origin xyz="0 0 0.01"/></joint>
<link name="finger"><collision><origin xyz="0 0 0.03"/><geometry><box size="0.01 0.01 0.06"/></geometry>
  </collision></link>
<joint name="finger_mount" type="fixed"><parent link="gripper_base"/><child link="finger"/>
  <origin xyz="0 0 0.04"/></joint>
"""
ADJACENT = [("base_link", "link1"), ("link1", "link2"), ("link2", "link3"), ("link3", "link4"),
            ("link4", "link5"), ("link5", "link6"), ("link6", "gripper_base"), ("link6", "finger"),
            ("gripper_base", "finger")]
READY = [0.0, 0.3, 0.5, 0.0, 0.4, 0.0]


def group_state(name: str, group: str, values: list[float], joints: list[str] | None = None) -> str:
    joints = joints or [f"joint{i + 1}" for i in range(len(values))]
    body = "".join(f'<joint name="{j}" value="{v}"/>' for j, v in zip(joints, values))
    return f'<group_state name="{name}" group="{group}">{body}</group_state>'


def srdf_text(*, chain: str = '<chain base_link="base_link" tip_link="tool0"/>', states: str | None = None,
              disabled: list[tuple[str, str]] | None = None, extra: str = "") -> str:
    if states is None:
        states = group_state("ready", "arm", READY) + group_state("zero", "arm", [0.0] * 6)
    pairs = ADJACENT + [("link5", "gripper_base"), ("link5", "finger"), ("link4", "gripper_base")] \
        if disabled is None else disabled
    lines = [f'<disable_collisions link1="{a}" link2="{b}" reason="{"Adjacent" if (a, b) in ADJACENT else "Never"}"/>'
             for a, b in pairs]
    return "\n".join([
        '<?xml version="1.0"?>', '<robot name="test_arm">',
        f'<group name="arm">{chain}</group>',
        '<group name="hand"><link name="gripper_base"/><link name="finger"/></group>',
        states, '<end_effector name="eef" parent_link="tool0" group="hand"/>',
        '<virtual_joint name="vj" type="fixed" parent_frame="world" child_link="base_link"/>',
        *lines, extra, "</robot>"])


def write_robot(tmp_path: Path, srdf: str | None = None) -> tuple[Path, Path]:
    urdf = write_arm(tmp_path / "src", ARM6, tool_children=GRIPPER)
    path = tmp_path / "src" / "test_arm.srdf"
    path.write_text(srdf_text() if srdf is None else srdf)
    return urdf, path


# ---------------------------------------------------------------- parsing


def test_srdf_groups_states_and_pairs_are_read(tmp_path):
    urdf, path = write_robot(tmp_path)
    srdf = parse_srdf(path, parse_urdf(urdf))
    assert srdf.robot_name == "test_arm"
    assert srdf.planning_group().name == "arm"  # "hand" is a group of links: no chain
    assert srdf.groups["arm"].chain == ("base_link", "tool0")
    assert srdf.groups["hand"].chain is None
    assert [s.name for s in srdf.states] == ["ready", "zero"]
    assert srdf.state("arm").name == "ready"
    assert srdf.state("arm", "zero").joints == {f"joint{i}": 0.0 for i in range(1, 7)}
    assert srdf.state("hand") is None
    assert len(srdf.disabled) == len(ADJACENT) + 3
    assert srdf.disabled[("finger", "link5")] == "Never"  # stored as sorted pairs
    names = tuple(f"joint{i}" for i in range(1, 7))
    assert home_from_state(srdf, srdf.state("arm"), names, (-2.9,) * 6, (2.9,) * 6) == tuple(READY)


def test_group_of_joints_forms_a_chain(tmp_path):
    joints = "".join(f'<joint name="joint{i}"/>' for i in (3, 1, 2, 4, 5, 6))
    urdf, path = write_robot(tmp_path, srdf_text(chain=joints))
    assert parse_srdf(path, parse_urdf(urdf)).groups["arm"].chain == ("base_link", "link6")


def test_disabled_pairs_map_onto_merged_links():
    """A pack pair is allowed only when every pair of the parts merged into its links is disabled."""
    from tscli.importer.srdf import Srdf

    disabled = {pair_key(a, b): "Never" for a, b in
                [("link4", "gripper_base"), ("link5", "gripper_base"), ("link5", "finger"),
                 ("link5", "link6"), ("gripper_base", "finger")]}
    srdf = Srdf(path=Path("x.srdf"), robot_name="r", disabled=disabled)
    members = {"link4": ("link4",), "link5": ("link5",), "link6": ("link6",), "tool0": ("gripper_base", "finger"),
               "flange": ()}
    mapped = pack_allowed_pairs(srdf, members)
    assert set(mapped.allowed) == {("link5", "link6"), ("link5", "tool0")}
    assert mapped.allowed[("link5", "tool0")] == "srdf: Never, 2 part pairs"
    assert mapped.partial == {("link4", "tool0"): (1, 2)}


# ---------------------------------------------------------------- the import


def test_import_takes_chain_home_and_pairs_from_the_srdf(tmp_path, capsys, monkeypatch):
    urdf, path = write_robot(tmp_path)
    code, out, err = add(capsys, monkeypatch, urdf, "--srdf", path, "--out", tmp_path / "packs")
    assert code == 0, err
    pack = load_pack(tmp_path / "packs" / "test_arm")
    assert (pack.base_link, pack.tool_link) == ("base_link", "tool0")  # the automatic tip would also be tool0
    assert pack.home == pytest.approx(READY)
    # the SRDF's pairs (not their union with sampled ones); link4-tool0, whose link4-finger part
    # pair the SRDF leaves checked, is allowed only because its meshes touch in no sample
    # (MoveIt's "never" rule for that part pair); the gripper parts' own pair is inside tool0
    expected = {pair_key(a, b) for a, b in ADJACENT[:6]} | {("link6", "tool0"), ("link5", "tool0"),
                                                            ("link4", "tool0")}
    assert pack.allowed_pairs == frozenset(expected)
    assert ("link4", "tool0") not in pack.checked_pairs()
    text = (pack.root / "robot.toml").read_text()
    assert '["link4", "tool0"],  # srdf: 1 of 2 part pairs; the meshes never touch in' in text
    assert "# allowed pairs: the SRDF's disable_collisions (test_arm.srdf)" in text
    assert "# home_rad: the SRDF's group_state 'ready' of group 'arm'" in text
    assert "link4-tool0 (1 of 2 part pairs)" in " ".join(text.split())
    assert "home: the SRDF's group_state 'ready' (free on the meshes)" in out
    assert "allowed pairs from the SRDF (instead of sampled): 9" in " ".join(out.split())
    assert "that the SRDF leaves checked (" in " ".join(out.split())


def test_home_state_and_links_on_the_command_line(tmp_path, capsys, monkeypatch):
    urdf, path = write_robot(tmp_path)
    code, _, err = add(capsys, monkeypatch, urdf, "--srdf", path, "--out", tmp_path / "packs",
                       "--home-state", "zero", "--tip-link", "flange")
    assert code == 0, err
    pack = load_pack(tmp_path / "packs" / "test_arm")
    assert pack.tool_link == "flange" and pack.home == (0.0,) * 6


def _two_chains() -> str:
    return srdf_text(extra='<group name="arm2"><chain base_link="base_link" tip_link="link6"/></group>')


BAD_SRDF = {
    "not xml": ("<robot name='x'><group name='a'>", (), ["not valid XML"]),
    "no robot root": ("<sdf version='1.6'/>", (), ["root element is <sdf>", "expected <robot>"]),
    "unknown link in a pair": (srdf_text(disabled=[("link1", "nope")]), (),
                               ["<disable_collisions link1='link1' link2='nope'>", "link 'nope' is not a link"]),
    "pair without link2": (srdf_text(disabled=[]).replace("</robot>", '<disable_collisions link1="link1"/></robot>'),
                           (), ["<disable_collisions> #1", "'link2' is missing"]),
    "unknown chain link": (srdf_text(chain='<chain base_link="base_link" tip_link="tip"/>'), (),
                           ["<group name='arm'> <chain>", "link 'tip' is not a link"]),
    "tip above base": (srdf_text(chain='<chain base_link="link3" tip_link="link1"/>'), (),
                       ["<group name='arm'> <chain>", "is not below base_link 'link3'"]),
    "joint count mismatch": (srdf_text(states=group_state("ready", "arm", READY[:5])), (),
                             ["<group_state name='ready' group='arm'>", "gives 5 joint values", "missing joint6"]),
    "state value not a number": (srdf_text(states=group_state("ready", "arm", READY).replace('"0.3"', '"up"')), (),
                                 ["<group_state name='ready'> <joint name='joint2'>", "value='up'"]),
    "state outside the limits": (srdf_text(states=group_state("ready", "arm", [0, 0, 3.5, 0, 0, 0])), (),
                                 ["<joint name='joint3'>", "outside the joint's limits"]),
    "state of an unknown group": (srdf_text(states=group_state("ready", "legs", READY)), (),
                                  ["<group_state name='ready'>", "group 'legs' is not a <group>"]),
    "state with an unknown joint": (srdf_text(states=group_state("ready", "arm", [0.0], ["knee"])), (),
                                    ["<group_state name='ready'> <joint name='knee'>", "not a joint"]),
    "two chain groups": (_two_chains(), (), ["2 groups have a chain (arm, arm2)", "--group"]),
    "unknown group": (srdf_text(), ("--group", "legs"), ["--group 'legs'", "groups: arm, hand"]),
    "group without chain": (srdf_text(), ("--group", "hand"), ["<group name='hand'> has no <chain>"]),
    "unknown home state": (srdf_text(), ("--home-state", "park"), ["--home-state 'park'", "ready, zero"]),
}


@pytest.mark.parametrize("case", list(BAD_SRDF))
def test_bad_srdf_fails_with_one_line_and_writes_nothing(case, tmp_path, capsys, monkeypatch):
    text, args, needles = BAD_SRDF[case]
    urdf, path = write_robot(tmp_path, text)
    code, _, err = add(capsys, monkeypatch, urdf, "--srdf", path, *args)
    assert code == 2
    assert_one_line_error(code, err, str(path), *needles)
    assert leftovers(tmp_path / "xdg") == []


def test_missing_srdf_and_srdf_options_without_it(tmp_path, capsys, monkeypatch):
    urdf, _ = write_robot(tmp_path)
    code, _, err = add(capsys, monkeypatch, urdf, "--srdf", tmp_path / "none.srdf")
    assert_one_line_error(code, err, "none.srdf", "SRDF file not found")
    code, _, err = add(capsys, monkeypatch, urdf, "--home-state", "ready")
    assert_one_line_error(code, err, "--home-state 'ready'", "needs --srdf")
    assert leftovers(tmp_path / "xdg") == []


def test_parse_srdf_raises_pack_error(tmp_path):
    urdf, path = write_robot(tmp_path, "not xml at all")
    with pytest.raises(PackError, match="not valid XML"):
        parse_srdf(path, parse_urdf(urdf))


# ---------------------------------------------------------------- MotionBenchMaker UR5

MBM_ALLOWED = {("base_link", "shoulder_link"), ("shoulder_link", "upper_arm_link"), ("forearm_link", "upper_arm_link"),
               ("forearm_link", "wrist_1_link"), ("wrist_1_link", "wrist_2_link"), ("wrist_1_link", "wrist_3_link"),
               ("wrist_2_link", "wrist_3_link"), ("ee_link", "wrist_3_link")}
needs_mbm = pytest.mark.skipif(not (MBM_UR5 / "ur5.srdf").is_file(),
                               reason="../shared/mbm/ur5 (MotionBenchMaker UR5) absent")


@pytest.fixture(scope="module")
def mbm_import(tmp_path_factory):
    """The MBM UR5 imported with its SRDF (one capsule per link: capsule fitting is not under test)."""
    from tscli.importer import ImportOptions, import_robot

    out = tmp_path_factory.mktemp("mbm_packs")
    return import_robot(ImportOptions(urdf=MBM_UR5 / "ur5.urdf", srdf=MBM_UR5 / "ur5.srdf", out_dir=out,
                                      robot_id="mbm_ur5_test", acm_samples=300, check_samples=0, max_capsules=1,
                                      robot_paths=(out,)))


@needs_mbm
def test_mbm_ur5_imports_with_its_srdf(mbm_import):
    pack = mbm_import.pack
    assert (pack.base_link, pack.tool_link, pack.dof) == ("base_link", "ee_link", 6)
    assert pack.home == pytest.approx([0.0, -1.57, 0.0, -1.57, 0.0, 0.0])  # group_state "home", joint order
    assert mbm_import.home_source == "given" and mbm_import.home_state == "home"
    # fts_robotside (merged into ee_link) against the wrists is not disabled by the SRDF, but the
    # merged meshes never touch in the samples (the nearest parts turn about wrist_3's axis), so
    # those two pairs are allowed, as MBM's own scenes' allowed_collision_matrix allows them
    assert pack.allowed_pairs == frozenset(MBM_ALLOWED | {("ee_link", "wrist_1_link"), ("ee_link", "wrist_2_link")})
    assert any("ee_link-wrist_1_link (10 of 11 part pairs)" in note for note in mbm_import.notes)
    # the pair the SRDF leaves checked (issue 29: its capsules overlap at the MBM start pose):
    # its capsules touch in most configurations, its meshes in few, so the exact check decides it
    assert ("base_link", "upper_arm_link") in pack.checked_pairs()
    assert pack.exact_pairs == frozenset({("base_link", "upper_arm_link")})
    assert math.isclose(pack.lower[0], -math.pi, abs_tol=1e-6)


@needs_mbm
def test_mbm_ur5_keeps_the_urdf_root(mbm_import, mbm_problems):
    """The base stands 0.9144 m above offset_link, turned 1.57 rad about z; FK from the root of
    request start joints matches pytorch-kinematics on the original URDF."""
    import numpy as np
    import pytorch_kinematics as pk
    import torch
    import yaml

    from tscli.kinematics.kinematics import Kinematics
    from tscli.kinematics.rotations_np import rpy_matrix

    pack = mbm_import.pack
    assert pack.root_frame == "offset_link"
    expected = np.eye(4)
    expected[:3, :3], expected[:3, 3] = rpy_matrix(0, 0, 1.57), (0, 0, 0.9144)
    np.testing.assert_allclose(pack.root_to_base(), expected, atol=1e-9)
    np.testing.assert_allclose(pack.base_from_root() @ pack.root_to_base(), np.eye(4), atol=1e-12)
    starts = []
    for scenario in ("box_ur5", "cage_ur5", "bookshelf_tall_ur5", "table_pick_ur5"):
        for index in (1, 7):
            doc = yaml.safe_load((mbm_problems / scenario / f"request{index:04d}.yaml").read_text())
            state = dict(zip(doc["start_state"]["joint_state"]["name"], doc["start_state"]["joint_state"]["position"]))
            goal = {c["joint_name"]: c["position"] for c in doc["goal_constraints"][0]["joint_constraints"]}
            starts += [[state[name] for name in pack.joint_names], [goal[name] for name in pack.joint_names]]
    q = torch.tensor(starts, dtype=torch.float64)
    in_base = Kinematics.from_pack(pack, dtype=torch.float64).fk(q).numpy()
    reference = pk.build_serial_chain_from_urdf((MBM_UR5 / "ur5.urdf").read_text(), "ee_link", "offset_link")
    in_root = reference.to(dtype=torch.float64).forward_kinematics(q).get_matrix().numpy()
    assert np.abs(in_root - in_base).max() > 0.5  # the root frame is not the base frame
    # pytorch-kinematics reads each joint's rpy as float32 (1e-7 rad), whatever the chain's dtype
    np.testing.assert_allclose(pack.root_to_base() @ in_base, in_root, atol=1e-6)
    # poses given in the root frame, mapped into the base frame, are where the base-frame FK puts them
    np.testing.assert_allclose(pack.to_base_frame(in_root), in_base, atol=1e-6)


def test_small_arm_records_its_world_root_and_a_root_frame_scene_maps_to_the_base(tmp_path, capsys, monkeypatch):
    import numpy as np

    from tscli.simulate.cell import entry_primitives, obstacles_in_base
    from tscli.simulate.process import ObstacleEntry

    urdf, path = write_robot(tmp_path)
    code, _, err = add(capsys, monkeypatch, urdf, "--srdf", path, "--out", tmp_path / "packs")
    assert code == 0, err
    pack = load_pack(tmp_path / "packs" / "test_arm")
    assert pack.root_frame == "world"  # write_arm roots the arm at world, fixed to base_link at the origin
    np.testing.assert_allclose(pack.root_to_base(), np.eye(4))
    text = (pack.root / "robot.toml").read_text()
    assert 'root_link = "world"' in text and "fixed joints world_joint" in text
    # a scene in a root frame with the base 1 m up, turned 90 deg about z: the cell helpers take
    # root_to_base as the robot's placement
    moved = type(pack)(**{**vars(pack), "root_link": "pedestal", "root_to_base_xyz_m": (0.0, 0.0, 1.0),
                          "root_to_base_quat_xyzw": (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))})
    box = ObstacleEntry(name="b", shape="box", position_m=(1.0, 0.0, 1.5), size_m=(0.1, 0.2, 0.3))
    obstacles = obstacles_in_base(entry_primitives(box), moved.root_to_base(), dtype=torch.float64)
    np.testing.assert_allclose(obstacles.pose[0, 0, :3, 3].numpy(), (0.0, -1.0, 0.5), atol=1e-12)
    np.testing.assert_allclose(obstacles.pose[0, 0].numpy(), moved.to_base_frame(np.array(
        [[1, 0, 0, 1.0], [0, 1, 0, 0], [0, 0, 1, 1.5], [0, 0, 0, 1]])), atol=1e-12)


@needs_mbm
@pytest.mark.parametrize("scenario", ["table_pick", "table_under_pick", "box", "bookshelf_small", "cage"])
def test_mbm_ur5_stands_right_in_its_scenes(mbm_import, mbm_problems, scenario):
    """Placed by root_to_base in the scene's (root) frame, the pack's meshes are clear of the
    MoveIt scene at the start and goal of problem 1 (MoveIt calls both valid), and the goal, a
    grasp, comes within 3 cm of an object: the root pose and the scene poses are read right."""
    import numpy as np
    import trimesh

    from tscli.kinematics.kinematics import Kinematics
    from tscli.simulate.cell import pose_matrix
    from tscli.simulate.moveit_yaml import read_motion_request, read_planning_scene

    pack = mbm_import.pack
    folder = mbm_problems / f"{scenario}_ur5"
    scene, request = read_planning_scene(folder / "scene0001.yaml"), read_motion_request(folder / "request0001.yaml")
    world = trimesh.collision.CollisionManager()
    for e in scene.entries:
        shape = trimesh.creation.box(e.size_m) if e.shape == "box" else \
            trimesh.creation.cylinder(radius=e.radius_m, height=e.length_m)
        world.add_object(e.name, shape, transform=pose_matrix(e.position_m, e.quat_xyzw))
    kin = Kinematics.from_pack(pack, dtype=torch.float64)
    index = kin.link_index(pack.link_names)
    distances = []
    for q in (request.ordered(request.start_joints, pack.joint_names),
              request.ordered(request.goals[0].joints, pack.joint_names, "goal_constraints[0]")):
        poses = kin.link_poses(torch.tensor([q], dtype=torch.float64))[0, index].numpy()
        robot = trimesh.collision.CollisionManager()
        for link, pose in zip(pack.links, poses):
            robot.add_object(link.link, trimesh.load(link.mesh, force="mesh"), transform=pack.root_to_base() @ pose)
        distances.append(robot.min_distance_other(world))
    start, goal = distances
    assert start > 0.0 and goal > 0.0, distances
    if scenario != "box":  # box_ur5's goals hover above the box's open top
        assert goal < 0.03, distances
