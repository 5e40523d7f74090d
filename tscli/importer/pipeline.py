"""`import_robot`: a third-party URDF → a robot pack (`taskspace add-robot`), the stages in order.

    report = import_robot(ImportOptions(urdf=Path("ur5e.urdf")))

Parse and clean the URDF (`tscli.kinematics.urdf`) and the SRDF if one is given (`srdf`: its
planning group's chain, home state and disabled pairs), pick the chain (`chain`), read each chain
link's collision geometry and bake off-chain links into it (`pack_urdf`, `meshes`), simplify it
to one enclosing mesh of convex pieces per link (`simplify`), write the pack's URDF and meshes
into a staging folder, let `pack_builder.measure_pack` fit the capsules, sample the allowed pairs,
reach and home (`analysis`), validate the result and record the capsules' agreement with FCL on
the meshes, then rename the folder into place. Every check on the input runs before anything is
written; a failure later removes the staging folder, so an error never leaves a half-written pack.
"""
from __future__ import annotations

import hashlib
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tscli.collision.capsule_fit import DEFAULT_MAX_CAPSULES
from tscli.errors import PackError
from tscli.kinematics.urdf import UrdfModel, parse_urdf
from tscli.importer.analysis import AllowedPairs
from tscli.kinematics.rotations_np import matrix_to_quat
from tscli.importer.chain import ChainChoice, choose_chain, root_pose
from tscli.importer.joint_limits import read_joint_limits
from tscli.importer.meshes import find_package
from tscli.importer.pack_urdf import collect_geometry, continuous_limits, mesh_file_names, pack_urdf
from tscli.importer.simplify import DEFAULT_MAX_FACES, MIN_PART_FACES, simplify_parts
from tscli.importer.srdf import MappedPairs, Srdf, home_from_state, pack_allowed_pairs, parse_srdf
from tscli.robots.pack import FclCheck, RobotPack, load_pack
from tscli.importer.pack_builder import PackSpec, commit_folder, measure_pack, staging_folder
from tscli.robots.registry import discover, user_pack_dir

DEFAULT_VELOCITY = {"revolute": 1.0, "continuous": 1.0, "prismatic": 0.25}
"""Velocity limit (rad/s, m/s for prismatic) used when `<limit velocity>` is missing or zero."""
DEFAULT_CHECK_SAMPLES = 2000
"""Random configurations of the capsule-vs-FCL check that `add-robot` records and prints."""
ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]+$")
NAME_PATTERN = re.compile(r'^[^"\\\x00-\x1f]+$')
"""Link and joint names that go into robot.toml must not need TOML escapes."""


@dataclass(frozen=True)
class ImportOptions:
    """What `taskspace add-robot` was asked to do.

    Attributes:
        urdf: the URDF file.
        robot_id: pack id; None derives it from the robot's name (or the file name).
        base_link, tip_link: chain ends; None picks them (see `chain`).
        out_dir: folder that receives `<id>/`; None means the per-user pack folder.
        force: replace an existing pack folder at the destination.
        acm_samples: random configurations for the allowed-collision matrix.
        max_faces: face budget of each link's simplified mesh.
        vendor, model: names for robot.toml; None gives "unknown" and the URDF's robot name.
        robot_paths: extra pack folders searched when checking that the id is new.
        max_capsules: most capsules fitted to one link.
        check_samples: random configurations for the capsule-vs-FCL check recorded in the pack.
        srdf: MoveIt's SRDF of the robot: its planning group's chain gives the default base and
            tip links, its first group state of that group the home, its disabled pairs the
            allowed pairs (instead of sampling them).
        group: the SRDF's planning group; None: the only group with a chain.
        home_state: the group state used as home; None: the group's first.
        joint_limits: MoveIt's joint_limits.yaml: acceleration (and jerk) limits for the pack,
            its velocity limits replacing the URDF's (`tscli.importer.joint_limits`).
        collision_urdf: a second URDF of the robot whose collision elements are the fast model's
            geometry instead of fitted capsules (`tscli.importer.collision_urdf`).
        j23_factor: FANUC's J2/J3 interaction for robot.toml (-1, 0 or 1; None: not written).
    """

    urdf: Path
    robot_id: str | None = None
    base_link: str | None = None
    tip_link: str | None = None
    out_dir: Path | None = None
    force: bool = False
    acm_samples: int = 5000
    max_faces: int = DEFAULT_MAX_FACES
    vendor: str | None = None
    model: str | None = None
    robot_paths: tuple[Path, ...] = ()
    max_capsules: int = DEFAULT_MAX_CAPSULES
    check_samples: int = DEFAULT_CHECK_SAMPLES
    srdf: Path | None = None
    group: str | None = None
    home_state: str | None = None
    joint_limits: Path | None = None
    collision_urdf: Path | None = None
    j23_factor: int | None = None


