"""The robot pack: one folder with `robot.toml`, a URDF and collision meshes.

`load_pack(folder)` reads and validates the folder and returns a `RobotPack`. Every problem
raises `PackError` with a message that names the file, the field and what is wrong. The format
is documented in `docs/robot-packs.md`; keep the two in step.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tscli.errors import PackError
from tscli.kinematics.rotations_np import quat_to_matrix
from tscli.kinematics.urdf import parse_urdf

PACK_FILE = "robot.toml"
FORMAT_VERSION = 1
MOVABLE_JOINT_TYPES = ("revolute", "continuous", "prismatic")
UNIT_QUAT_TOLERANCE = 1e-6
"""Largest | |q| - 1 | of `robot.root_to_base_quat_xyzw` accepted (it is normalised on loading)."""


@dataclass(frozen=True)
class Capsule:
    """A capsule in a link frame: all points within `radius` of the segment p0–p1 (metres)."""

    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class LinkCollision:
    """Collision geometry of one link.

    Attributes:
        link: URDF link name.
        mesh: absolute path of the exact collision mesh (the reference for FCL), in the link frame.
        capsules: capsules that together enclose the mesh (never smaller than it).
    """

    link: str
    mesh: Path
    capsules: tuple[Capsule, ...]


@dataclass(frozen=True)
class Datasheet:
    """Vendor data-sheet figures, plus the reach measured on the model by sampling."""

    reach_m: float
    payload_kg: float
    repeatability_mm: float
    reach_measured_m: float | None = None


@dataclass(frozen=True)
class CheckCounts:
    """Agreement of the capsule check with FCL on the meshes for one category (configurations).

    Attributes:
        fcl: flagged by FCL on the meshes.
        capsules: flagged by the capsule check (the fast model alone).
        missed: flagged by FCL, not by the capsules (0 for a sound model).
        false_alarms: flagged by the capsules, not by FCL.
        exact_missed, exact_false_alarms: the same for the final, two-level verdict (the
            capsules' contacts decided on the meshes, `tscli.collision.exact`); None in packs
            written before it was recorded.
    """

    fcl: int
    capsules: int
    missed: int
    false_alarms: int
    exact_missed: int | None = None
    exact_false_alarms: int | None = None


@dataclass(frozen=True)
class FclCheck:
    """The capsule model measured against FCL on the meshes (`taskspace add-robot` records it).

    Attributes:
        samples: uniform random configurations inside the joint limits.
        seed: seed of those configurations (torch generator).
        self_collision, floor_violation: counts for the checked pairs and the floor at z = 0
            (no tool, no obstacles).
        obstacle_collision: counts for the links against random obstacles (`obstacles` boxes,
            spheres and cylinders within reach per configuration); None when not recorded.
        obstacles: obstacles per configuration of that category (0 when not recorded).
        bloat_mm: per link, how far its capsules reach beyond its mesh (mm, `link_bloat`);
            empty when not recorded.
    """

    samples: int
    seed: int
    self_collision: CheckCounts
    floor_violation: CheckCounts
    obstacle_collision: CheckCounts | None = None
    obstacles: int = 0
    bloat_mm: dict[str, float] = field(default_factory=dict)

    CATEGORIES = ("self_collision", "floor_violation")
    OPTIONAL_CATEGORIES = ("obstacle_collision",)

    def categories(self) -> tuple[str, ...]:
        """The categories recorded in this check."""
        return self.CATEGORIES + tuple(c for c in self.OPTIONAL_CATEGORIES if getattr(self, c) is not None)

    def false_alarm_rate(self, category: str) -> float:
        """False alarms / configurations FCL finds free in `category` (0 when none is free)."""
        counts: CheckCounts = getattr(self, category)
        free = self.samples - counts.fcl
        return counts.false_alarms / free if free else 0.0


@dataclass(frozen=True)
class RobotPack:
    """One robot, as loaded from its pack folder.

    Attributes:
        id: short unique id used on the command line (`crx10ia`).
        vendor, model: human names.
        dof: number of movable joints in the serial chain base_link → tool_link.
        root: the pack folder (absolute).
        urdf: absolute path of the URDF.
        base_link, flange_link, tool_link: frame names in the URDF; tool_link is the default IK frame.
        joint_names: movable joints of the chain, URDF order.
        lower, upper: position limits (rad), never wrapped to ±pi.
        velocity: velocity limits (rad/s).
        home: a collision-free home configuration (rad).
        datasheet: vendor figures.
        links: collision geometry per link, chain order.
        allowed_pairs: link pairs that self-collision checks skip (sorted name pairs).
        exact_pairs: checked link pairs that the capsules do not decide (their capsules touch in
            most configurations while their meshes rarely do): the capsule check skips them and
            the two-level verdict decides them on the meshes wherever their capsules touch
            (`tscli.collision.exact`). Sorted name pairs, disjoint from `allowed_pairs`.
        source: where the pack was found (entry point or folder); set by the registry.
        fcl_check: the capsule model's agreement with FCL on the meshes, as recorded when the
            pack was written (`[collision.fcl_check]`); None when not recorded.
        root_link: the root link of the URDF the pack was made from ("" or base_link: the base
            is the root). Scenes and poses given in the URDF's frame are in this link's frame.
        root_to_base_xyz_m, root_to_base_quat_xyzw: the base link's pose in the root link
            (fixed; the identity when the base is the root); the quaternion is unit.
        acceleration: per-joint acceleration limits (rad/s², m/s² prismatic), None when the pack
            has none (`joints.acceleration_rad_s2`).
        jerk: per-joint jerk limits (rad/s³), None when the pack has none (`joints.jerk_rad_s3`).
        limits_source: where the acceleration (and jerk) limits come from: a data sheet, a vendor
            file, or "estimate: ..." with how they were chosen ("" without them).
        j23_factor: FANUC's J2/J3 interaction (`robot.j23_factor`, -1, 0 or 1): the controller's
            J3 = J3_urdf - j23_factor * J2_urdf, as ROS-Industrial's FANUC driver's `J23_factor`;
            None when the pack does not say (FANUC programs need it, `tscli.programs.joints`).
    """

    id: str
    vendor: str
    model: str
    dof: int
    root: Path
    urdf: Path
    base_link: str
    flange_link: str
    tool_link: str
    joint_names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    home: tuple[float, ...]
    datasheet: Datasheet
    links: tuple[LinkCollision, ...]
    allowed_pairs: frozenset[tuple[str, str]] = field(default_factory=frozenset)
    exact_pairs: frozenset[tuple[str, str]] = field(default_factory=frozenset)
    source: str = ""
    fcl_check: FclCheck | None = None
    root_link: str = ""
    root_to_base_xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    root_to_base_quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    acceleration: tuple[float, ...] | None = None
    jerk: tuple[float, ...] | None = None
    limits_source: str = ""
    j23_factor: int | None = None

    @property
    def root_frame(self) -> str:
        """The URDF's root link (the base link when the pack records none)."""
        return self.root_link or self.base_link

    def root_to_base(self) -> np.ndarray:
        """(4, 4) float64 pose of the base link in the root link (maps base coordinates to root ones)."""
        out = np.eye(4)
        out[:3, :3] = quat_to_matrix(self.root_to_base_quat_xyzw)
        out[:3, 3] = self.root_to_base_xyz_m
        return out

    def base_from_root(self) -> np.ndarray:
        """(4, 4) float64 inverse of `root_to_base`: maps root coordinates to base coordinates."""
        t = self.root_to_base()
        out = np.eye(4)
        out[:3, :3] = t[:3, :3].T
        out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
        return out

    def to_base_frame(self, poses) -> np.ndarray:
        """Poses (..., 4, 4) given in the root frame, expressed in the base frame (float64)."""
        return self.base_from_root() @ np.asarray(poses, dtype=np.float64)

    @property
    def link_names(self) -> tuple[str, ...]:
        """Names of the links that carry collision geometry, chain order."""
        return tuple(link.link for link in self.links)

    def checked_pairs(self) -> list[tuple[str, str]]:
        """Link pairs that self-collision checks test: all pairs minus the allowed ones."""
        names = self.link_names
        pairs = []
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                if pair_key(a, b) not in self.allowed_pairs:
                    pairs.append((a, b))
        return pairs


def pair_key(a: str, b: str) -> tuple[str, str]:
    """The canonical (sorted) form of a link pair."""
    return (a, b) if a <= b else (b, a)


class _Reader:
    """Typed access to a parsed TOML document that raises PackError naming file and field."""

    def __init__(self, path: Path, data: dict[str, Any]):
        self.path = path
        self.data = data

    def fail(self, key: str, problem: str) -> PackError:
        return PackError(f"{self.path}: field '{key}': {problem}")

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ...) -> Any:
        node: Any = self.data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                if default is not ...:
                    return default
                raise self.fail(key, "missing; add it (see docs/robot-packs.md)")
            node = node[part]
        if kind is float and isinstance(node, int) and not isinstance(node, bool):
            node = float(node)
        if not isinstance(node, kind) or (kind is not bool and isinstance(node, bool)):
            want = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
            raise self.fail(key, f"expected {want}, got {type(node).__name__} {node!r}")
        return node

    def floats(self, key: str, n: int | None = None, node: Any = ...) -> tuple[float, ...]:
        values = self.get(key, list) if node is ... else node
        if n is not None and len(values) != n:
            raise self.fail(key, f"expected {n} numbers, got {len(values)}")
        out = []
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise self.fail(key, f"expected finite numbers, got {v!r}")
            out.append(float(v))
        return tuple(out)

    def strings(self, key: str, n: int | None = None) -> tuple[str, ...]:
        values = self.get(key, list)
        if n is not None and len(values) != n:
            raise self.fail(key, f"expected {n} names, got {len(values)}")
        if not all(isinstance(v, str) and v for v in values):
            raise self.fail(key, "expected a list of non-empty strings")
        return tuple(values)


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning I/O and syntax errors into PackError."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise PackError(f"{path}: not found; a pack folder must contain {PACK_FILE}") from None
    except tomllib.TOMLDecodeError as exc:
        raise PackError(f"{path}: not valid TOML: {exc}") from None


