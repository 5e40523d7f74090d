"""The naive baseline of `taskspace bench env`: a per-env Python loop over PyBullet.

What one baseline step does, for every env in turn (one PyBulletWorld holding all envs):
1. read the tool link pose (`getLinkState`, forward kinematics on);
2. draw a random action in [-1, 1]^6 and form the commanded pose: translation × max_translation_m
   along the world axes, rotation × max_rotation_deg about the world axes (no policy network:
   the baseline gets that for free, so the reported speed-up is a lower bound);
3. `calculateInverseKinematics` toward the commanded pose, with the pack's limits as
   lowerLimits / upperLimits / jointRanges and the home pose as restPoses (null-space IK);
4. `setJointMotorControlArray(POSITION_CONTROL)` to the IK solution;
then one `stepSimulation` for the whole world, then per env `getContactPoints(robot)` (the
contacts the step produced: robot vs obstacles and floor; PyBullet does not test self collision
by default). Envs are spread round-robin over `packs`; each env has `obstacles_per_env` random
boxes. Steps/s counts env-steps (envs × steps) over the timed loop, after `warmup` steps.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from tscli.collision.obstacles import BOX
from tscli.robots.pack import RobotPack
from tscli.pybullet import bullet as p
from tscli.pybullet.errors import SimError
from tscli.pybullet.world import PyBulletWorld, pack_reach


@dataclass
class NaiveBaselineResult:
    """Speed of the naive loop.

    Attributes:
        envs: number of envs.
        steps: timed steps (each steps every env once).
        steps_per_s: env-steps per second.
        stage_ms: stage → ms per batched step ("ik", "motors", "step", "contacts", "pose").
    """

    envs: int
    steps: int
    steps_per_s: float
    stage_ms: dict[str, float] = field(default_factory=dict)


def run_naive_baseline(
    packs: Sequence[RobotPack],
    num_envs: int,
    steps: int,
    seed: int = 0,
    max_translation_m: float = 0.02,
    max_rotation_deg: float = 5.0,
    obstacles_per_env: int = 3,
    ik_iterations: int = 20,
    substeps: int = 1,
    warmup: int = 2,
) -> NaiveBaselineResult:
    """Time the naive per-env loop (see the module docstring) on `num_envs` envs for `steps` steps."""
    if num_envs < 1 or steps < 1:
        raise SimError(f"naive baseline needs num_envs >= 1 and steps >= 1, got {num_envs}, {steps}")
    if not packs:
        raise SimError("naive baseline needs at least one robot pack")
    rng = np.random.default_rng(seed)
    env_packs = [packs[i % len(packs)] for i in range(num_envs)]
    world = PyBulletWorld(env_packs, contact_queries=False)
    try:
        setup = [_env_setup(world, i, rng, obstacles_per_env) for i in range(num_envs)]
        stage = {"pose": 0.0, "ik": 0.0, "motors": 0.0, "step": 0.0, "contacts": 0.0}
        c = world.client
        max_rot = math.radians(max_rotation_deg)
        t_start = 0.0
        for k in range(warmup + steps):
            if k == warmup:
                stage = {key: 0.0 for key in stage}
                t_start = time.perf_counter()
            for body, tool, movable, lo, hi, ranges, rest in setup:
                t0 = time.perf_counter()
                state = p.getLinkState(body, tool, computeForwardKinematics=True, physicsClientId=c)
                action = rng.uniform(-1.0, 1.0, 6)
                pos = np.asarray(state[4]) + action[:3] * max_translation_m
                turn = p.getQuaternionFromEuler((action[3:] * max_rot).tolist())
                _, orn = p.multiplyTransforms((0, 0, 0), turn, (0, 0, 0), state[5])
                t1 = time.perf_counter()
                q = p.calculateInverseKinematics(
                    body, tool, pos.tolist(), orn, lowerLimits=lo, upperLimits=hi, jointRanges=ranges,
                    restPoses=rest, maxNumIterations=ik_iterations, physicsClientId=c)
                t2 = time.perf_counter()
                p.setJointMotorControlArray(body, movable, p.POSITION_CONTROL, targetPositions=list(q),
                                            physicsClientId=c)
                t3 = time.perf_counter()
                stage["pose"] += t1 - t0
                stage["ik"] += t2 - t1
                stage["motors"] += t3 - t2
            t0 = time.perf_counter()
            for _ in range(substeps):
                p.stepSimulation(physicsClientId=c)
            t1 = time.perf_counter()
            for body, *_ in setup:
                p.getContactPoints(bodyA=body, physicsClientId=c)
            t2 = time.perf_counter()
            stage["step"] += t1 - t0
            stage["contacts"] += t2 - t1
        elapsed = time.perf_counter() - t_start
    finally:
        world.close()
    return NaiveBaselineResult(
        envs=num_envs,
        steps=steps,
        steps_per_s=num_envs * steps / elapsed,
        stage_ms={key: 1e3 * v / steps for key, v in stage.items()},
    )


def naive_steps_per_s(packs: Sequence[RobotPack], num_envs: int, steps: int, **kwargs) -> float:
    """Env-steps per second of the naive per-env loop (`run_naive_baseline`)."""
    return run_naive_baseline(packs, num_envs, steps, **kwargs).steps_per_s


def _env_setup(world: PyBulletWorld, env: int, rng: np.random.Generator, count: int):
    """Home pose, random box obstacles, and the IK limit lists of one env."""
    robot = world.robot(env)
    pack = robot.pack
    reach = pack_reach(pack)
    world.set_configuration(env, pack.home)
    poses = np.tile(np.eye(4), (count, 1, 1))
    poses[:, :2, 3] = rng.uniform(-0.9 * reach, 0.9 * reach, (count, 2))
    poses[:, 2, 3] = rng.uniform(0.1 * reach, 1.2 * reach, count)
    sizes = rng.uniform(0.04 * reach, 0.1 * reach, (count, 3))
    world.set_obstacles(env, np.full(count, BOX), poses, sizes)
    # calculateInverseKinematics takes and returns every movable joint in PyBullet index order.
    order = [robot.joint_indices.index(j) if j in robot.joint_indices else None for j in robot.movable_joints]
    if None in order:
        raise SimError(f"{pack.id}: the URDF has movable joints outside joints.names; the naive IK cannot drive them")
    lo = [pack.lower[i] for i in order]
    hi = [pack.upper[i] for i in order]
    ranges = [u - l for l, u in zip(lo, hi)]
    rest = [pack.home[i] for i in order]
    tool = robot.link_index[pack.tool_link]
    return robot.body, tool, robot.movable_joints, lo, hi, ranges, rest
