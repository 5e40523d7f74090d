"""The "matched work" baseline of `taskspace bench env`: our env step's job, as a naive per-env PyBullet loop.

`tscli.bench.naive_baseline` is a minimal loop (random action, IK, motors, one physics step, one
contact query per env): far less than `ReachEnv.step` does. This loop does, per env and in the
same naive one-env-at-a-time Python style, the work of our env step in its default kinematic
mode, with PyBullet for the geometry and numpy for the rest:

1. observation (numpy, the terms and widths of `tscli.env.observations`): tool-to-target
   position error (reach-scaled and tanh-fine), the orientation error R_target·R_toolᵀ as its
   6-D part and its log (fine and in action units), tool position in the workspace box, tool
   orientation (6-D), distances to the box faces, per obstacle (nearest first) the closest
   distance and its direction from `getClosestPoints(robot, obstacle, distance=0.05)` plus the
   centre relative to the tool, the size and a present flag (11 values, as ours), the last
   step's clearances, previous action, IK tracking error, last events, action scale, reach and
   time left. The tool pose read after last step's move serves here (one `getLinkState` per
   env and step, like the minimal loop);
2. policy: the bench's MLP (`tscli.bench.policy.bench_policy`, 256×256 ELU, tanh) on that single
   (1, D) vector under `torch.inference_mode`, one call per env, plus N(0, 0.3²) noise as the
   bench adds to ours. D is the width of our env's default observation with K obstacle slots
   (`default_observation_width`, from the env's own terms); should the policy's input width
   differ, the vector is zero-padded or cut to fit;
3. `calculateInverseKinematics` toward the commanded pose, exactly as the minimal loop;
4. `resetJointState` per joint to the IK solution (kinematic mode: the robot takes the IK
   solution, so no `stepSimulation` and no motors are needed);
then one `performCollisionDetection` for the whole world, and per env: `getLinkState` of the
tool (the new tool pose; the tool capsule, a PyBullet capsule body, is moved onto it), robot vs
each obstacle and vs the floor (moving links only) via `getContactPoints` (penetration: distance
< 0), the fixed base link vs each obstacle via `getClosestPoints` (PyBullet's contact pass skips
static–static pairs), self collision via `getClosestPoints(body, body, 0, linkIndexA=i,
linkIndexB=j)` over `pack.checked_pairs()` (PyBullet's own contact pass skips self collision),
the tool capsule vs obstacles, floor and its checked robot links via `getClosestPoints`; then
in numpy the workspace box and joint-limit checks, the IK-failure check (reached vs commanded
pose, 5 mm / 2°), rejection of an infeasible move (joints reset back, as ours does), and the
reward (position and orientation progress, event penalties, success bonus, fine shaping, step
cost; the default reward terms). Envs, obstacles (random boxes), IK settings and action scale
are those of the minimal loop (`_env_setup`); targets are tool poses at random joints within
±0.8 rad of home.

Not done (ours does them): episode resets (ours draws them from pre-sampled pools) and the
per-robot metrics; so this is still a lower bound of the work, closer than the minimal loop.
Robot links use PyBullet's URDF convex hulls (1 mm margin on child links), not the margin-0
ghosts of `tscli.pybullet.robot_body`. Steps/s counts env-steps (envs × steps) over the timed loop,
after `warmup` steps; `stage_ms` gives ms per batched step of each stage.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import torch

from tscli.env.config import EnvConfig, PhaseConfig, WorkspaceConfig
from tscli.env.observations import NearestObstacleCount
from tscli.env.reach_env import ReachEnv
from tscli.env.terms import default_rewards
from tscli.robots.pack import RobotPack
from tscli.pybullet import bullet as p
from tscli.pybullet.errors import SimError
from tscli.bench.naive_baseline import NaiveBaselineResult, _env_setup
from tscli.bench.policy import bench_policy
from tscli.pybullet.shapes import CAPSULE
from tscli.pybullet.transforms import matrix_to_pose, segment_frame
from tscli.pybullet.world import PyBulletWorld

STAGES = ("observation", "policy", "ik", "joints", "collision_detection", "pose", "contacts", "checks", "reward")
CLEARANCE_QUERY_M = 0.05
"""`getClosestPoints` distance of the observation's obstacle query (m)."""


