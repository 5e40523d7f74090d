"""The PyBullet world: FK against reference poses, slot layout, contact categories, dynamic mode."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pybullet
import pytest
import torch
import trimesh

from tscli.collision.obstacles import BOX, CYLINDER, SPHERE
from tscli.kinematics.kinematics import Kinematics
from tscli.robots.registry import get_pack
from tscli.pybullet.errors import SimError
from tscli.kinematics.rotations_np import quat_to_matrix
from tscli.pybullet.world import PyBulletWorld

ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")
DATA = Path(__file__).parent / "data" / "fk_reference.json"


@pytest.fixture(scope="module")
def packs():
    return {r: get_pack(r) for r in ROBOTS}


@pytest.fixture(scope="module")
def world(packs):
    w = PyBulletWorld([packs[r] for r in ROBOTS])
    yield w
    w.close()


def _pose(position, quat):
    out = np.eye(4)
    out[:3, :3] = quat_to_matrix(quat)
    out[:3, 3] = position
    return out


@pytest.mark.parametrize("slot,robot", list(enumerate(ROBOTS)))
def test_fk_matches_reference_poses(world, slot, robot):
    ref = json.loads(DATA.read_text())[robot]
    assert len(ref["configs"]) >= 5
    for cfg in ref["configs"]:
        world.set_configuration(slot, cfg["joints_rad"])
        for link in ("flange", "tool0"):
            want = _pose(cfg[link]["position_m"], cfg[link]["quat_xyzw"])
            got = world.link_pose(slot, link)
            assert np.abs(got[:3, 3] - want[:3, 3]).max() < 1e-4, (robot, cfg["index"], link)
            assert np.abs(got[:3, :3] - want[:3, :3]).max() < 1e-4, (robot, cfg["index"], link)


@pytest.mark.parametrize("slot,robot", list(enumerate(ROBOTS)))
def test_fk_matches_pack_kinematics(world, packs, slot, robot):
    kin = Kinematics.from_pack(packs[robot], dtype=torch.float64)
    q = kin.random_q(50, torch.Generator().manual_seed(slot))
    want = kin.fk(q).numpy()
    for i in range(len(q)):
        world.set_configuration(slot, q[i].numpy())
        got = world.tool_pose(slot)
        assert np.abs(got - want[i]).max() < 1e-4
    assert np.allclose(world.configuration(slot), q[-1].numpy(), atol=1e-9)


def test_slots_are_apart_and_share_base_frames(packs):
    pack = packs["gofa5"]
    with PyBulletWorld([pack, pack]) as w:
        assert w.spacing_m > 2 * pack.datasheet.reach_m
        q = np.array(pack.home) + 0.2
        w.set_configurations([0, 1], [q, q])
        assert np.allclose(w.tool_pose(0), w.tool_pose(1), atol=1e-9)
        tip = w.tool_pose(0)[:3, 3] + w.tool_pose(0)[:3, 2] * 0.04
        pose = np.eye(4)
        pose[:3, 3] = tip
        w.set_obstacles(0, [SPHERE], [pose], [[0.03, 0, 0]])
        assert w.contacts(0)["tool_collision"]
        assert not any(w.contacts(1).values())


def test_obstacle_contacts_move_resize_and_hide(packs):
    pack = packs["lrmate200id4s"]
    with PyBulletWorld([pack]) as w:
        w.set_configuration(0, pack.home)
        assert not w.contacts(0)["obstacle_collision"]
        centre = w.link_pose(0, "link_2")[:3, 3]
        pose = np.eye(4)
        pose[:3, 3] = centre + np.array([0.0, 0.0, 0.1])
        for kind, size in ((BOX, (0.05, 0.05, 0.05)), (SPHERE, (0.05, 0, 0)), (CYLINDER, (0.05, 0.05, 0))):
            w.set_obstacles(0, [kind], [pose], [size])
            hits = w.contact_list(0)
            assert any(c.kind == "obstacle_collision" and c.a == "link_2" for c in hits), kind
        far = pose.copy()
        far[0, 3] += 1.0
        w.set_obstacles(0, [BOX], [far], [(0.05, 0.05, 0.05)])
        assert not w.contacts(0)["obstacle_collision"]
        w.set_obstacles(0, [BOX], [far], [(1.1, 0.05, 0.05)])  # same pose, grown until it reaches the arm
        assert w.contacts(0)["obstacle_collision"]
        w.set_obstacles(0, [BOX], [far], [(1.1, 0.05, 0.05)], valid=[False])
        assert not w.contacts(0)["obstacle_collision"]


def test_floor_verdict_matches_mesh_vertices(packs):
    """floor_violation of the links ⇔ a moving link's mesh vertex lies below the floor (z = 0)."""
    pack = packs["crx10ia"]
    kin = Kinematics.from_pack(pack, dtype=torch.float64)
    q = kin.random_q(300, torch.Generator().manual_seed(3))
    verts = {link.link: np.asarray(trimesh.load(link.mesh).vertices) for link in pack.links}
    with PyBulletWorld([pack]) as w:
        moving = [w.robot(0).link_names[i] for i in w.slots[0].floor_links]
        assert "base_link" not in moving
        below = 0
        for qi in q.numpy():
            w.set_configuration(0, qi)
            lowest = min(float((w.link_pose(0, n)[:3, :3] @ verts[n].T)[2].min() + w.link_pose(0, n)[2, 3]) for n in moving)
            links_hit = any(c.a != "<tool>" for c in w.contact_list(0) if c.kind == "floor_violation")
            if abs(lowest) > 1e-4:
                assert links_hit == (lowest < 0.0), lowest
            below += lowest < 0.0
        assert below > 20


