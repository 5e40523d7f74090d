"""The torch feasibility verdicts miss no contact that PyBullet finds (built-in robots).

Random configurations inside the joint limits, in scenes of up to three random obstacles (boxes,
spheres, cylinders, random orientation) around the robot, the default tool capsule and the floor
at z = 0. Torch runs in float32, as the env does. The default suite checks 1 000 configurations
per robot; `-m slow` runs 10 000.
"""

from __future__ import annotations

import pytest
import torch

from tscli.collision.model import CollisionModel
from tscli.collision.obstacles import Obstacles
from tscli.kinematics.kinematics import Kinematics
from tscli.robots.registry import get_pack
from tscli.sim.verify import cross_check
from tscli.sim.world import pack_reach

ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")
PER_SCENE = 250


def random_scenes(reach: float, scenes: int, per_scene: int, k: int, gen: torch.Generator) -> Obstacles:
    """(scenes × per_scene, k) obstacles: each scene repeated per_scene times, ~10 % slots unused."""
    d = torch.float64
    kind = torch.randint(0, 3, (scenes, k), generator=gen)
    size = (0.04 + 0.06 * torch.rand(scenes, k, 3, generator=gen, dtype=d)) * reach
    centre = (torch.rand(scenes, k, 3, generator=gen, dtype=d) * 2 - 1) * torch.tensor([0.8, 0.8, 0.6], dtype=d) * reach
    centre[..., 2] += 0.6 * reach
    quat = torch.randn(scenes, k, 4, generator=gen, dtype=d)
    x, y, z, w = (quat / quat.norm(dim=-1, keepdim=True)).unbind(-1)
    rot = torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                       2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                       2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1).reshape(scenes, k, 3, 3)
    pose = torch.eye(4, dtype=d).repeat(scenes, k, 1, 1)
    pose[..., :3, :3] = rot
    pose[..., :3, 3] = centre
    valid = torch.rand(scenes, k, generator=gen) < 0.9
    idx = torch.arange(scenes).repeat_interleave(per_scene)
    return Obstacles(kind[idx], pose[idx], size[idx], valid[idx])


def run(robot: str, count: int, seed: int, model_edit=None):
    pack = get_pack(robot)
    kin = Kinematics.from_pack(pack, dtype=torch.float64)
    gen = torch.Generator().manual_seed(seed)
    q = kin.random_q(count, gen)
    obstacles = random_scenes(pack_reach(pack), max(1, count // PER_SCENE), min(count, PER_SCENE), 3, gen)
    model = None
    if model_edit is not None:
        model = CollisionModel.from_pack(pack, Kinematics.from_pack(pack).link_names)
        model_edit(model)
    return cross_check(pack, q, obstacles, model=model)


def check(result, min_contacts: int) -> None:
    for kind, cat in result.categories.items():
        assert cat.misses == [], f"{result.robot_id} {kind}: torch misses PyBullet contacts at {cat.misses[:10]}"
        assert cat.pybullet >= min_contacts, f"{result.robot_id} {kind}: only {cat.pybullet} PyBullet contacts"
    assert result.max_fk_error_m < 1e-4


@pytest.mark.parametrize("robot", ROBOTS)
def test_torch_misses_no_pybullet_contact(robot):
    check(run(robot, 1000, seed=11), min_contacts=10)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_torch_misses_no_pybullet_contact_10k(robot):
    check(run(robot, 10_000, seed=12), min_contacts=100)


def test_shrunken_capsules_are_caught():
    """The check has teeth: capsules 10 % thinner than the pack's miss PyBullet contacts."""

    def shrink(model):
        model.capsule_radius[: model.num_robot_capsules] *= 0.9

    result = run("gofa5", 500, seed=13, model_edit=shrink)
    assert result.categories["self_collision"].misses
    assert result.categories["obstacle_collision"].misses