def urdf_structure(urdf: Path) -> tuple[set[str], dict[str, str]]:
    """Links and joints (name → type) of a URDF (the one URDF parser), or PackError if it does not parse."""
    model = parse_urdf(urdf)
    return set(model.links), {name: joint.kind for name, joint in model.joints.items()}


def _fcl_check(r: _Reader) -> FclCheck | None:
    """The optional `[collision.fcl_check]` table."""
    if r.get("collision.fcl_check", dict, None) is None:
        return None
    key = "collision.fcl_check"

    def count(field_key: str, node: Any, limit: int) -> int:
        if isinstance(node, bool) or not isinstance(node, int) or not 0 <= node <= limit:
            raise r.fail(field_key, f"expected a whole number in [0, {limit}], got {node!r}")
        return node

    samples = r.get(f"{key}.samples", int)
    if samples < 1:
        raise r.fail(f"{key}.samples", f"must be at least 1, got {samples}")
    seed = r.get(f"{key}.seed", int)
    counts = {}
    for category in FclCheck.CATEGORIES + FclCheck.OPTIONAL_CATEGORIES:
        if category in FclCheck.OPTIONAL_CATEGORIES and r.get(f"{key}.{category}", dict, None) is None:
            continue
        table = r.get(f"{key}.{category}", dict)
        values = {}
        for name in ("fcl", "capsules", "missed", "false_alarms", "exact_missed", "exact_false_alarms"):
            if name not in table:
                if name.startswith("exact_"):
                    continue
                raise r.fail(f"{key}.{category}.{name}", "missing; add it (see docs/robot-packs.md)")
            values[name] = count(f"{key}.{category}.{name}", table[name], samples)
        if values["missed"] > values["fcl"] or values["false_alarms"] > values["capsules"]:
            raise r.fail(f"{key}.{category}", "missed must not exceed fcl, nor false_alarms capsules")
        if values.get("exact_missed", 0) > values["fcl"]:
            raise r.fail(f"{key}.{category}", "exact_missed must not exceed fcl")
        counts[category] = CheckCounts(**values)
    obstacles = r.get(f"{key}.obstacles", int, 0)
    if isinstance(obstacles, bool) or obstacles < 0:
        raise r.fail(f"{key}.obstacles", f"expected a whole number >= 0, got {obstacles!r}")
    bloat = r.get(f"{key}.bloat_mm", dict, {})
    for link, value in bloat.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < 1e6:
            raise r.fail(f"{key}.bloat_mm.{link}", f"expected a distance in mm >= 0, got {value!r}")
    return FclCheck(samples=samples, seed=seed, obstacles=obstacles,
                    bloat_mm={str(k): float(v) for k, v in bloat.items()}, **counts)


