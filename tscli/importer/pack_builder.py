"""Turn a staged folder (URDF + link-frame meshes) into a validated pack, written atomically.

Both the built-in generator and `taskspace add-robot` end here: they stage `robot.urdf` and
`meshes/<link>.stl` in a temporary folder beside the destination, then `finish_pack` (or
`measure_pack`, which also returns what it found) measures what a pack needs (enclosing
capsules, allowed-collision pairs, reach, home pose, optionally the capsules' agreement with
FCL), writes `robot.toml`, loads the result with the normal validator and only then renames it
into place.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import trimesh

from tscli.collision.capsule_fit import DEFAULT_MARGIN, DEFAULT_MAX_CAPSULES, fit_capsules, point_capsule_distance
from tscli.collision.model import CollisionModel
from tscli.collision.tool import ToolGeometry
from tscli.errors import PackError
from tscli.importer.analysis import (
    AllowedPairs,
    NoFreeHome,
    allowed_collision_pairs,
    choose_home,
    link_poses,
    load_chain_model,
    load_link_meshes,
    measured_reach,
)
from tscli.robots.pack import (
    FORMAT_VERSION,
    PACK_FILE,
    Capsule,
    CheckCounts,
    Datasheet,
    FclCheck,
    LinkCollision,
    RobotPack,
    load_pack,
)


@dataclass(frozen=True)
class PackSpec:
    """What the caller knows about the robot before measurement.

    Attributes:
        id, vendor, model: names (see RobotPack).
        base_link, flange_link, tool_link: URDF frames.
        joint_names: movable joints of the chain, URDF order.
        lower, upper, velocity: limits (rad, rad/s).
        mesh_paths: link → mesh path relative to the pack folder (link frame, metres).
        reach_m, payload_kg, repeatability_mm: data sheet (reach 0 → the measured reach is used).
        home: preferred home configuration, used if collision-free.
        acm_samples: random samples for the allowed-collision matrix.
        notes: free-text lines written as comments at the top of robot.toml.
        capsules: link → the capsules its mesh was built from (a generator's triangulated
            capsules), kept as that link's collision capsules (radius + the fit margin) instead
            of the fitted ones; they must enclose the mesh.
        capsules_grow: given capsules that leave part of a mesh outside are grown (every radius
            of the link by the largest gap, bounded on the mesh subdivided to `GROW_EDGE_M` edges,
            plus that edge) instead of refused (`--collision-urdf`).
        max_capsules: most capsules fitted to one link (`fit_capsules`).
        check_samples: random configurations for the recorded capsule-vs-FCL check; 0: none.
        source: the file named in errors about the robot (the user's URDF); None: the staged
            robot.urdf.
        allowed_pairs: given allowed pairs (pair -> reason, written as its comment), used instead
            of the sampled ones (an SRDF's matrix); the sampling still runs for the touch rates.
        allowed_source: what the given pairs come from, for the comment above them.
        partial_pairs: pairs whose given source disables only some part pairs (pair -> (disabled,
            part pairs), `srdf.MappedPairs.partial`): allowed too when their meshes touch in no
            sample (the part pairs left checked never touch: MoveIt's "never" rule).
        home_on_meshes: keep `home` when the meshes are free there (FCL: checked pairs and the
            floor), even where the capsules touch; else `home` must be free for the capsules.
        home_label: where `home` comes from (e.g. an SRDF group state), for the comment above
            `home_rad`; "" writes none.
        root_link, root_to_base_xyz_m, root_to_base_quat_xyzw: the source URDF's root link and
            the base's fixed pose in it (`robot.root_link`, ...); "" writes none (the base is
            the root).
        root_note: comment written above them (how the pose was found).
        acceleration, jerk: per-joint limits (rad/s², rad/s³) for `joints.acceleration_rad_s2` /
            `joints.jerk_rad_s3`; None writes none.
        limits_source: where they come from (`joints.limits_source`; required with them).
        j23_factor: FANUC's J2/J3 interaction for `robot.j23_factor` (None writes none).
    """

    id: str
    vendor: str
    model: str
    base_link: str
    flange_link: str
    tool_link: str
    joint_names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    mesh_paths: dict[str, str]
    reach_m: float = 0.0
    payload_kg: float = 0.0
    repeatability_mm: float = 0.0
    home: tuple[float, ...] | None = None
    acm_samples: int = 5000
    notes: tuple[str, ...] = ()
    capsules: dict[str, tuple[Capsule, ...]] | None = None
    capsules_grow: bool = False
    max_capsules: int = DEFAULT_MAX_CAPSULES
    check_samples: int = 0
    source: Path | None = None
    allowed_pairs: dict[tuple[str, str], str] | None = None
    allowed_source: str = ""
    partial_pairs: dict[tuple[str, str], tuple[int, int]] | None = None
    home_on_meshes: bool = False
    home_label: str = ""
    root_link: str = ""
    root_to_base_xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    root_to_base_quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    root_note: str = ""
    acceleration: tuple[float, ...] | None = None
    jerk: tuple[float, ...] | None = None
    limits_source: str = ""
    j23_factor: int | None = None


GROW_EDGE_M = 0.005
"""Edge length (m) the mesh is subdivided to when given capsules are grown to hold it: every point
of a face lies within one edge of a vertex, and a capsule's distance changes at most as fast as the
point moves, so growing by the largest vertex gap plus this edge holds the whole mesh."""

CHECK_SEED = 0
"""Seed of the configurations of the recorded capsule-vs-FCL check."""


def _num(x: float) -> str:
    return repr(round(float(x), 9))


def _list(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _str(value: str) -> str:
    """A TOML basic string (JSON escaping is valid TOML for these)."""
    return json.dumps(value, ensure_ascii=False)


def _strs(values) -> str:
    return "[" + ", ".join(_str(v) for v in values) + "]"


def robot_toml(spec: PackSpec, home: np.ndarray, reach_measured: float,
               capsules: dict[str, list], allowed: AllowedPairs, exact: list[tuple[str, str]] = (),
               check: FclCheck | None = None, home_given: bool = True) -> str:
    """The robot.toml text for a measured pack (`exact`: the pairs left to the exact check;
    `check`: the FCL agreement to record; `home_given`: whether `home` is the spec's home, for
    the `home_label` comment)."""
    home_comment = []
    if spec.home_label:
        home_comment = [f"# home_rad: {spec.home_label}" if home_given else
                        f"# home_rad: not {spec.home_label} (it collides there); the first free home candidate"]
    lines = [f"# {line}" for line in spec.notes]
    lines += [
        f"format_version = {FORMAT_VERSION}",
        "",
        "[robot]",
        f"id = {_str(spec.id)}",
        f"vendor = {_str(spec.vendor)}",
        f"model = {_str(spec.model)}",
        f"dof = {len(spec.joint_names)}",
        'urdf = "robot.urdf"',
        f"base_link = {_str(spec.base_link)}",
        f"flange_link = {_str(spec.flange_link)}",
        f"tool_link = {_str(spec.tool_link)}",
        *([] if spec.j23_factor is None else [f"j23_factor = {spec.j23_factor}"]),
        *_root_lines(spec),
        "",
        "[joints]",
        f"names = {_strs(spec.joint_names)}",
        f"lower_rad = {_list(spec.lower)}",
        f"upper_rad = {_list(spec.upper)}",
        f"velocity_rad_s = {_list(spec.velocity)}",
        *_dynamic_lines(spec),
        *home_comment,
        f"home_rad = {_list(home)}",
        "",
        "[datasheet]",
        f"reach_m = {_num(spec.reach_m or reach_measured)}",
        f"payload_kg = {_num(spec.payload_kg)}",
        f"repeatability_mm = {_num(spec.repeatability_mm)}",
        "# max distance shoulder (origin of the 2nd joint) -> tool link over 20 000 random configurations",
        f"reach_measured_m = {_num(reach_measured)}",
        "",
        "[collision]",
        f"# allowed pairs: {spec.allowed_source}" if spec.allowed_pairs is not None else
        f"# allowed pairs sampled over {spec.acm_samples} random configurations (FCL on the meshes, "
        "and the capsules)",
        "allowed_pairs = [",
    ]
    for (a, b) in sorted(allowed.reasons):
        lines.append(f"  [{_str(a)}, {_str(b)}],  # {allowed.comment((a, b))}")
    lines.append("]")
    if exact:
        lines += ["# exact pairs: checked pairs whose capsules touch in most configurations while their meshes rarely "
                  "do; the capsule check skips them, the two-level verdict decides them on the meshes",
                  "exact_pairs = ["]
        lines += [f"  [{_str(a)}, {_str(b)}],  # {allowed.touch_comment((a, b))}" for a, b in exact]
        lines.append("]")
    if check is not None:
        lines += ["", "[collision.fcl_check]",
                  f"# the capsules (capsules, missed, false_alarms) and the two-level verdict (exact_*) against "
                  f"FCL on the meshes over {check.samples} random configurations (no tool, floor at z = 0, "
                  f"3 to {check.obstacles} random obstacles each); bloat_mm: how far each link's capsules reach "
                  f"beyond its mesh",
                  f"samples = {check.samples}", f"seed = {check.seed}"]
        if check.obstacles:
            lines.append(f"obstacles = {check.obstacles}")
        for category in check.categories():
            c = getattr(check, category)
            exact = ("" if c.exact_missed is None else
                     f", exact_missed = {c.exact_missed}, exact_false_alarms = {c.exact_false_alarms}")
            lines.append(f"{category} = {{ fcl = {c.fcl}, capsules = {c.capsules}, missed = {c.missed}, "
                         f"false_alarms = {c.false_alarms}{exact} }}")
        if check.bloat_mm:
            lines.append("bloat_mm = { " + ", ".join(f"{_str(link)} = {round(v, 1)}" for link, v in check.bloat_mm.items())
                         + " }")
    for link, caps in capsules.items():
        lines += ["", "[[collision.links]]", f"name = {_str(link)}", f"mesh = {_str(spec.mesh_paths[link])}",
                  "capsules = ["]
        for cap in caps:
            lines.append(f"  {{ p0 = {_list(cap.p0)}, p1 = {_list(cap.p1)}, radius = {_num(cap.radius)} }},")
        lines.append("]")
    return "\n".join(lines) + "\n"


def _dynamic_lines(spec: PackSpec) -> list[str]:
    lines = []
    if spec.acceleration is not None:
        lines.append(f"acceleration_rad_s2 = {_list(spec.acceleration)}")
    if spec.jerk is not None:
        lines.append(f"jerk_rad_s3 = {_list(spec.jerk)}")
    if spec.limits_source:
        lines.append(f"limits_source = {_str(spec.limits_source)}")
    return lines


def _root_lines(spec: PackSpec) -> list[str]:
    if not spec.root_link:
        return []
    note = [f"# {spec.root_note}"] if spec.root_note else []
    return note + [f"root_link = {_str(spec.root_link)}",
                   f"root_to_base_xyz_m = {_list(spec.root_to_base_xyz_m)}",
                   f"root_to_base_quat_xyzw = {_list(spec.root_to_base_quat_xyzw)}"]


@dataclass(frozen=True)
class MeasuredPack:
    """What `measure_pack` found.

    Attributes:
        pack: the validated pack as loaded from the staging folder.
        allowed: the allowed-collision pairs with their reasons and sampled touch rates.
        check: the capsule model's agreement with FCL (None when `spec.check_samples` is 0).
        sampled: the pairs the sampling allows (the same as `allowed` unless the spec gives them).
        home_source: "given" (the spec's home, free on the meshes or the capsules) or "searched"
            (the first free candidate of `choose_home`).
    """

    pack: RobotPack
    allowed: AllowedPairs
    check: FclCheck | None
    sampled: AllowedPairs | None = None
    home_source: str = "searched"


def finish_pack(staging: Path, spec: PackSpec) -> RobotPack:
    """Measure the staged robot, write robot.toml into `staging` and validate it."""
    return measure_pack(staging, spec).pack


def measure_pack(staging: Path, spec: PackSpec) -> MeasuredPack:
    """Fit the capsules, sample the allowed pairs (meshes and capsules), reach and home, write
    robot.toml into `staging`, validate it and, with `spec.check_samples`, record the capsules'
    agreement with FCL on the meshes (`[collision.fcl_check]`)."""
    from tscli.collision.exact import link_bloat
    from tscli.collision.validation import AGREEMENT_OBSTACLES, capsule_agreement

    urdf_text = (staging / "robot.urdf").read_text()
    meshes = load_link_meshes(staging, spec.mesh_paths)
    lower, upper = np.array(spec.lower), np.array(spec.upper)
    model = load_chain_model(urdf_text, spec.base_link, spec.tool_link, meshes, lower, upper,
                             staging / "robot.urdf")
    source = spec.source or staging / "robot.urdf"
    missing = set(spec.mesh_paths) - set(model.meshes)
    if missing:
        raise PackError(f"{source}: links {sorted(missing)} have meshes but are not on the "
                        f"chain {spec.base_link} -> {spec.tool_link}")
    home_guess = np.clip(np.array(spec.home if spec.home is not None else np.zeros(len(lower))), lower, upper)
    capsules = {link: _link_capsules(spec, link, mesh, staging) for link, mesh in model.meshes.items()}
    reach = measured_reach(model)
    draft = _draft(staging, spec, capsules, home_guess, reach)
    frames = model.frames
    every_pair = CollisionModel.from_pack(draft, frames, tool=ToolGeometry.none())
    sampled = allowed_collision_pairs(model, every_pair, home_guess, samples=spec.acm_samples)
    allowed = sampled
    if spec.allowed_pairs is not None:
        reasons = dict(spec.allowed_pairs)
        for key, (disabled, parts) in (spec.partial_pairs or {}).items():
            if sampled.mesh_fraction.get(key, 0.0) == 0.0:
                reasons[key] = (f"srdf: {disabled} of {parts} part pairs; the meshes never touch in "
                                f"{spec.acm_samples} samples")
        allowed = AllowedPairs(reasons, sampled.mesh_fraction, sampled.capsule_fraction)
    checked_pack = replace(draft, allowed_pairs=allowed.pairs)
    checked_pack = replace(checked_pack, exact_pairs=frozenset(allowed.exact_pairs(checked_pack.checked_pairs())))
    checked = CollisionModel.from_pack(checked_pack, frames, tool=ToolGeometry.none())
    home = None
    if spec.home is not None and spec.home_on_meshes and _mesh_free(model, checked_pack, checked, home_guess):
        home = home_guess
    try:
        if home is None:
            home = choose_home(model, checked, candidates=[home_guess])
    except NoFreeHome as exc:
        raise PackError(f"{source}: {no_home_message(exc, spec)}") from None
    given = spec.home is not None and bool(np.array_equal(home, home_guess))
    exact = sorted(checked_pack.exact_pairs)
    (staging / PACK_FILE).write_text(robot_toml(spec, home, reach, capsules, allowed, exact, home_given=given))
    pack = load_pack(staging)
    check = None
    if spec.check_samples > 0:
        stats = capsule_agreement(pack, spec.check_samples, seed=CHECK_SEED, obstacles=AGREEMENT_OBSTACLES)
        bloat = {name: 1000.0 * value for name, value in link_bloat(pack).items()}
        check = FclCheck(spec.check_samples, CHECK_SEED, obstacles=AGREEMENT_OBSTACLES, bloat_mm=bloat, **{
            name: CheckCounts(fcl=s.fcl_positive, capsules=s.torch_positive, missed=s.missed,
                              false_alarms=s.false_alarms, exact_missed=e.missed, exact_false_alarms=e.false_alarms)
            for name, (s, e) in stats.items()})
        (staging / PACK_FILE).write_text(robot_toml(spec, home, reach, capsules, allowed, exact, check,
                                                    home_given=given))
        pack = load_pack(staging)
    return MeasuredPack(pack, allowed, check, sampled, "given" if given else "searched")


def _mesh_free(model, pack: RobotPack, checked: CollisionModel, q: np.ndarray) -> bool:
    """True when FCL on the meshes finds no checked pair touching and no floor violation at q."""
    from tscli.collision.fcl_reference import FclReference

    result = FclReference(pack, checked).check(link_poses(model, checked.link_names, q[None]).numpy())
    return not (bool(result.self_collision[0]) or bool(result.floor_violation[0]))


def no_home_message(exc: NoFreeHome, spec: PackSpec) -> str:
    """What flagged every configuration the home search tried, and what to change (one line).

    A cause that flags every random configuration is named alone; else each that flags some.
    """
    causes = []  # (share, what, fix)
    if exc.pair is not None:
        causes.append((exc.self_share, f"the capsules of a checked pair touch (most often {exc.pair[0]}-{exc.pair[1]})",
                       f"tighter capsules (--max-capsules {2 * spec.max_capsules}), or a chain that ends before the "
                       f"parts that touch (--tip-link)"))
    if exc.floor_link is not None:
        causes.append((exc.floor_share, f"a link's capsules reach below the floor, z = 0 in the frame of "
                       f"{spec.base_link!r} (most often {exc.floor_link})",
                       "a --base-link whose origin is on the floor, or the robot raised above z = 0 in the URDF"))
    if any(share >= 1.0 for share, _, _ in causes):
        causes = [c for c in causes if c[0] >= 1.0]
    found = "; ".join(f"{what} in {100 * share:.0f} %" for share, what, _ in causes) or "no pair or link named"
    fixes = "; or ".join(fix for _, _, fix in causes) or "check the meshes and the joint limits"
    return (f"no home pose found: the capsule check flags each of the {exc.tried} configurations tried "
            f"(zero, mid-range, random): {found} of the random ones; fix: {fixes}")


def _draft(staging: Path, spec: PackSpec, capsules: dict[str, list[Capsule]], home: np.ndarray,
           reach: float) -> RobotPack:
    """The pack in memory before its allowed pairs and home are known (every pair checked)."""
    return RobotPack(
        id=spec.id, vendor=spec.vendor, model=spec.model, dof=len(spec.joint_names), root=staging,
        urdf=staging / "robot.urdf", base_link=spec.base_link, flange_link=spec.flange_link,
        tool_link=spec.tool_link, joint_names=spec.joint_names, lower=spec.lower, upper=spec.upper,
        velocity=spec.velocity, home=tuple(float(x) for x in home),
        datasheet=Datasheet(spec.reach_m or reach, spec.payload_kg, spec.repeatability_mm, reach),
        links=tuple(LinkCollision(link, (staging / spec.mesh_paths[link]).resolve(), tuple(caps))
                    for link, caps in capsules.items()),
        root_link=spec.root_link, root_to_base_xyz_m=spec.root_to_base_xyz_m,
        root_to_base_quat_xyzw=spec.root_to_base_quat_xyzw, acceleration=spec.acceleration, jerk=spec.jerk,
        limits_source=spec.limits_source, j23_factor=spec.j23_factor,
    )


def _link_capsules(spec: PackSpec, link: str, mesh, staging: Path) -> list[Capsule]:
    """The given capsules of `link` (inflated by the fit margin; with `spec.capsules_grow` grown to
    hold the whole mesh, `GROW_EDGE_M`), else capsules fitted to its mesh (`fit_capsules`, at most
    `spec.max_capsules`).

    Raises PackError when given capsules leave a mesh vertex outside all of them (and may not grow).
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    given = (spec.capsules or {}).get(link)
    if not given:
        return list(fit_capsules(vertices, np.asarray(mesh.faces), max_capsules=spec.max_capsules))
    caps = [Capsule(tuple(map(float, c.p0)), tuple(map(float, c.p1)), float(c.radius) + DEFAULT_MARGIN) for c in given]
    if spec.capsules_grow:
        dense, _ = trimesh.remesh.subdivide_to_size(vertices, np.asarray(mesh.faces), max_edge=GROW_EDGE_M)
        gap = float(np.min([point_capsule_distance(dense, c) for c in caps], axis=0).max())
        if gap + GROW_EDGE_M > 0.0:
            caps = [Capsule(c.p0, c.p1, c.radius + max(gap, 0.0) + GROW_EDGE_M) for c in caps]
        return caps
    outside = float(np.min([point_capsule_distance(vertices, c) for c in caps], axis=0).max())
    if outside > 0.0:
        raise PackError(f"{staging / spec.mesh_paths[link]}: the capsules given for {link!r} do not enclose its mesh "
                        f"(a vertex {outside * 1000:.3f} mm outside them)")
    return caps


def staging_folder(destination: Path) -> Path:
    """A fresh temporary folder beside `destination` (same file system, so rename is atomic).

    Raises PackError when the folder cannot be created there (read-only, a file in the way).
    """
    try:
        destination.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{destination.name}.staging-", dir=destination.parent))
    except OSError as exc:
        raise PackError(f"{destination.parent}: cannot create the pack folder there "
                        f"({exc.strerror or exc}); choose another --out folder") from None
    staging.chmod(0o755)  # mkdtemp makes it private; a pack is ordinary readable data
    return staging


def commit_folder(staging: Path, destination: Path, force: bool = False) -> None:
    """Move the staged folder to `destination`; an existing one is replaced only with force.

    The old folder is first renamed aside, so a crash leaves either the old or the new pack.
    """
    if destination.exists():
        if not force:
            shutil.rmtree(staging, ignore_errors=True)
            raise PackError(f"{destination}: already exists; choose another --out or --id, or pass --force")
        aside = destination.with_name(f".{destination.name}.old-{os.getpid()}")
        os.rename(destination, aside)
        os.rename(staging, destination)
        shutil.rmtree(aside, ignore_errors=True)
    else:
        os.rename(staging, destination)


def deg(values) -> tuple[float, ...]:
    """Degrees → radians (a tuple), for specs written in degrees."""
    return tuple(math.radians(v) for v in values)