def test_self_collision_uses_checked_pairs_only(packs):
    pack = packs["gofa5"]
    kin = Kinematics.from_pack(pack, dtype=torch.float64)
    q = kin.random_q(300, torch.Generator().manual_seed(4))
    checked = {tuple(sorted(pr)) for pr in pack.checked_pairs()}
    found = 0
    with PyBulletWorld([pack]) as w:
        for qi in q.numpy():
            w.set_configuration(0, qi)
            for c in w.contact_list(0):
                if c.kind == "self_collision":
                    assert tuple(sorted((c.a, c.b))) in checked
                    assert c.distance <= 0.0
                    found += 1
    assert found > 10


def test_dynamic_mode_respects_velocity_limits_and_converges(packs):
    pack = packs["gofa5"]
    dt, substeps = 1.0 / 240.0, 4
    with PyBulletWorld([pack, pack], time_step_s=dt) as w:
        start = np.array(pack.home)
        w.set_configurations([0, 1], [start, start])
        target = start + np.array([0.5, -0.3, 0.4, 0.6, -0.5, 0.8])
        q_prev = start
        vmax = np.array(pack.velocity)
        for _ in range(120):
            q = w.step_position_control([0], [target], substeps=substeps)[0]
            assert (np.abs(q - q_prev) <= vmax * substeps * dt * 1.05 + 1e-4).all()
            q_prev = q
        assert np.abs(q - target).max() < 2e-3
        # The tool capsule body follows the moved arm (synced lazily, as contact queries do);
        # the other slot, never driven, holds still.
        w.sync(0)
        tool = w.slots[0].tools[0]
        pos, _ = pybullet.getBasePositionAndOrientation(tool.body, physicsClientId=w.client)
        want = w.robot(0).link_pose_world(pack.tool_link) @ tool.offset
        assert np.allclose(pos, want[:3, 3], atol=1e-6)
        assert np.abs(w.configuration(1) - start).max() < 2e-3


def test_errors_name_the_problem(packs):
    with PyBulletWorld([packs["gofa5"]]) as w:
        with pytest.raises(SimError, match="slot 3"):
            w.set_configuration(3, packs["gofa5"].home)
        with pytest.raises(SimError, match="visuals=True"):
            w.set_target(0, np.eye(4))
        with pytest.raises(SimError, match="kind 7"):
            w.set_obstacles(0, [7], [np.eye(4)], [[0.1, 0.1, 0.1]])
        with pytest.raises(SimError, match="sizes must be > 0"):
            w.set_obstacles(0, [BOX], [np.eye(4)], [[0.1, 0.0, 0.1]])
        with pytest.raises(SimError, match="expected 6 joint values"):
            w.set_configuration(0, [0.0, 0.0])
    with pytest.raises(SimError, match="touch"):
        PyBulletWorld([packs["gofa5"]] * 2, spacing_m=1.0)