def _root(r: _Reader, base_link: str, urdf_links: set[str], urdf_name: str):
    """The optional `robot.root_link` and `robot.root_to_base_*` fields (identity by default)."""
    root_link = r.get("robot.root_link", str, base_link)
    if not root_link:
        raise r.fail("robot.root_link", "must be a non-empty link name (or leave it out: the base is the root)")
    if root_link != base_link and root_link in urdf_links:
        raise r.fail("robot.root_link", f"{root_link!r} is a link of {urdf_name}, which is rooted at base_link "
                                        f"{base_link!r}; the root is the link above the base in the original URDF")
    has_xyz = r.get("robot.root_to_base_xyz_m", list, None) is not None
    has_quat = r.get("robot.root_to_base_quat_xyzw", list, None) is not None
    xyz = r.floats("robot.root_to_base_xyz_m", 3) if has_xyz else (0.0, 0.0, 0.0)
    quat = r.floats("robot.root_to_base_quat_xyzw", 4) if has_quat else (0.0, 0.0, 0.0, 1.0)
    norm = math.sqrt(sum(q * q for q in quat))
    if abs(norm - 1.0) > UNIT_QUAT_TOLERANCE:
        raise r.fail("robot.root_to_base_quat_xyzw", f"{list(quat)} has norm {norm:.9g}; write a unit quaternion "
                                                     f"x y z w, e.g. [0.0, 0.0, 0.0, 1.0]")
    quat = tuple(q / norm for q in quat)
    if root_link == base_link:
        identity = all(abs(v) <= 1e-9 for v in xyz) and all(abs(a - b) <= 1e-9 for a, b in zip(quat, (0, 0, 0, 1)))
        if not identity and (has_xyz or has_quat):
            raise r.fail("robot.root_to_base_xyz_m" if has_xyz else "robot.root_to_base_quat_xyzw",
                         f"root_link is the base link {base_link!r}, so root_to_base must be the identity; set "
                         f"robot.root_link to the URDF's root link")
    return root_link, xyz, quat


