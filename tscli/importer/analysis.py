"""Facts about a robot model measured by sampling: allowed-collision pairs, reach, home pose.

The allowed-collision pairs follow the MoveIt Setup Assistant idea: a pair is allowed (never
checked) when the links are adjacent in the kinematic tree, collide in the default pose, at
almost every sample ("always"), or never collide in any of many random samples ("never").
The chain is read through the one URDF parser (`tscli.kinematics.urdf`) and posed by the
float64 `Kinematics` (fused kernel). Mesh collisions are exact tests with FCL through trimesh's
CollisionManager. The same samples are run through the capsules that the batched check tests:
a pair whose capsules touch in almost every sample is allowed too ("always (capsules)"), since
checking it would reject nearly every configuration, and the home pose is chosen free for the
capsules.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import trimesh

from tscli.collision.model import CollisionModel
from tscli.kinematics.kinematics import Kinematics
from tscli.kinematics.urdf_chain import joint_limits, read_chain
from tscli.robots.pack import pair_key


@dataclass(frozen=True)
class ChainModel:
    """The serial chain of a URDF, with meshes per link, for sampling.

    Attributes:
        kinematics: float64 kinematics of the chain base → tip.
        frames: the links on the chain, base first.
        joint_names: movable joints, chain order.
        lower, upper: joint limits (rad) as float64 arrays (n,).
        meshes: link name → trimesh mesh in the link frame.
        parents: link name → nearest ancestor link that has a mesh (None at the root).
        fixed_to_base: links that no movable joint moves.
    """

    kinematics: Kinematics
    frames: tuple[str, ...]
    joint_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    meshes: dict[str, trimesh.Trimesh]
    parents: dict[str, str | None]
    fixed_to_base: frozenset[str]

    def link_transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Link name → (B, 4, 4) pose in the base frame for joint batch q (B, n)."""
        names = list(self.meshes)
        poses = link_poses(self, tuple(names), q).numpy()
        return {name: poses[:, i] for i, name in enumerate(names)}


EXACT_CAPSULE_SHARE = 0.5
"""A checked pair whose capsules touch in at least this share of the sampled configurations (and
its meshes in at most half as many) is an exact pair of the pack (`RobotPack.exact_pairs`)."""


def load_chain_model(urdf_text: str, base_link: str, tip_link: str, meshes: dict[str, trimesh.Trimesh],
                     lower: np.ndarray, upper: np.ndarray, urdf: Path = Path("robot.urdf")) -> ChainModel:
    """Build the chain of the URDF text (`urdf` names it in errors) and the link bookkeeping
    needed by the samplers below; lower, upper: (n,) joint limits."""
    spec = read_chain(urdf, base_link, tip_link, text=urdf_text)
    velocity = [joint_limits(j)[2] for j in spec.movable_joints]
    kinematics = Kinematics(spec, urdf, [float(x) for x in lower], [float(x) for x in upper], velocity,
                            dtype=torch.float64)
    joint_names = list(kinematics.joint_names)
    frames = (base_link,) + tuple(j.child for j in spec.joints)
    parents: dict[str, str | None] = {}
    fixed_to_base = set()
    last_mesh_link: str | None = None
    moved = False
    # frames run base → tip; a frame is moved once a movable joint precedes it.
    for name, joint in zip(frames, (None,) + spec.joints):
        if joint is not None and joint.movable:
            moved = True
        if name in meshes:
            parents[name] = last_mesh_link
            last_mesh_link = name
            if not moved:
                fixed_to_base.add(name)
    return ChainModel(kinematics, frames, joint_names, lower, upper,
                      {k: v for k, v in meshes.items() if k in parents}, parents, frozenset(fixed_to_base))


