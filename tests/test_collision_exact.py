"""The two-level verdict (capsules, then FCL on the pairs they flag) equals FCL on the meshes.

Two robots imported here (a 6-axis arm with a gripper baked into its tool link, a 7-axis arm:
boxy and thin parts make the capsules raise false alarms), random scenes and near-contact
configurations (pairs across an FCL contact boundary bisected to 1/256 of their joint line).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

import robot_packs
from test_add_robot import ARM6, ARM7, gripper_xml, link_mesh, write_arm
from tscli.collision.capsule_fit import DEFAULT_MARGIN, fit_capsule
from tscli.collision.config import FeasibilityConfig
from tscli.collision.exact import CONTACT_CATEGORIES, capsule_bloat, enclosure_gap
from tscli.collision.fcl_reference import FclReference
from tscli.collision.model import CollisionModel
from tscli.collision.multi import MultiRobotCollision
from tscli.collision.obstacles import Obstacles
from tscli.collision.validation import random_scenes
from tscli.robots.pack import load_pack


@pytest.fixture(scope="module")
def packs(tmp_path_factory):
    from tscli.importer import ImportOptions, import_robot

    root = tmp_path_factory.mktemp("two_level")
    out = []
    for name, arm, tool in (("tl_gripper", ARM6, gripper_xml(mimic=True)), ("tl_arm7", ARM7, "")):
        urdf = write_arm(root / "src" / name, arm, name=name, tool_children=tool)
        link_mesh(arm["lengths"][1], 0.05).export(urdf.parent / "meshes" / "link2.obj")  # not the dense one
        out.append(import_robot(ImportOptions(urdf=urdf, out_dir=root / "packs", acm_samples=300, max_capsules=1,
                                              check_samples=0)).pack)
    return out


def flags(report) -> dict[str, np.ndarray]:
    return {name: getattr(report, name).numpy() for name in CONTACT_CATEGORIES}


def fcl_flags(reference: FclReference, poses: torch.Tensor, obstacles: Obstacles) -> dict[str, np.ndarray]:
    result = reference.check(poses.double().numpy(), obstacles)
    return {name: getattr(result, name) for name in CONTACT_CATEGORIES}


def near_contact(pack, model, reference, n: int, seed: int, steps: int = 8):
    """Configurations on both sides of an FCL contact boundary: pairs (free, colliding) of random
    scenes, bisected `steps` times along the joint line (each scene keeps its obstacles)."""
    from tscli.collision.pk_poses import PkLinkPoses

    fk = PkLinkPoses(pack, dtype=torch.float64)
    scenes = random_scenes(pack, 2 * n, obstacles=6, seed=seed, min_count=3)
    obstacles = scenes.obstacles
    any_contact = lambda q: np.any(list(fcl_flags(reference, fk(q), obstacles).values()), axis=0)  # noqa: E731
    a, b = scenes.q, scenes.q.roll(1, dims=0)
    hit_a, hit_b = any_contact(a), any_contact(b)
    keep = torch.from_numpy(hit_a != hit_b)
    free = torch.where(torch.from_numpy(hit_a)[:, None], b, a)[keep]
    hit = torch.where(torch.from_numpy(hit_a)[:, None], a, b)[keep]
    obstacles = obstacles.select(keep.nonzero().squeeze(1))
    for _ in range(steps):
        mid = 0.5 * (free + hit)
        m = torch.from_numpy(np.any(list(fcl_flags(reference, fk(mid), obstacles).values()), axis=0))
        hit = torch.where(m[:, None], mid, hit)
        free = torch.where(m[:, None], free, mid)
    q = torch.cat([free, hit])
    return q, fk(q), Obstacles.cat([obstacles, obstacles])


@pytest.mark.parametrize("which", [0, 1])
def test_two_level_equals_fcl_on_random_and_near_contact_configurations(packs, which):
    pack = packs[which]
    scenes = random_scenes(pack, 100, obstacles=6, seed=5 + which, min_count=3)
    model = CollisionModel.from_pack(pack, scenes.link_names, config=FeasibilityConfig())
    reference = FclReference(pack, model)
    nq, nposes, nobs = near_contact(pack, model, reference, 40, seed=50 + which)
    false_alarms = 0
    for q, poses, obs in ((scenes.q, scenes.link_poses, scenes.obstacles), (nq, nposes, nobs)):
        poses32 = poses.float()
        fast = flags(model.check(poses32, q.float(), obs))
        exact = flags(model.check(poses32, q.float(), obs, exact=True))
        truth = fcl_flags(reference, poses32, obs)
        for name in CONTACT_CATEGORIES:
            assert not (truth[name] & ~fast[name]).any(), f"{pack.id} {name}: the capsules missed a contact"
            assert (exact[name] == truth[name]).all(), (
                f"{pack.id} {name}: two-level {exact[name].sum()} vs FCL {truth[name].sum()}, "
                f"missed {(truth[name] & ~exact[name]).sum()}, false alarms {(exact[name] & ~truth[name]).sum()}")
            false_alarms += int((fast[name] & ~truth[name]).sum())
        assert any(truth[name].any() for name in CONTACT_CATEGORIES)
    assert false_alarms > 0, "the capsules raised no false alarm: the test does not exercise level 2"


def test_multi_robot_exact_verdict_is_each_robots_own(packs):
    from tscli.kinematics import Kinematics
    from tscli.kinematics.multi import MultiRobotKinematics

    kins = [Kinematics.from_pack(p, dtype=torch.float32) for p in packs]
    models = [CollisionModel.from_pack(p, k.link_names) for p, k in zip(packs, kins)]
    index = torch.tensor([0, 1] * 40)
    multi_kin = MultiRobotKinematics(kins, index)
    g = torch.Generator().manual_seed(3)
    n = multi_kin.dof
    lo = torch.stack([torch.nn.functional.pad(k.lower, (0, n - k.dof)) for k in kins])[index]
    hi = torch.stack([torch.nn.functional.pad(k.upper, (0, n - k.dof)) for k in kins])[index]
    q = lo + (hi - lo) * torch.rand(index.numel(), n, generator=g)
    obstacles = random_scenes(packs[0], index.numel(), obstacles=6, seed=9, min_count=3).obstacles
    poses = multi_kin.link_poses(q)
    report = MultiRobotCollision(models, index).check(poses, None, obstacles, exact=True)
    for r, model in enumerate(models):
        rows = (index == r).nonzero().squeeze(1)
        own = model.check(poses[rows, :len(model.link_names)], None, obstacles.select(rows), exact=True)
        for name in CONTACT_CATEGORIES:
            assert torch.equal(getattr(report, name)[rows], getattr(own, name)), (r, name)


def test_env_step_verdicts_use_the_two_level_check_when_asked(packs):
    from tscli.env.config import EnvConfig
    from tscli.env.reach_env import ReachEnv

    pack = packs[0]
    cfg = EnvConfig(num_envs=64, robots=[pack.id])
    cfg.targets.pool_size = 64
    env = ReachEnv(cfg, [pack])
    g = torch.Generator().manual_seed(1)
    lo, hi = env.robots[0].kinematics.lower, env.robots[0].kinematics.upper
    q = lo + (hi - lo) * torch.rand(64, pack.dof, generator=g)
    zero = torch.zeros(64)
    _, fast, _, _ = env._check(q, zero, zero)
    env.cfg.exact_collision = True
    poses, exact, _, _ = env._check(q, zero, zero)
    truth = fcl_flags(FclReference(pack, env.robots[0].collision), poses, env.obstacles)
    assert (fast.self_collision.numpy() & ~truth["self_collision"]).any()
    for name in CONTACT_CATEGORIES:
        assert (getattr(exact, name).numpy() == truth[name]).all(), name


def test_an_exact_pair_leaves_the_capsule_check_and_is_decided_on_the_meshes(packs):
    """The pair whose capsules touch most often made an exact pair: the capsule check no longer
    flags configurations where only its capsules touch, the two-level verdict still equals FCL on
    the meshes (that pair included), alone and in a mixed batch."""
    import dataclasses

    from tscli.importer.analysis import capsule_pair_hits

    pack = packs[0]
    scenes = random_scenes(pack, 300, obstacles=6, seed=21, min_count=3)
    model = CollisionModel.from_pack(pack, scenes.link_names)
    poses, q = scenes.link_poses.float(), scenes.q.float()
    pairs, hits = capsule_pair_hits(model, poses)
    column = int(hits.sum(axis=0).argmax())
    pair = pairs[column]
    exact_pack = dataclasses.replace(pack, exact_pairs=frozenset({pair}))
    exact_model = CollisionModel.from_pack(exact_pack, scenes.link_names)
    assert exact_model.exact_link_pairs == (pair,) and exact_model.exact_pairs.shape[0] > 0
    assert exact_model.self_pairs.shape[0] + exact_model.exact_pairs.shape[0] == model.self_pairs.shape[0]
    fast = model.check(poses, q, scenes.obstacles).self_collision.numpy()
    skipped = exact_model.check(poses, q, scenes.obstacles).self_collision.numpy()
    only_pair = hits[:, column] & (hits.sum(axis=1) == 1)
    assert only_pair.any(), "no configuration where the pair's capsules alone touch: the test exercises nothing"
    assert fast[only_pair].all() and not skipped[only_pair].any()
    assert not (skipped & ~fast).any()
    truth = fcl_flags(FclReference(exact_pack, exact_model), poses, scenes.obstacles)
    exact = flags(exact_model.check(poses, q, scenes.obstacles, exact=True))
    for name in CONTACT_CATEGORIES:
        assert (exact[name] == truth[name]).all(), name
    index = torch.arange(300) % 2
    other = CollisionModel.from_pack(packs[1], random_scenes(packs[1], 1, seed=0).link_names)
    width = max(len(exact_model.link_names), len(other.link_names))
    padded = torch.eye(4).expand(300, width, 4, 4).clone()
    padded[:, :len(exact_model.link_names)] = poses
    report = MultiRobotCollision([exact_model, other], index).check(padded, None, scenes.obstacles, exact=True)
    rows = (index == 0).nonzero().squeeze(1)
    assert (report.self_collision[rows].numpy() == truth["self_collision"][rows.numpy()]).all()


def test_capsules_enclose_the_meshes(packs):
    builtin = [load_pack(Path(robot_packs.__file__).parent / rid) for rid in robot_packs.BUILTIN_IDS]
    for pack in list(packs) + builtin:
        gap = enclosure_gap(pack)
        assert max(gap.values()) <= -0.5 * DEFAULT_MARGIN, (pack.id, gap)


def test_bloat_of_a_capsule_around_a_cylinder_is_its_cap_height(tmp_path):
    """A cylinder of radius R from z = 0 to L: its fitted capsule has the segment 0..L, radius
    R + margin; the farthest capsule points are the poles, R + margin beyond the flat ends."""
    radius, length = 0.05, 0.2
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=64)
    mesh.apply_translation([0, 0, length / 2])
    path = tmp_path / "cyl.stl"
    mesh.export(path)
    cap = fit_capsule(np.asarray(mesh.vertices))
    assert capsule_bloat(path, (cap,)) == pytest.approx(radius + DEFAULT_MARGIN, abs=5e-4)


def test_degenerate_faces_are_left_out_of_the_fcl_mesh(tmp_path):
    """A zero-area face of a simplified MBM UR5 gripper mesh, posed as in a random scene, made FCL
    report a sphere 57 mm away as touching (the capsules, right, did not): the mesh body drops it."""
    import fcl

    from tscli.collision.fcl_reference import degenerate_faces, mesh_body, primitive_body, touches
    from tscli.collision.obstacles import SPHERE

    sliver = np.array([[0.1520158350467682, 0.04629876837134361, 0.00059343298198655],
                       [0.1333918571472168, 0.0273671243339777, 0.00057849020231515],
                       [0.1333918571472168, 0.0273671243339777, 0.00057849020231515]])
    link = np.eye(4)
    link[:3] = [[0.5630231231637361, -0.395403980777911, 0.7257138931892745, 0.1313176245966538],
                [-0.8251377544568919, -0.31824683275522236, 0.4667618660635288, 0.00668538062902839],
                [0.04639664807710294, -0.8616116558091883, -0.505443078517214, 0.15894170044515415]]
    ball = np.eye(4)
    ball[:3, :3] = [[0.288784384727478, -0.9561818838119507, 0.04816443473100662],
                    [0.12090248614549637, -0.01348274946212769, -0.9925728440284729],
                    [0.9497295022010803, 0.29246270656585693, 0.11171115934848785]]
    ball[:3, 3] = [0.062395129352808, -0.20962055027484894, 0.21521995961666107]
    radius = 0.1011584997177124
    box = trimesh.creation.box([0.02, 0.02, 0.02])
    box.apply_translation([0.14, 0.03, 0.0])
    vertices = np.concatenate([box.vertices, sliver])
    faces = np.concatenate([box.faces, [[8, 9, 10]]])
    assert degenerate_faces(vertices, faces).tolist() == [False] * 12 + [True]
    path = tmp_path / "sliver.obj"
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    body, sphere = mesh_body(path), primitive_body(SPHERE, np.array([radius]))
    body.set_pose(link)
    sphere.set_pose(ball)
    assert len(body.params) == 12
    assert not touches(body, sphere, fcl.CollisionRequest())
    # the distance of the sphere's centre from the mesh is well above its radius
    local = link[:3, :3].T @ (ball[:3, 3] - link[:3, 3])
    _, distance, _ = trimesh.proximity.closest_point_naive(trimesh.Trimesh(vertices, faces, process=False), local[None])
    assert distance[0] > radius + 0.04
