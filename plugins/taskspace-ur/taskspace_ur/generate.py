"""Generate the UR5e and UR10e packs from Universal Robots' published DH parameters.

    python plugins/taskspace-ur/taskspace_ur/generate.py path/to/universal_robots_dh.toml [--only ID] [--out DIR]

We write our own URDF from the DH numbers (see `taskspace_ur.dh`) and our own collision meshes:
triangulated capsules along each link's segments (`taskspace_ur.dh.link_segments`: the real
tubes, beside the DH line by ur_description's shoulder and elbow offsets), with radii chosen to
be plausible for the arm (the DH file has no shape data). The staged folder then goes through
`tscli.importer.pack_builder.finish_pack` exactly like the built-in packs, which samples the
allowed-collision pairs, reach and home pose; the capsules the meshes were built from are
handed to it as the links' collision capsules (a link with two segments keeps two capsules
instead of one fitted around both).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import trimesh

from tscli.robots.meshes import capsule_mesh
from tscli.robots.pack import Capsule
from taskspace_ur.dh import (JOINT_NAMES, LINK_NAMES, SIDE_OFFSETS_M, URParams, link_segments, load_dh,
                             urdf_joints)
from tscli.importer.pack_builder import PackSpec, commit_folder, deg, finish_pack, staging_folder
from tscli.robots.urdf_writer import LinkSpec, write_urdf

PACKS = Path(__file__).resolve().parent / "packs"
COLOR = (0.72, 0.76, 0.82, 1.0)
MESH_PATHS = {link: f"meshes/{link}.stl" for link in LINK_NAMES}
"""Link → collision mesh, relative to the pack folder."""

RADII_M = {
    "ur5e": {"base_link": 0.075, "shoulder_link": 0.065, "upper_arm_link": 0.06, "forearm_link": 0.05,
             "wrist_1_link": 0.045, "wrist_2_link": 0.045, "wrist_3_link": 0.045},
    "ur10e": {"base_link": 0.095, "shoulder_link": 0.085, "upper_arm_link": 0.075, "forearm_link": 0.06,
              "wrist_1_link": 0.05, "wrist_2_link": 0.05, "wrist_3_link": 0.05},
}
"""Collision radius per link (m): estimates of the arms' tube and housing radii, not vendor data."""

ACCELERATION_RAD_S2 = 5.0
"""Every joint's acceleration limit: Universal Robots' own MoveIt value for its arms."""
LIMITS_SOURCE = ("Universal Robots' MoveIt config for its arms (UniversalRobots/Universal_Robots_ROS2_Driver "
                 "ur_moveit_config/config/joint_limits.yaml: max_acceleration 5.0 rad/s^2 per joint, 'chosen "
                 "conservatively'; the robot itself limits torques, not accelerations)")

HOME_GUESS_DEG = (0.0, -90.0, 90.0, -90.0, -90.0, 0.0)
"""Preferred home: upper arm up, forearm forward, tool pointing down (used if collision-free)."""


def link_capsules(link: str, segments: list, radius: float) -> tuple[Capsule, ...]:
    """Capsules of `radius` along the link's segments, in the link frame.

    Two ends are moved so the volume stays where the arm is: the base capsule starts `radius`
    above the mounting plane (z = 0), and a link with no segment (the last wrist) gets a sphere
    that sits `radius` behind the flange face, so nothing pokes out in front of the flange where
    the tool goes.
    """
    if link == LINK_NAMES[0]:
        (p0, p1), = segments
        segments = [((p0[0], p0[1], p0[2] + radius), p1)]
    if not segments:
        centre = (0.0, 0.0, -radius) if link == LINK_NAMES[-1] else (0.0, 0.0, 0.0)
        segments = [(centre, centre)]
    return tuple(Capsule(tuple(p0), tuple(p1), radius) for p0, p1 in segments)


def link_mesh(capsules: tuple[Capsule, ...]) -> trimesh.Trimesh:
    """The link's collision mesh: the triangulated capsules (vertices on their surfaces)."""
    return trimesh.util.concatenate([capsule_mesh(c.p0, c.p1, c.radius) for c in capsules])


def urdf_text(params: URParams) -> str:
    """The pack's robot.urdf: the chain of `taskspace_ur.dh` with a mesh on every arm link."""
    links = [LinkSpec(link, MESH_PATHS[link], rgba=COLOR) for link in LINK_NAMES]
    links += [LinkSpec("tool0"), LinkSpec("flange")]
    return write_urdf(params.id, links, urdf_joints(params))


def build(params: URParams, out_root: Path, acm_samples: int = 5000) -> Path:
    """Write the pack for one arm into `out_root/<id>` (replacing an old one); return its folder."""
    radii = RADII_M[params.id]
    destination = out_root / params.id
    staging = staging_folder(destination)
    try:
        (staging / "meshes").mkdir()
        capsules = {link: link_capsules(link, segments, radii[link])
                    for link, segments in link_segments(params).items()}
        for link, caps in capsules.items():
            link_mesh(caps).export(staging / MESH_PATHS[link])
        (staging / "robot.urdf").write_text(urdf_text(params))
        finish_pack(staging, pack_spec(params, acm_samples, capsules))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    commit_folder(staging, destination, force=True)
    return destination


def pack_spec(params: URParams, acm_samples: int, capsules: dict[str, tuple[Capsule, ...]] | None = None) -> PackSpec:
    """What `finish_pack` needs to know about one arm (`capsules`: the ones its meshes are made of)."""
    return PackSpec(
        id=params.id, vendor="Universal Robots", model=params.model,
        base_link="base_link", flange_link="flange", tool_link="tool0", joint_names=JOINT_NAMES,
        lower=deg(params.lower_deg), upper=deg(params.upper_deg), velocity=deg(params.velocity_deg_s),
        acceleration=(ACCELERATION_RAD_S2,) * len(JOINT_NAMES), limits_source=LIMITS_SOURCE,
        mesh_paths=MESH_PATHS, reach_m=params.reach_m, payload_kg=params.payload_kg,
        repeatability_mm=params.repeatability_mm, home=deg(HOME_GUESS_DEG), acm_samples=acm_samples,
        capsules=capsules,
        notes=(f"{params.model}: generated by plugins/taskspace-ur/taskspace_ur/generate.py from Universal",
               "Robots' published standard DH parameters (joint i = Rz(theta) Tz(d) Tx(a) Rx(alpha)).",
               "base_link = DH frame 0 (ur_description's base_link is this frame turned by pi about z);",
               "tool0 = DH frame 6 (z out of the flange); flange x = tool0 z.",
               "Collision capsules: ours, along the real tubes (upper arm and forearm beside the DH line by",
               "ur_description's shoulder_offset / elbow_offset, joined along the joint axes); radii estimated",
               "(not vendor data). The kinematics are the DH model's alone."),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dh", type=Path, help="universal_robots_dh.toml")
    parser.add_argument("--only", action="append", help="build only this id (repeatable)")
    parser.add_argument("--out", type=Path, default=PACKS, help=f"output folder (default {PACKS})")
    args = parser.parse_args(argv)
    arms = load_dh(args.dh)
    for robot_id in args.only or list(arms):
        if robot_id not in RADII_M or robot_id not in SIDE_OFFSETS_M:
            parser.error(f"no collision radii or tube offsets for {robot_id!r}; known: {', '.join(RADII_M)}")
        folder = build(arms[robot_id], args.out)
        print(f"wrote {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
