"""Facts about a robot model measured by sampling: allowed-collision pairs, reach, home pose.

The allowed-collision pairs follow the MoveIt Setup Assistant idea: a pair is allowed (never
checked) when the links are adjacent in the kinematic tree, collide in the default pose and at
almost every sample ("always"), or never collide in any of many random samples ("never").
Collisions are exact mesh tests with FCL through trimesh's CollisionManager.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytorch_kinematics as pk
import torch
import trimesh

from tscli.robots.pack import pair_key


@dataclass(frozen=True)
class ChainModel:
    """The serial chain of a URDF, with meshes per link, for sampling.

    Attributes:
        chain: pytorch-kinematics serial chain base → tip, float64.
        joint_names: movable joints, chain order.
        lower, upper: joint limits (rad) as float64 arrays (n,).
        meshes: link name → trimesh mesh in the link frame.
        parents: link name → nearest ancestor link that has a mesh (None at the root).
        fixed_to_base: links that no movable joint moves.
    """

    chain: pk.SerialChain
    joint_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    meshes: dict[str, trimesh.Trimesh]
    parents: dict[str, str | None]
    fixed_to_base: frozenset[str]

    def link_transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Link name → (B, 4, 4) pose in the base frame for joint batch q (B, n)."""
        poses = self.chain.forward_kinematics(torch.as_tensor(q, dtype=torch.float64), end_only=False)
        return {name: poses[name].get_matrix().numpy() for name in self.meshes if name in poses}


def load_chain_model(urdf_text: str, base_link: str, tip_link: str, meshes: dict[str, trimesh.Trimesh],
                     lower: np.ndarray, upper: np.ndarray) -> ChainModel:
    """Build the chain and the link bookkeeping needed by the samplers below."""
    chain = pk.build_serial_chain_from_urdf(urdf_text, tip_link, base_link).to(dtype=torch.float64)
    joint_names = chain.get_joint_parameter_names()
    frames = chain.get_frame_names(exclude_fixed=False)
    parents: dict[str, str | None] = {}
    fixed_to_base = set()
    last_mesh_link: str | None = None
    moved = False
    # The serial chain lists frames root → tip; a frame is moved once a movable joint precedes it.
    for name in frames:
        frame = chain.find_frame(name)
        if frame is not None and frame.joint.joint_type != "fixed":
            moved = True
        if name in meshes:
            parents[name] = last_mesh_link
            last_mesh_link = name
            if not moved:
                fixed_to_base.add(name)
    return ChainModel(chain, joint_names, lower, upper,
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
    """Allowed-collision pairs with the reason each was allowed."""

    reasons: dict[tuple[str, str], str]

    @property
    def pairs(self) -> frozenset[tuple[str, str]]:
        return frozenset(self.reasons)


def allowed_collision_pairs(model: ChainModel, default_q: np.ndarray, samples: int = 5000,
                            always_fraction: float = 0.95, seed: int = 0) -> AllowedPairs:
    """Sample the allowed-collision matrix (adjacent, default, always, never)."""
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
    counts: dict[tuple[str, str], int] = {}
    for pairs in colliding_pairs(model, q):
        for pair in pairs:
            counts[pair] = counts.get(pair, 0) + 1
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            key = pair_key(a, b)
            if key in reasons:
                continue
            n = counts.get(key, 0)
            if n == 0:
                reasons[key] = "never"
            elif n >= always_fraction * samples:
                reasons[key] = "always"
    return AllowedPairs(reasons)


def measured_reach(model: ChainModel, samples: int = 20000, seed: int = 0) -> float:
    """Max distance (m) from the second movable joint's origin (the shoulder) to the tip link."""
    rng = np.random.default_rng(seed)
    q = torch.as_tensor(rng.uniform(model.lower, model.upper, size=(samples, len(model.lower))))
    poses = model.chain.forward_kinematics(q, end_only=False)
    tip = poses[model.chain.get_frame_names(exclude_fixed=False)[-1]].get_matrix()[:, :3, 3]
    shoulder_frame = _child_of_joint(model, min(1, len(model.joint_names) - 1))
    shoulder = poses[shoulder_frame].get_matrix()[:, :3, 3]
    return float(torch.linalg.norm(tip - shoulder, dim=-1).max())


def _child_of_joint(model: ChainModel, index: int) -> str:
    joint = model.joint_names[index]
    for name in model.chain.get_frame_names(exclude_fixed=False):
        frame = model.chain.find_frame(name)
        if frame is not None and frame.joint.name == joint:
            return name
    raise KeyError(joint)


def choose_home(model: ChainModel, allowed: frozenset[tuple[str, str]], floor_z: float = 0.0,
                candidates: list[np.ndarray] | None = None, samples: int = 2000, seed: int = 1) -> np.ndarray:
    """First collision-free configuration among candidates, then random samples nearest to zero.

    Collision-free means no checked (not allowed) pair touches and no moving link goes below
    `floor_z`. Raises ValueError when none of the samples is collision-free.
    """
    n = len(model.lower)
    zero = np.clip(np.zeros(n), model.lower, model.upper)
    preferred = np.stack(list(candidates or []) + [zero, (model.lower + model.upper) / 2])
    rng = np.random.default_rng(seed)
    random = rng.uniform(model.lower, model.upper, size=(samples, n))
    random = random[np.argsort(np.linalg.norm(random - zero, axis=1))]
    # the preferred poses first: the random samples are only checked if none of them is free
    for batch in (preferred, random):
        pairs = colliding_pairs(model, batch)
        transforms = model.link_transforms(batch)
        for b, touching in enumerate(pairs):
            if touching - allowed:
                continue
            if any(_lowest_z(model.meshes[name], transforms[name][b]) < floor_z
                   for name in model.meshes if name not in model.fixed_to_base):
                continue
            return batch[b]
    raise ValueError("no collision-free configuration found among the home candidates and samples")


def _lowest_z(mesh: trimesh.Trimesh, pose: np.ndarray) -> float:
    return float((mesh.vertices @ pose[:3, :3].T + pose[:3, 3])[:, 2].min())


def load_link_meshes(pack_root: Path, mesh_paths: dict[str, str]) -> dict[str, trimesh.Trimesh]:
    """link → mesh loaded from paths relative to the pack folder."""
    return {link: trimesh.load(pack_root / rel, force="mesh") for link, rel in mesh_paths.items()}