def _dynamic_limits(r: _Reader, dof: int):
    """The optional `joints.acceleration_rad_s2`, `joints.jerk_rad_s3` and `joints.limits_source`:
    each limit > 0; jerk only with acceleration; a source whenever there is a limit."""
    values = {}
    for key in ("acceleration_rad_s2", "jerk_rad_s3"):
        if r.get(f"joints.{key}", list, None) is None:
            values[key] = None
            continue
        limits = r.floats(f"joints.{key}", dof)
        if any(v <= 0 for v in limits):
            raise r.fail(f"joints.{key}", f"every limit must be > 0, got {list(limits)}")
        values[key] = limits
    acceleration, jerk = values["acceleration_rad_s2"], values["jerk_rad_s3"]
    if jerk is not None and acceleration is None:
        raise r.fail("joints.jerk_rad_s3", "jerk limits need acceleration limits; add joints.acceleration_rad_s2")
    source = r.get("joints.limits_source", str, "")
    if acceleration is not None and not source.strip():
        raise r.fail("joints.limits_source", "missing; name where the acceleration limits come from (a data sheet, "
                                             "a vendor file) or write \"estimate: ...\" and how they were chosen")
    if acceleration is None and source:
        raise r.fail("joints.limits_source", "given without joints.acceleration_rad_s2; add the limits or remove it")
    return acceleration, jerk, source