@dataclass(frozen=True)
class ImportReport:
    """What was written.

    Attributes:
        pack: the pack as loaded from its final folder.
        destination: the pack folder.
        chain: the chosen chain.
        faces: link -> (faces read from the URDF's geometry, faces of the simplified mesh).
        notes: the lines written at the top of robot.toml (decisions a user should know).
        allowed: the allowed-collision pairs with their reasons and sampled touch rates.
        check: the capsule model's agreement with FCL on the meshes (None with check_samples 0).
        sampled: the pairs the sampling allows (differs from `allowed` when an SRDF gives them).
        srdf_pairs: the SRDF's disabled pairs mapped onto the pack's links (None without SRDF).
        home_source: "given" when home_rad is the SRDF's group state, else "searched".
        home_state: the SRDF group state offered as home ("" when none).
    """

    pack: RobotPack
    destination: Path
    chain: ChainChoice
    faces: dict[str, tuple[int, int]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    allowed: AllowedPairs | None = None
    check: FclCheck | None = None
    sampled: AllowedPairs | None = None
    srdf_pairs: MappedPairs | None = None
    home_source: str = "searched"
    home_state: str = ""


def default_id(model: UrdfModel) -> str:
    """Pack id from the robot's name attribute (else the file name): lower case, [a-z0-9_-]."""
    raw = model.name or model.path.stem
    return re.sub(r"[^a-z0-9_-]+", "_", raw.lower()).strip("_") or "robot"


def _clean(text: str) -> str:
    """A single line without the characters a TOML basic string would need escaped."""
    return re.sub(r'["\\\x00-\x1f]+', " ", text).strip()


def _check_names(model: UrdfModel, chain: ChainChoice) -> None:
    for name in list(chain.links) + [j.name for j in chain.joints]:
        if not NAME_PATTERN.match(name):
            raise PackError(f"{model.path}: name {name!r} on the chain contains quotes, backslashes or "
                            f"control characters; rename it in the URDF")


def _limits(model: UrdfModel, chain: ChainChoice, notes: list[str]):
    lower, upper, velocity = [], [], []
    defaulted, continuous = [], []
    for joint in chain.movable:
        if joint.kind == "continuous":
            lo, hi = continuous_limits()
            continuous.append(joint.name)
        else:
            if joint.lower is None or joint.upper is None:
                raise PackError(f"{model.path}: joint {joint.name!r} ({joint.kind}) needs <limit lower=... "
                                f"upper=...>; add the position limits to the URDF")
            lo, hi = joint.lower, joint.upper
            if not lo < hi:
                raise PackError(f"{model.path}: joint {joint.name!r}: <limit> lower {lo} is not below upper {hi}")
        v = joint.velocity
        if v is None or v <= 0:
            v = DEFAULT_VELOCITY[joint.kind]
            defaulted.append(joint.name)
        lower.append(lo)
        upper.append(hi)
        velocity.append(v)
    if continuous:
        notes.append(f"continuous joints {', '.join(continuous)}: limits set to +-2 pi rad (one turn each way)")
    if defaulted:
        notes.append(f"joints {', '.join(defaulted)}: <limit velocity> missing or zero; default "
                     f"{DEFAULT_VELOCITY['revolute']} rad/s ({DEFAULT_VELOCITY['prismatic']} m/s prismatic) used")
    return tuple(lower), tuple(upper), tuple(velocity)


def _check_destination(options: ImportOptions, robot_id: str, destination: Path) -> None:
    if destination.exists() and not options.force:
        raise PackError(f"{destination}: already exists; choose another --id or --out, or pass --force")
    # --out may name a folder still to be created: searched only once it is one
    out_dir = [options.out_dir] if options.out_dir is not None and Path(options.out_dir).is_dir() else []
    extra = list(options.robot_paths) + out_dir
    registry = discover(extra)
    existing = registry.packs.get(robot_id)
    if existing is not None and existing.root.resolve() != destination.resolve():
        raise PackError(f"robot id {robot_id!r} already exists ({existing.source}); choose another --id")


def import_robot(options: ImportOptions) -> ImportReport:
    """Import the URDF as a pack; PackError (one line) on bad input, nothing left half-written."""
    find_package.cache_clear()  # package folders may have changed since the last import
    model = parse_urdf(options.urdf)
    for option, value in (("--group", options.group), ("--home-state", options.home_state)):
        if value is not None and options.srdf is None:
            raise PackError(f"{option} {value!r}: needs --srdf FILE (the SRDF that defines it)")
    srdf = parse_srdf(options.srdf, model) if options.srdf is not None else None
    group = srdf.planning_group(options.group) if srdf is not None else None
    base_link, tip_link = options.base_link, options.tip_link
    if group is not None:
        base_link = base_link or group.chain[0]
        tip_link = tip_link or group.chain[1]
    chain = choose_chain(model, base_link, tip_link)
    _check_names(model, chain)
    robot_id = options.robot_id or default_id(model)
    if not ID_PATTERN.match(robot_id):
        raise PackError(f"--id {robot_id!r}: use letters, digits, '_' or '-' only")
    if options.acm_samples < 1:
        raise PackError(f"--samples {options.acm_samples}: must be at least 1")
    if options.max_faces < MIN_PART_FACES:
        raise PackError(f"--max-faces {options.max_faces}: must be at least {MIN_PART_FACES}")
    if options.max_capsules < 1:
        raise PackError(f"--max-capsules {options.max_capsules}: must be at least 1")
    if options.check_samples < 0:
        raise PackError(f"--check-samples {options.check_samples}: must be 0 (no check) or more")
    destination = (options.out_dir or user_pack_dir()).expanduser().absolute() / robot_id
    _check_destination(options, robot_id, destination)

    notes = [f"imported by taskspace add-robot from {model.path} (sha256 "
             f"{hashlib.sha256(model.path.read_bytes()).hexdigest()[:16]})",
             f"chain {chain.base} -> {chain.tip}, {len(chain.movable)} movable joints"
             + (" (chosen automatically: unique longest movable chain)" if chain.auto else "")
             + (f" (SRDF group {group.name!r})" if group is not None else "")]
    if chain.gripper_joints:
        notes.append(f"chain stopped before the gripper joints {', '.join(chain.gripper_joints)} (prismatic, or named "
                     f"finger/gripper/jaw), baked in at rest; to include them pass --tip-link "
                     f"{' or '.join(chain.gripper_tips)}")
    lower, upper, velocity = _limits(model, chain, notes)
    joint_names = tuple(j.name for j in chain.movable)
    dynamic = None
    if options.joint_limits is not None:
        dynamic = read_joint_limits(options.joint_limits, joint_names)
        if dynamic.velocity is not None:
            velocity = tuple(v if v is not None else u for v, u in zip(dynamic.velocity, velocity))
            notes.append(f"velocity limits from {options.joint_limits.name} where it gives them (replacing the URDF's)")
    home, home_label = None, ""
    state = srdf.state(group.name, options.home_state) if srdf is not None and group is not None else None
    if state is not None:
        home = home_from_state(srdf, state, joint_names, lower, upper)
        home_label = f"the SRDF's group_state {state.name!r} of group {state.group!r}"
    geometry = collect_geometry(model, chain)
    with_parts = [link for link in chain.links if geometry[link].parts]
    if not with_parts:
        raise PackError(f"{model.path}: no link on the chain {chain.base} -> {chain.tip} has <collision> geometry")
    srdf_pairs = None
    if srdf is not None:
        srdf_pairs = pack_allowed_pairs(srdf, _members(model, geometry, with_parts))
        notes += _srdf_notes(model, srdf, srdf_pairs)
    mesh_paths = mesh_file_names(with_parts)
    meshes, faces = {}, {}
    for link in with_parts:
        meshes[link] = simplify_parts(geometry[link].parts, options.max_faces)
        faces[link] = (sum(len(p.faces) for p in geometry[link].parts), len(meshes[link].faces))
    notes += _geometry_notes(model, chain, geometry, options.max_faces)
    if model.stripped:
        notes.append(f"stripped from the URDF: {', '.join(model.stripped)}")

    urdf_text = pack_urdf(model, chain, mesh_paths, {j.name: v for j, v in zip(chain.movable, velocity)})
    root = root_pose(model, chain.base)
    if root.stopped_at is not None:
        notes.append(f"movable joint {root.stopped_at!r} above the base: root_link is {root.link!r}, the topmost "
                     f"link fixed to the base, not the URDF's root {model.root_link!r}")
    root_note = (f"the base's pose in the URDF's root link {root.link!r} (fixed joints "
                 f"{', '.join(root.joints)})" if root.joints else
                 "the base link is the URDF's root" if root.stopped_at is None else "")
    fast = None
    if options.collision_urdf is not None:
        from tscli.importer.collision_urdf import collision_urdf_capsules

        fast = collision_urdf_capsules(options.collision_urdf, chain)
        notes.append(f"fast model: the <collision> elements of {options.collision_urdf.name} as capsules (a sphere "
                     f"one of length 0) on {len(fast)} links, each link's grown to hold its mesh; the other links' "
                     f"capsules fitted to their meshes")
    spec = PackSpec(
        id=robot_id, vendor=_clean(options.vendor or "unknown"),
        model=_clean(options.model or model.name or model.path.stem),
        base_link=chain.base, flange_link=chain.flange, tool_link=chain.tip,
        joint_names=joint_names, lower=lower, upper=upper, velocity=velocity,
        mesh_paths=mesh_paths, acm_samples=options.acm_samples, max_capsules=options.max_capsules,
        capsules=fast, capsules_grow=fast is not None,
        check_samples=options.check_samples, source=model.path, home=home, home_on_meshes=home is not None,
        home_label=home_label,
        allowed_pairs=srdf_pairs.allowed if srdf_pairs is not None else None,
        partial_pairs=srdf_pairs.partial if srdf_pairs is not None else None,
        root_link=root.link, root_to_base_xyz_m=tuple(float(v) for v in root.pose[:3, 3]),
        root_to_base_quat_xyzw=matrix_to_quat(root.pose[:3, :3]), root_note=root_note,
        acceleration=dynamic.acceleration if dynamic is not None else None,
        jerk=dynamic.jerk if dynamic is not None else None,
        limits_source=_clean(dynamic.source) if dynamic is not None else "", j23_factor=options.j23_factor,
        allowed_source=(f"the SRDF's disable_collisions ({srdf.path.name}) on the pack's links, instead of "
                        f"sampled pairs; a pair of links carrying merged fixed links is allowed when the SRDF "
                        f"disables every pair of their parts, or some and their meshes never touch in the samples"
                        if srdf is not None else ""),
        notes=tuple(_clean(n) for n in notes + ["data sheet: payload and repeatability unknown (0); "
                                                "reach_m is the measured reach"]),
    )
    staging = staging_folder(destination)
    try:
        (staging / "meshes").mkdir()
        for link, mesh in meshes.items():
            mesh.export(staging / mesh_paths[link])
        (staging / "robot.urdf").write_text(urdf_text)
        measured = measure_pack(staging, spec)
        commit_folder(staging, destination, force=options.force)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    pack = load_pack(destination, source=f"folder {destination}")
    return ImportReport(pack=pack, destination=destination, chain=chain, faces=faces, notes=spec.notes,
                        allowed=measured.allowed, check=measured.check, sampled=measured.sampled,
                        srdf_pairs=srdf_pairs, home_source=measured.home_source,
                        home_state=state.name if state is not None else "")


def _members(model: UrdfModel, geometry, links: list[str]) -> dict[str, tuple[str, ...]]:
    """Pack link -> the URDF links whose collision geometry it carries (its own and the baked ones)."""
    out = {}
    for link in links:
        names = [link] + geometry[link].rigid + geometry[link].moving
        out[link] = tuple(name for name in names if model.links[name].collision_meshes)
    return out


def _srdf_notes(model: UrdfModel, srdf: Srdf, pairs: MappedPairs) -> list[str]:
    notes = [f"SRDF {srdf.path} (sha256 {hashlib.sha256(srdf.path.read_bytes()).hexdigest()[:16]}): "
             f"{len(srdf.disabled)} disabled pairs, {len(pairs.allowed)} of them (or groups of them) on the "
             f"pack's links"]
    if srdf.robot_name and model.name and srdf.robot_name != model.name:
        notes.append(f"the SRDF is for robot {srdf.robot_name!r}, the URDF is {model.name!r}")
    if pairs.partial:
        listed = ", ".join(f"{a}-{b} ({n} of {m} part pairs)" for (a, b), (n, m) in sorted(pairs.partial.items()))
        notes.append(f"the SRDF disables some of their merged parts' pairs (allowed when their meshes never touch in "
                     f"the samples, else checked): {listed}")
    return notes


def _geometry_notes(model: UrdfModel, chain: ChainChoice, geometry, max_faces: int) -> list[str]:
    notes = [f"collision meshes: convex pieces per <collision> element (its hull, or hulls of slabs where it is "
             f"concave; enclosing, <= {max_faces} faces per link), baked into meshes/<link>.stl in the link frame; "
             f"the pack's visuals use the same meshes"]
    rigid = sorted(name for g in geometry.values() for name in g.rigid)
    moving = sorted(name for g in geometry.values() for name in g.moving)
    if rigid:
        notes.append(f"fixed to chain links, geometry baked into them: {', '.join(rigid)}")
    if moving:
        notes.append(f"off-chain movable links (e.g. gripper, mimic joints) baked at rest position "
                     f"(0 clamped to limits) into the chain link above them, not in robot.urdf: {', '.join(moving)}")
    bare = [link for link in chain.links
            if not geometry[link].parts and model.links[link].visual_meshes]
    if bare:
        notes.append(f"chain links with a <visual> but no <collision> (not collision-checked): {', '.join(bare)}")
    large = [link for link, g in geometry.items() if g.parts and
             float(np.ptp(np.vstack([p.vertices for p in g.parts]), axis=0).max()) > 5.0]
    if large:
        notes.append(f"links {', '.join(large)} are over 5 m across: check the mesh units (<mesh scale>)")
    return notes