def colliding_pairs(model: ChainModel, q: np.ndarray) -> list[set[tuple[str, str]]]:
    """For each config in q (B, n), the set of link pairs whose meshes touch (FCL, exact)."""
    manager = trimesh.collision.CollisionManager()
    for name, mesh in model.meshes.items():
        manager.add_object(name, mesh)
    transforms = model.link_transforms(q)
    result = []
    for b in range(q.shape[0]):
        for name in model.meshes:
            manager.set_transform(name, transforms[name][b])
        _, names = manager.in_collision_internal(return_names=True)
        result.append({pair_key(a, c) for a, c in names})
    return result


@dataclass(frozen=True)
class AllowedPairs:
    """Allowed-collision pairs with the reason each was allowed.

    Attributes:
        reasons: pair -> "adjacent", "default", "always" or "never" (sampled), or "srdf: REASONS"
            (taken from an SRDF, see `srdf.pack_allowed_pairs`).
        mesh_fraction: pair -> share of the samples in which the pair's meshes touch.
        capsule_fraction: pair -> share of the samples in which the pair's capsules touch.
    """

    reasons: dict[tuple[str, str], str]
    mesh_fraction: dict[tuple[str, str], float] = field(default_factory=dict)
    capsule_fraction: dict[tuple[str, str], float] = field(default_factory=dict)

    @property
    def pairs(self) -> frozenset[tuple[str, str]]:
        return frozenset(self.reasons)

    def exact_pairs(self, checked: list[tuple[str, str]] | tuple[tuple[str, str], ...]) -> list[tuple[str, str]]:
        """The pairs of `checked` (not allowed) to leave to the exact check: their capsules touch in
        at least `EXACT_CAPSULE_SHARE` of the samples and their meshes in at most half as many
        (the capsules would flag most configurations for a pair that rarely touches)."""
        out = []
        for a, b in checked:
            key = pair_key(a, b)
            caps, mesh = self.capsule_fraction.get(key, 0.0), self.mesh_fraction.get(key, 0.0)
            if key not in self.reasons and caps >= EXACT_CAPSULE_SHARE and mesh <= 0.5 * caps:
                out.append(key)
        return sorted(out)

    def touch_comment(self, pair: tuple[str, str]) -> str:
        """The sampled touch rates of `pair`, meshes and capsules (for robot.toml)."""
        return (f"meshes touch in {100 * self.mesh_fraction.get(pair, 0.0):.1f} %, capsules in "
                f"{100 * self.capsule_fraction.get(pair, 0.0):.1f} % of the samples")

    def comment(self, pair: tuple[str, str]) -> str:
        """The reason with the sampled touch rates where they matter (for robot.toml)."""
        why = self.reasons[pair]
        if why.startswith("always") and pair in self.mesh_fraction:
            return f"{why}: {self.touch_comment(pair)}"
        if why.startswith("srdf") and self.mesh_fraction.get(pair, 0.0) > 0.0:
            return f"{why}; meshes touch in {100 * self.mesh_fraction[pair]:.1f} % of the samples"
        return why


def link_poses(model: ChainModel, link_names: tuple[str, ...], q: np.ndarray) -> torch.Tensor:
    """Frames `link_names` of the chain (B, L, 4, 4) float64 for joints q (B, n)."""
    kin = model.kinematics
    return kin.link_poses(torch.as_tensor(q, dtype=torch.float64))[:, kin.link_index(link_names)]


def capsule_pair_hits(capsules: CollisionModel, poses: torch.Tensor) -> tuple[list[tuple[str, str]], np.ndarray]:
    """Which link pairs of `capsules.self_link_pairs` have touching capsules.

    Args:
        capsules: a collision model over the links (its checked pairs are the pairs tested).
        poses: its frames (B, L, 4, 4).

    Returns the pairs and a (B, P) bool array, column j for pair j.
    """
    from tscli.collision.feasibility import capsule_segments, pair_distances

    a, b = capsule_segments(capsules, poses.to(capsules.dtype))
    d = pair_distances(a, b, capsules.capsule_radius, capsules.self_pairs)  # (B, capsule pairs)
    pairs = list(capsules.self_link_pairs)
    column = {pair: j for j, pair in enumerate(pairs)}
    owner = capsules.capsule_owner
    # (capsule pairs, link pairs) one-hot: a link pair touches when any of its capsule pairs does
    member = torch.zeros(d.shape[1], len(pairs), dtype=d.dtype)
    for row, (i, k) in enumerate(capsules.self_pairs.tolist()):
        member[row, column[pair_key(owner[i], owner[k])]] = 1.0
    return pairs, ((d < capsules.config.margin).to(d.dtype) @ member > 0).numpy()