def _joints(r: _Reader, dof: int, urdf_joints: dict[str, str], urdf_name: str):
    """[joints]: names (movable joints of the URDF), position limits, velocity limits and home."""
    names = r.strings("joints.names", dof)
    for name in names:
        if urdf_joints.get(name) not in MOVABLE_JOINT_TYPES:
            raise r.fail("joints.names", f"{name!r} is not a movable joint of {urdf_name}")
    lower = r.floats("joints.lower_rad", dof)
    upper = r.floats("joints.upper_rad", dof)
    for i, (lo, hi) in enumerate(zip(lower, upper)):
        if not lo < hi:
            raise r.fail("joints.lower_rad", f"joint {names[i]}: lower {lo} is not below upper {hi}")
    velocity = r.floats("joints.velocity_rad_s", dof)
    if any(v <= 0 for v in velocity):
        raise r.fail("joints.velocity_rad_s", "every velocity limit must be > 0")
    return names, lower, upper, velocity


def _home(r: _Reader, names: tuple[str, ...], lower: tuple[float, ...], upper: tuple[float, ...], dof: int):
    """`joints.home_rad`, inside the position limits."""
    home = r.floats("joints.home_rad", dof)
    for i, q in enumerate(home):
        if not lower[i] <= q <= upper[i]:
            raise r.fail("joints.home_rad", f"joint {names[i]}: {q} is outside [{lower[i]}, {upper[i]}]")
    return home


def _collision_link(r: _Reader, path: Path, root: Path, entry: Any, key: str, urdf_links: set[str],
                    urdf_name: str) -> LinkCollision:
    """One `[[collision.links]]` entry (at `key`): a URDF link, its mesh file and its capsules."""
    if not isinstance(entry, dict):
        raise r.fail(key, "expected a table with name, mesh and capsules")
    sub = _Reader(path, entry)
    name = sub.get("name", str)
    if name not in urdf_links:
        raise r.fail(f"{key}.name", f"link {name!r} is not in {urdf_name}")
    mesh = (root / sub.get("mesh", str)).resolve()
    if not mesh.is_file():
        raise r.fail(f"{key}.mesh", f"file {mesh} does not exist")
    capsules = []
    for j, cap in enumerate(sub.get("capsules", list)):
        ckey = f"{key}.capsules[{j}]"
        if not isinstance(cap, dict):
            raise r.fail(ckey, "expected a table {p0, p1, radius}")
        radius = cap.get("radius")
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
            raise r.fail(f"{ckey}.radius", f"expected a number > 0, got {radius!r}")
        capsules.append(
            Capsule(
                p0=r.floats(f"{ckey}.p0", 3, cap.get("p0", [])),
                p1=r.floats(f"{ckey}.p1", 3, cap.get("p1", [])),
                radius=float(radius),
            )
        )
    if not capsules:
        raise r.fail(f"{key}.capsules", f"link {name!r} needs at least one capsule")
    return LinkCollision(link=name, mesh=mesh, capsules=tuple(capsules))


def _link_pairs(r: _Reader, links: list[LinkCollision], key: str) -> frozenset[tuple[str, str]]:
    """`collision.<key>`: a list of [link, link] pairs of links that have collision geometry."""
    collision_names = {link.link for link in links}
    pairs = set()
    for i, pair in enumerate(r.get(f"collision.{key}", list, [])):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            raise r.fail(f"collision.{key}[{i}]", f"expected [link, link], got {pair!r}")
        for name in pair:
            if name not in collision_names:
                raise r.fail(f"collision.{key}[{i}]", f"{name!r} has no collision geometry")
        pairs.add(pair_key(*pair))
    return frozenset(pairs)