@dataclass
class _Env:
    """One env's bodies, limits and state (base-frame positions)."""

    body: int
    tool: int
    movable: list[int]
    lo: list[float]
    hi: list[float]
    ranges: list[float]
    rest: list[float]
    base: np.ndarray
    reach: float
    obstacles: list[int]
    sizes: np.ndarray
    self_pairs: list[tuple[int, int]]
    floor_links: set[int]
    tool_body: int
    tool_offset: np.ndarray
    tool_links: list[int]
    target: np.ndarray
    ws_lo: np.ndarray
    ws_hi: np.ndarray
    q: list[float]
    q_new: list[float] = field(default_factory=list)
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    orn: tuple = (0.0, 0.0, 0.0, 1.0)
    commanded: np.ndarray = field(default_factory=lambda: np.eye(4))
    action: np.ndarray = field(default_factory=lambda: np.zeros(6))
    events: np.ndarray = field(default_factory=lambda: np.zeros(6))
    clearances: np.ndarray = field(default_factory=lambda: np.ones(3))
    distance: float = 0.0
    angle: float = 0.0
    episode_return: float = 0.0
    t: int = 0


@dataclass
class MatchedBaselineResult(NaiveBaselineResult):
    """Speed of the matched loop; `self_collisions`: per env, steps (warm-up included) with a self collision."""

    self_collisions: list[int] = field(default_factory=list)


def run_matched_baseline(
    packs: Sequence[RobotPack],
    num_envs: int,
    steps: int,
    policy: torch.nn.Module | None = None,
    seed: int = 0,
    max_translation_m: float = 0.02,
    max_rotation_deg: float = 5.0,
    obstacles_per_env: int = 3,
    ik_iterations: int = 20,
    warmup: int = 2,
    episode_length: int = 150,
    folded: dict[int, Sequence[float]] | None = None,
) -> MatchedBaselineResult:
    """Time the matched-work loop (module docstring) on `num_envs` envs for `steps` steps.

    policy: the MLP to run per env (default: `bench_policy` of this loop's observation width).
    folded: env → joints to place it at before the first step (for tests: a self-colliding pose).
    """
    if num_envs < 1 or steps < 1:
        raise SimError(f"matched baseline needs num_envs >= 1 and steps >= 1, got {num_envs}, {steps}")
    if not packs:
        raise SimError("matched baseline needs at least one robot pack")
    width = default_observation_width(packs[0], obstacles_per_env)
    if policy is None:
        policy = bench_policy(width)
    d_in = next(m.in_features for m in policy.modules() if isinstance(m, torch.nn.Linear))
    rng = np.random.default_rng(seed)
    world = PyBulletWorld([packs[i % len(packs)] for i in range(num_envs)], contact_queries=False)
    rw, max_rot, c = default_rewards(), math.radians(max_rotation_deg), world.client
    self_hits = [0] * num_envs
    try:
        envs = [_setup(world, i, rng, obstacles_per_env) for i in range(num_envs)]
        for i, q in (folded or {}).items():  # pack joint order → PyBullet's movable-joint order
            e, joints = envs[i], world.robot(i).joint_indices
            e.q = [float(q[joints.index(j)]) for j in e.movable]
            _set_joints(c, e, e.q)
            _read_tool(c, e)
        stage = dict.fromkeys(STAGES, 0.0)
        t_start = 0.0
        with torch.inference_mode():
            for k in range(warmup + steps):
                if k == warmup:
                    stage = dict.fromkeys(STAGES, 0.0)
                    t_start = time.perf_counter()
                for e in envs:
                    t0 = time.perf_counter()
                    obs = _observe(c, e, max_translation_m, max_rot, episode_length, d_in)
                    t1 = time.perf_counter()
                    out = policy(torch.from_numpy(obs)[None])[0].numpy()
                    action = np.clip(out + 0.3 * rng.standard_normal(6), -1.0, 1.0)
                    t2 = time.perf_counter()
                    pos = e.base + e.pos + action[:3] * max_translation_m
                    turn = p.getQuaternionFromEuler((action[3:] * max_rot).tolist())
                    _, orn = p.multiplyTransforms((0, 0, 0), turn, (0, 0, 0), e.orn)
                    q = p.calculateInverseKinematics(
                        e.body, e.tool, pos.tolist(), orn, lowerLimits=e.lo, upperLimits=e.hi, jointRanges=e.ranges,
                        restPoses=e.rest, maxNumIterations=ik_iterations, physicsClientId=c)
                    t3 = time.perf_counter()
                    _set_joints(c, e, q)
                    e.q_new = list(q)
                    e.commanded = _pose(pos - e.base, np.reshape(p.getMatrixFromQuaternion(orn), (3, 3)))
                    e.action = action
                    t4 = time.perf_counter()
                    stage["observation"] += t1 - t0
                    stage["policy"] += t2 - t1
                    stage["ik"] += t3 - t2
                    stage["joints"] += t4 - t3
                t0 = time.perf_counter()
                p.performCollisionDetection(physicsClientId=c)
                stage["collision_detection"] += time.perf_counter() - t0
                for i, e in enumerate(envs):
                    t0 = time.perf_counter()
                    _read_tool(c, e)
                    t1 = time.perf_counter()
                    hits = _contacts(c, world.floor, e)
                    t2 = time.perf_counter()
                    events = _checks(e, e.q_new, hits)
                    if events[:5].any():  # reject the infeasible move, as ours does in kinematic mode
                        _set_joints(c, e, e.q)
                        _read_tool(c, e)
                    else:
                        e.q = e.q_new
                    t3 = time.perf_counter()
                    e.episode_return += _reward(e, events, rw)
                    e.events = events
                    e.t = (e.t + 1) % episode_length
                    self_hits[i] += int(events[0])
                    t4 = time.perf_counter()
                    stage["pose"] += t1 - t0
                    stage["contacts"] += t2 - t1
                    stage["checks"] += t3 - t2
                    stage["reward"] += t4 - t3
        elapsed = time.perf_counter() - t_start
    finally:
        world.close()
    return MatchedBaselineResult(envs=num_envs, steps=steps, steps_per_s=num_envs * steps / elapsed,
                                 stage_ms={key: 1e3 * v / steps for key, v in stage.items()}, self_collisions=self_hits)