def allowed_collision_pairs(model: ChainModel, capsules: CollisionModel, default_q: np.ndarray,
                            samples: int = 5000, always_fraction: float = 0.95, seed: int = 0) -> AllowedPairs:
    """Sample the allowed-collision matrix on the meshes and on the capsules the hot path checks.

    `capsules` must check every pair (a model of the pack without allowed pairs). A pair is
    allowed when it is adjacent (a link and its nearest ancestor with a mesh, or two links no
    joint moves), when its meshes touch in `default_q` ("default") or in at least
    `always_fraction` of the samples ("always"), or when its meshes do not touch in any sample
    ("never": skipping it can miss no collision of the meshes in the sample, however often its
    capsules touch). A checked pair whose capsules touch in most samples is left to the exact
    check (`AllowedPairs.exact_pairs`), not allowed.
    """
    names = list(model.meshes)
    reasons: dict[tuple[str, str], str] = {}
    for child, parent in model.parents.items():
        if parent is not None:
            reasons[pair_key(child, parent)] = "adjacent"
    for a in model.fixed_to_base:
        for b in model.fixed_to_base:
            if a < b:
                reasons.setdefault(pair_key(a, b), "adjacent")
    for pair in colliding_pairs(model, default_q[None])[0]:
        reasons.setdefault(pair, "default")
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower, model.upper, size=(samples, len(model.lower)))
    mesh_counts: dict[tuple[str, str], int] = {}
    for pairs in colliding_pairs(model, q):
        for pair in pairs:
            mesh_counts[pair] = mesh_counts.get(pair, 0) + 1
    pairs, hits = capsule_pair_hits(capsules, link_poses(model, capsules.link_names, q))
    capsule_counts = dict(zip(pairs, hits.sum(axis=0).tolist()))
    mesh_fraction, capsule_fraction = {}, {}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            key = pair_key(a, b)
            n_mesh, n_caps = mesh_counts.get(key, 0), capsule_counts.get(key, 0)
            mesh_fraction[key], capsule_fraction[key] = n_mesh / samples, n_caps / samples
            if key in reasons:
                continue
            if n_mesh >= always_fraction * samples:
                reasons[key] = "always"
            elif n_mesh == 0:
                reasons[key] = "never"
    return AllowedPairs(reasons, mesh_fraction, capsule_fraction)


