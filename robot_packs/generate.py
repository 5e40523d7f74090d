"""Generate the built-in robot packs from a kinematic facts file.

    python robot_packs/generate.py path/to/facts.toml [--only ID]

The facts file states, per robot, joint origins/axes/limits/velocities, fixed frames (flange,
tool0) and a capsule (two end points, an enclosing radius) per link in the link frame. We write
our own URDF from those numbers and our own collision meshes (triangulated capsules), then hand
the folder to `finish_pack`, which measures the allowed-collision pairs, reach and home pose.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

from tscli.robots.meshes import capsule_mesh
from tscli.importer.pack_builder import PackSpec, commit_folder, deg, finish_pack, staging_folder
from tscli.robots.urdf_writer import JointSpec, LinkSpec, write_urdf

HERE = Path(__file__).resolve().parent
VENDORS = {"lrmate200id4s": "FANUC", "crx10ia": "FANUC", "gofa5": "ABB"}
J23_FACTOR = {"lrmate200id4s": 1, "crx10ia": 1}
"""FANUC's J2/J3 interaction (controller J3 = J3_urdf - J2_urdf): ROS-Industrial's fanuc driver's
J23_factor for the LR Mate 200iD (robot_interface_streaming_lrmate200id.launch: 1); the CRX's from
the facts file's joint-angle note (FANUC's fanuc_driver adds J2 to J3 when reading over RMI)."""
COLORS = {
    "lrmate200id4s": (0.95, 0.8, 0.1, 1.0),
    "crx10ia": (0.92, 0.92, 0.9, 1.0),
    "gofa5": (0.85, 0.87, 0.9, 1.0),
}
# The collision home of a six-axis arm: elbow up, wrist bent so the tool points down.
HOME_GUESS_DEG = {
    "lrmate200id4s": [0, 0, 0, 0, -90, 0],
    "crx10ia": [0, 0, 0, 0, -90, 0],
    "gofa5": [0, 0, 0, 0, 90, 0],
}

# No vendor publishes joint accelerations (or jerks) for these arms: the packs carry estimates,
# each joint reaching its velocity limit in RAMP_S seconds (acceleration = velocity / RAMP_S).
RAMP_S = {"lrmate200id4s": 0.25, "crx10ia": 0.5, "gofa5": 0.5}
UR_COMPARISON = ("near Universal Robots' own MoveIt limit for its cobots (ur_moveit_config joint_limits.yaml: "
                 "5 rad/s^2 at 3.14 rad/s, 0.63 s)")
LIMITS_SOURCE = {
    "lrmate200id4s": "estimate: FANUC publishes no joint accelerations for the LR Mate 200iD/4S; each joint reaches "
                     "its velocity limit in 0.25 s (acceleration = velocity / 0.25 s), a round figure for a small "
                     "industrial arm; replace with measured values where you have them",
    "crx10ia": "estimate: FANUC publishes no joint accelerations for the CRX-10iA; each joint reaches its velocity "
               f"limit in 0.5 s (acceleration = velocity / 0.5 s), a round figure for a collaborative arm, "
               f"{UR_COMPARISON}; FANUC's ROS 2 MoveIt config (FANUC-CORPORATION/fanuc_driver "
               "fanuc_moveit_config/config/joint_limits.yaml) sets 0.4 rad/s^2 (J1-J3) and 1.0 rad/s^2 (J4-J6) for "
               "MoveIt planning, 5 s to full J1 speed, not taken here",
    "gofa5": "estimate: ABB publishes no joint accelerations for the GoFa CRB 15000; each joint reaches its velocity "
             f"limit in 0.5 s (acceleration = velocity / 0.5 s), a round figure for a collaborative arm, "
             f"{UR_COMPARISON}",
}


def build(robot_id: str, facts: dict, out_root: Path) -> None:
    f = facts[robot_id]
    tool_frame = f["tool0_link"]
    mesh_paths = {link["name"]: f"meshes/{link['name']}.stl" for link in f["links"]}
    links = {link["name"]: LinkSpec(link["name"], mesh_paths[link["name"]], rgba=COLORS[robot_id])
             for link in f["links"]}
    joints = []
    for j in f["joints"]:
        joints.append(JointSpec(
            name=j["name"], parent=j["parent"], child=j["child"], kind=j["type"],
            xyz=tuple(j["origin_xyz_m"]), rpy=tuple(j["origin_rpy_rad"]), axis=tuple(j["axis"]),
            lower=math.radians(j["lower_deg"]), upper=math.radians(j["upper_deg"]),
            velocity=math.radians(j["max_velocity_deg_s"]), effort=float(j.get("effort_limit_in_source", 0.0)),
        ))
    for fr in f["fixed_frames"]:
        joints.append(JointSpec(name=fr["joint"], parent=fr["parent"], child=fr["child"], kind="fixed",
                                xyz=tuple(fr["origin_xyz_m"]), rpy=tuple(fr["origin_rpy_rad"])))
    if tool_frame != "tool0":
        # REP-199 name for the vendor's frame (FANUC calls it fanuc_flange): identical pose.
        fr = next(x for x in f["fixed_frames"] if x["child"] == tool_frame)
        joints.append(JointSpec(name=f"{fr['parent']}-tool0", parent=fr["parent"], child="tool0", kind="fixed",
                                xyz=tuple(fr["origin_xyz_m"]), rpy=tuple(fr["origin_rpy_rad"])))
    for j in joints:
        for name in (j.parent, j.child):
            links.setdefault(name, LinkSpec(name))

    destination = out_root / robot_id
    staging = staging_folder(destination)
    (staging / "meshes").mkdir()
    for link in f["links"]:
        mesh = capsule_mesh(link["capsule_p0_m"], link["capsule_p1_m"], link["radius_enclosing_m"])
        mesh.export(staging / mesh_paths[link["name"]])
    (staging / "robot.urdf").write_text(write_urdf(f.get("ros_name", robot_id), list(links.values()), joints))
    ds = f["datasheet"]
    spec = PackSpec(
        id=robot_id, vendor=VENDORS[robot_id], model=f["model"],
        base_link=f["base_link"], flange_link=f["flange_link"], tool_link="tool0",
        joint_names=tuple(f["joint_names"]),
        lower=deg([j["lower_deg"] for j in f["joints"]]), upper=deg([j["upper_deg"] for j in f["joints"]]),
        velocity=deg([j["max_velocity_deg_s"] for j in f["joints"]]),
        acceleration=deg([j["max_velocity_deg_s"] / RAMP_S[robot_id] for j in f["joints"]]),
        limits_source=LIMITS_SOURCE[robot_id], j23_factor=J23_FACTOR.get(robot_id),
        mesh_paths=mesh_paths, reach_m=ds["reach_mm"] / 1000, payload_kg=ds["payload_kg"],
        repeatability_mm=ds["repeatability_mm_plusminus"], home=deg(HOME_GUESS_DEG[robot_id]),
        notes=(f"{f['model']}: generated by robot_packs/generate.py from kinematic facts",
               f"(source description: {f['source']['repo']} @ {f['source']['commit'][:10]}, {f['source']['path']}).",
               "Collision meshes are capsules enclosing the vendor collision meshes' vertices.",
               f["joint_angle_convention"][:200] + "..."),
    )
    finish_pack(staging, spec)
    commit_folder(staging, destination, force=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("facts", type=Path)
    parser.add_argument("--only", action="append")
    args = parser.parse_args(argv)
    facts = tomllib.loads(args.facts.read_text())
    for robot_id in args.only or facts["meta"]["robots"]:
        build(robot_id, facts, HERE)
        print(f"wrote {HERE / robot_id}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