def _setup(world: PyBulletWorld, i: int, rng: np.random.Generator, count: int) -> _Env:
    """The minimal loop's env (home pose, random boxes, IK limits) plus target, tool capsule and check lists."""
    body, tool, movable, lo, hi, ranges, rest = _env_setup(world, i, rng, count)
    c, robot, slot = world.client, world.robot(i), world.slots[i]
    pack, reach = robot.pack, world.reach(i)
    ws = WorkspaceConfig()
    e = _Env(body=body, tool=tool, movable=movable, lo=lo, hi=hi, ranges=ranges, rest=rest,
             base=np.asarray(robot.base_position), reach=reach,
             obstacles=[ob.body for ob in slot.obstacles if ob.active],
             sizes=np.array([ob.size for ob in slot.obstacles if ob.active]).reshape(-1, 3),
             self_pairs=[(robot.link_index[a], robot.link_index[b]) for a, b in pack.checked_pairs()],
             floor_links={robot.link_index[n] for n in pack.link_names if robot.movable_depth[n] > 0},
             tool_body=-1, tool_offset=np.eye(4),
             tool_links=[robot.link_index[n] for n in pack.link_names if n not in world._tool_skip_links(pack)],
             target=np.eye(4), ws_lo=np.array([-ws.half_extent_xy * reach, -ws.half_extent_xy * reach, ws.z_min_m]),
             ws_hi=np.array([ws.half_extent_xy * reach, ws.half_extent_xy * reach, ws.z_max * reach]), q=list(rest))
    cap = world.tool.capsules[0]
    e.tool_offset, length = segment_frame(cap.p0, cap.p1)
    e.tool_body = world.shapes.body(world.shapes.collision(CAPSULE, (cap.radius, length, 0.0)), -1, np.eye(4))
    p.setCollisionFilterGroupMask(e.tool_body, -1, 0, 0, physicsClientId=c)
    # target: the tool pose at a random configuration within ±45° of home, as ours draws them
    q_target = np.clip(np.asarray(rest) + rng.uniform(-0.8, 0.8, len(rest)), lo, hi)
    _set_joints(c, e, q_target.tolist())
    _read_tool(c, e)
    e.target = _pose(e.pos, e.R)
    _set_joints(c, e, rest)
    _read_tool(c, e)
    e.commanded = _pose(e.pos, e.R)
    e.distance = float(np.linalg.norm(e.target[:3, 3] - e.pos))
    e.angle = float(np.linalg.norm(_log(e.target[:3, :3] @ e.R.T)))
    return e