def _exact_pairs(r: _Reader, links: list[LinkCollision], allowed: frozenset[tuple[str, str]]
                 ) -> frozenset[tuple[str, str]]:
    """`collision.exact_pairs`: checked pairs left to the exact check (none of them allowed)."""
    exact = _link_pairs(r, links, "exact_pairs")
    for pair in sorted(exact & allowed):
        raise r.fail("collision.exact_pairs", f"{list(pair)} is also in collision.allowed_pairs; an allowed pair is "
                     f"never checked, so list it in one of the two")
    return exact


def load_pack(folder: str | Path, source: str = "") -> RobotPack:
    """Read and validate a pack folder; raise PackError naming file and field on any problem."""
    root = Path(folder).resolve()
    path = root / PACK_FILE
    r = _Reader(path, read_toml(path))

    version = r.get("format_version", int)
    if version != FORMAT_VERSION:
        raise r.fail("format_version", f"this taskspace reads version {FORMAT_VERSION}, got {version}")

    robot_id = r.get("robot.id", str)
    if not robot_id or not all(c.isalnum() or c in "_-" for c in robot_id):
        raise r.fail("robot.id", f"{robot_id!r} must be non-empty letters, digits, '_' or '-'")
    dof = r.get("robot.dof", int)
    if dof < 1:
        raise r.fail("robot.dof", f"must be at least 1, got {dof}")

    urdf = (root / r.get("robot.urdf", str)).resolve()
    if not urdf.is_file():
        raise r.fail("robot.urdf", f"file {urdf} does not exist")
    urdf_links, urdf_joints = urdf_structure(urdf)
    frames = {}
    for key in ("base_link", "flange_link", "tool_link"):
        name = r.get(f"robot.{key}", str)
        if name not in urdf_links:
            raise r.fail(f"robot.{key}", f"link {name!r} is not in {urdf.name}")
        frames[key] = name

    root_link, root_xyz, root_quat = _root(r, frames["base_link"], urdf_links, urdf.name)
    names, lower, upper, velocity = _joints(r, dof, urdf_joints, urdf.name)
    acceleration, jerk, limits_source = _dynamic_limits(r, dof)
    home = _home(r, names, lower, upper, dof)

    datasheet = Datasheet(
        reach_m=r.get("datasheet.reach_m", float),
        payload_kg=r.get("datasheet.payload_kg", float),
        repeatability_mm=r.get("datasheet.repeatability_mm", float),
        reach_measured_m=r.get("datasheet.reach_measured_m", float, None),
    )

    entries = r.get("collision.links", list)
    if not entries:
        raise r.fail("collision.links", "at least one link with collision geometry is needed")
    links = [_collision_link(r, path, root, entry, f"collision.links[{i}]", urdf_links, urdf.name)
             for i, entry in enumerate(entries)]
    allowed = _link_pairs(r, links, "allowed_pairs")
    exact = _exact_pairs(r, links, allowed)

    return RobotPack(
        id=robot_id,
        vendor=r.get("robot.vendor", str),
        model=r.get("robot.model", str),
        dof=dof,
        root=root,
        urdf=urdf,
        base_link=frames["base_link"],
        flange_link=frames["flange_link"],
        tool_link=frames["tool_link"],
        joint_names=names,
        lower=lower,
        upper=upper,
        velocity=velocity,
        home=home,
        datasheet=datasheet,
        links=tuple(links),
        allowed_pairs=allowed,
        exact_pairs=exact,
        source=source,
        fcl_check=_fcl_check(r),
        root_link=root_link,
        root_to_base_xyz_m=root_xyz,
        root_to_base_quat_xyzw=root_quat,
        acceleration=acceleration,
        jerk=jerk,
        limits_source=limits_source,
        j23_factor=_j23_factor(r),
    )


def _j23_factor(r: _Reader) -> int | None:
    """The optional `robot.j23_factor`: -1, 0 or 1."""
    value = r.get("robot.j23_factor", int, None)
    if value is not None and value not in (-1, 0, 1):
        raise r.fail("robot.j23_factor", f"expected -1, 0 or 1 (FANUC's J2/J3 interaction), got {value}")
    return value