def measured_reach(model: ChainModel, samples: int = 20000, seed: int = 0) -> float:
    """Max distance (m) from the second movable joint's origin (the shoulder) to the tip link."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower, model.upper, size=(samples, len(model.lower)))
    shoulder_frame = model.kinematics.spec.movable_joints[min(1, len(model.joint_names) - 1)].child
    poses = link_poses(model, (model.frames[-1], shoulder_frame), q)
    return float(torch.linalg.norm(poses[:, 0, :3, 3] - poses[:, 1, :3, 3], dim=-1).max())


class NoFreeHome(ValueError):
    """No configuration `choose_home` tried is free for the capsule check; what flagged them.

    Attributes:
        tried: configurations tried (candidates, zero, mid-range and the random samples).
        self_share: share of the random samples with the capsules of a checked pair touching.
        pair: the checked pair touching in most random samples (None: none touches).
        floor_share: share of the random samples with a floor-checked capsule below the floor.
        floor_link: the link below the floor in most random samples (None: none is).
    """

    def __init__(self, tried: int, self_share: float, pair: tuple[str, str] | None, floor_share: float,
                 floor_link: str | None) -> None:
        super().__init__(f"no collision-free configuration among {tried} tried")
        self.tried, self.self_share, self.pair = tried, self_share, pair
        self.floor_share, self.floor_link = floor_share, floor_link


def _no_free_home(capsules: CollisionModel, poses: torch.Tensor, tried: int) -> NoFreeHome:
    """What flags the configurations of `poses` (B, L, 4, 4): the most frequent checked pair and
    floor link, with the shares of configurations that have any."""
    from tscli.collision.feasibility import capsule_segments

    pairs, hits = capsule_pair_hits(capsules, poses)
    counts = hits.sum(axis=0)
    pair = pairs[int(np.argmax(counts))] if len(pairs) and counts.max() > 0 else None
    floor_share, floor_link = 0.0, None
    idx = capsules.floor_capsules
    if capsules.config.floor_z is not None and idx.numel():
        a, b = capsule_segments(capsules, poses.to(capsules.dtype))
        lowest = torch.minimum(a[2][:, idx], b[2][:, idx]) - capsules.capsule_radius[idx]
        below = (lowest - capsules.config.floor_z < capsules.config.margin).numpy()  # (B, floor capsules)
        owners = np.array([capsules.capsule_owner[i] for i in idx.tolist()])
        per_link = {name: int(below[:, owners == name].any(axis=1).sum()) for name in dict.fromkeys(owners)}
        floor_share = float(below.any(axis=1).mean())
        if max(per_link.values()) > 0:
            floor_link = max(per_link, key=per_link.get)
    return NoFreeHome(tried, float(hits.any(axis=1).mean()) if len(pairs) else 0.0, pair, floor_share, floor_link)


def choose_home(model: ChainModel, capsules: CollisionModel, candidates: list[np.ndarray] | None = None,
                samples: int = 2000, seed: int = 1) -> np.ndarray:
    """First configuration the capsule check finds free, among candidates, then random samples
    nearest to zero.

    Free means: no checked pair of `capsules` touching and no floor violation (the floor rules
    of `capsules.floor_links`); an exact pair whose capsules touch is decided on the meshes
    (`tscli.collision.exact`). The capsules enclose the meshes, so the meshes are free too.
    Raises NoFreeHome (a ValueError) when none of the configurations is free.
    """
    from tscli.collision.exact import exact_pairs_near, refine

    n = len(model.lower)
    zero = np.clip(np.zeros(n), model.lower, model.upper)
    preferred = np.stack(list(candidates or []) + [zero, (model.lower + model.upper) / 2])
    rng = np.random.default_rng(seed)
    random = rng.uniform(model.lower, model.upper, size=(samples, n))
    random = random[np.argsort(np.linalg.norm(random - zero, axis=1))]
    # the preferred poses first: the random samples are only checked if none of them is free
    for batch in (preferred, random):
        poses = link_poses(model, capsules.link_names, batch).to(capsules.dtype)
        report = capsules.check(poses)
        free = (~report.self_collision & ~report.floor_violation).numpy()
        near = (exact_pairs_near(capsules, poses).numpy() & free).nonzero()[0]
        if near.size:
            free[near] &= ~refine(capsules, poses[torch.from_numpy(near)])["self_collision"]
        if free.any():
            return batch[int(np.argmax(free))]
    raise _no_free_home(capsules, poses, len(preferred) + len(random))


def load_link_meshes(pack_root: Path, mesh_paths: dict[str, str]) -> dict[str, trimesh.Trimesh]:
    """link → mesh loaded from paths relative to the pack folder."""
    return {link: trimesh.load(pack_root / rel, force="mesh") for link, rel in mesh_paths.items()}