def _set_joints(c: int, e: _Env, q) -> None:
    for j, v in zip(e.movable, q):
        p.resetJointState(e.body, j, v, physicsClientId=c)


def _read_tool(c: int, e: _Env) -> None:
    """getLinkState of the tool link → e.pos (base frame), e.R; moves the tool capsule there."""
    state = p.getLinkState(e.body, e.tool, computeForwardKinematics=True, physicsClientId=c)
    e.pos, e.orn = np.asarray(state[4]) - e.base, state[5]
    e.R = np.reshape(p.getMatrixFromQuaternion(state[5]), (3, 3))
    pos, orn = matrix_to_pose(_pose(np.asarray(state[4]), e.R) @ e.tool_offset)
    p.resetBasePositionAndOrientation(e.tool_body, pos, orn, physicsClientId=c)


def default_observation_width(pack: RobotPack, obstacles: int) -> int:
    """The width of `ReachEnv`'s default observation (its default terms) with `obstacles` obstacle
    slots observed, measured on a one-env env of `pack`."""
    cfg = EnvConfig(num_envs=1, robots=[pack.id], phases=[PhaseConfig("fine", 0.05, 10.0, 10**9)])
    cfg.obstacles.max_count = obstacles
    cfg.targets.pool_size = 8
    if obstacles:
        cfg.observations["nearest_obstacles"] = NearestObstacleCount(obstacles)
    else:
        cfg.observations.pop("nearest_obstacles", None)
    return int(ReachEnv(cfg, [pack]).get_observations()["policy"].shape[1])


def _observe(c: int, e: _Env, max_t: float, max_rot: float, episode_length: int, width: int) -> np.ndarray:
    dp = e.target[:3, 3] - e.pos
    Re = e.target[:3, :3] @ e.R.T
    w = _log(Re)
    obstacle_feats, centres, clearance = [], [], CLEARANCE_QUERY_M
    for ob, size in zip(e.obstacles, e.sizes):
        pts = p.getClosestPoints(e.body, ob, CLEARANCE_QUERY_M, physicsClientId=c)
        best = min(pts, key=lambda pt: pt[8]) if pts else None
        d = best[8] if best else CLEARANCE_QUERY_M
        direction = np.asarray(best[7]) if best else np.zeros(3)
        centre = np.asarray(p.getBasePositionAndOrientation(ob, physicsClientId=c)[0]) - e.base - e.pos
        centres.append(np.linalg.norm(centre))
        obstacle_feats.append(np.concatenate([centre / e.reach, size / e.reach, direction,
                                              [1.0, np.clip(d / e.reach, -1, 1)]]))
        clearance = min(clearance, d)
    order = np.argsort(centres)
    e.clearances[0] = clearance  # (ours also carries the tool and self clearances; here 1.0)
    ec = _log(e.commanded[:3, :3] @ e.R.T)
    parts = [
        dp / e.reach, np.tanh(dp / 0.02), np.clip(np.concatenate([dp / max_t, w / max_rot]), -1, 1),
        Re[:, 0], Re[:, 1], np.tanh(w / math.radians(5.0)),
        (e.pos - (e.ws_lo + e.ws_hi) / 2) / ((e.ws_hi - e.ws_lo) / 2), e.R[:, 0], e.R[:, 1],
        np.clip(np.concatenate([e.pos - e.ws_lo, e.ws_hi - e.pos]) / e.reach, 0, 1),
        *(obstacle_feats[j] for j in order), np.clip(e.clearances / e.reach, -1, 1), e.action,
        np.clip(np.concatenate([e.commanded[:3, 3] - e.pos, ec]) / np.repeat([max_t, max_rot], 3), -1, 1),
        e.events, [max_t / e.reach, max_rot / math.pi, e.reach, 1.0 - e.t / episode_length],
    ]
    obs = np.zeros(width, dtype=np.float32)
    flat = np.concatenate(parts)[:width]
    obs[: len(flat)] = flat
    return obs


def _contacts(c: int, floor: int, e: _Env) -> dict[str, bool]:
    """Penetrations after `performCollisionDetection`: obstacle, floor, self and tool."""
    hit = {"self": False, "obstacle": False, "tool": False, "floor": False}
    for ob in e.obstacles:
        if any(pt[8] < 0 for pt in p.getContactPoints(e.body, ob, physicsClientId=c)):
            hit["obstacle"] = True
        if p.getClosestPoints(e.body, ob, 0.0, linkIndexA=-1, physicsClientId=c):
            hit["obstacle"] = True
        if p.getClosestPoints(e.tool_body, ob, 0.0, physicsClientId=c):
            hit["tool"] = True
    if any(pt[8] < 0 and pt[3] in e.floor_links for pt in p.getContactPoints(e.body, floor, physicsClientId=c)):
        hit["floor"] = True
    if p.getClosestPoints(e.tool_body, floor, 0.0, physicsClientId=c):
        hit["floor"] = True
    for a, b in e.self_pairs:
        if p.getClosestPoints(e.body, e.body, 0.0, linkIndexA=a, linkIndexB=b, physicsClientId=c):
            hit["self"] = True
    for link in e.tool_links:
        if p.getClosestPoints(e.tool_body, e.body, 0.0, linkIndexB=link, physicsClientId=c):
            hit["tool"] = True
    return hit


def _checks(e: _Env, q: list[float], hit: dict[str, bool]) -> np.ndarray:
    """Events (EVENT_KINDS order) of the move: contacts, workspace box + floor, joint limits, IK failure."""
    outside = bool((e.pos < e.ws_lo).any() or (e.pos > e.ws_hi).any()) or hit["floor"]
    qa = np.asarray(q)
    limits = bool((qa < np.asarray(e.lo) - 1e-6).any() or (qa > np.asarray(e.hi) + 1e-6).any())
    ik_miss = (np.linalg.norm(e.commanded[:3, 3] - e.pos) > 0.005
               or np.linalg.norm(_log(e.commanded[:3, :3] @ e.R.T)) > math.radians(2.0))
    return np.array([hit["self"], hit["obstacle"], hit["tool"], outside, limits, ik_miss], dtype=float)


def _reward(e: _Env, events: np.ndarray, rw: dict) -> float:
    """The default reward terms (`tscli.env.terms.default_rewards`) for one env, in numpy."""
    d_before, a_before = e.distance, e.angle
    e.distance = float(np.linalg.norm(e.target[:3, 3] - e.pos))
    e.angle = float(np.linalg.norm(_log(e.target[:3, :3] @ e.R.T)))
    success = e.distance <= 0.01 and e.angle <= math.radians(5.0)
    w = {name: p.weight for name, p in rw.items()}
    fine = rw["fine_shaping"]
    penalties = np.array([w["self_collision"], w["obstacle_collision"], w["tool_collision"], w["workspace_violation"],
                          w["joint_limit"], w["ik_failure"]])
    return (w["position_progress"] * (d_before - e.distance) / e.reach
            + w["orientation_progress"] * (a_before - e.angle)
            - float(penalties @ events) + w["success_bonus"] * success - w["step_cost"]
            + fine.weight * math.exp(-e.distance / fine.distance_m - e.angle / math.radians(fine.angle_deg)))


def _pose(pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = R, pos
    return out


def _log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix."""
    angle = math.acos(min(1.0, max(-1.0, (np.trace(R) - 1.0) / 2.0)))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = np.linalg.norm(w)
    if s > 1e-9:
        return w * (angle / s)
    if angle < 1.0:
        return 0.5 * w
    axis = np.sqrt(np.clip((np.diag(R) + 1.0) / 2.0, 0.0, None))
    return axis * angle
