"""The task-space reach environment (the paper's MDP), batched in torch (rsl-rl sees it through
`tscli.train.vec_env.RslRlVecEnv`).

One step, for all envs at once (one heterogeneous batched call for all robots: IK through
`MultiRobotKinematics`, feasibility through `MultiRobotCollision`):

    action (B, 6) → scale by the current phase → commanded tool pose
    → incremental IK from the current joints → feasibility of the whole body
    → (infeasible moves are rejected) → reward terms → termination → reset of finished envs
    → observation (no joint angles).

PyBullet is not in this loop: it is synced on demand (`tscli.pybullet`) for rendering, the dynamic
mode and cross-checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from tscli.collision.multi import MultiRobotCollision
from tscli.collision.obstacles import Obstacles
from tscli.env.actions import ACTION_TERMS, action_scales, commanded_pose, phase_at
from tscli.env.config import EnvConfig
from tscli.env.events import EVENT_KINDS
from tscli.env.metrics import EpisodeMetrics, episode_record
from tscli.env.observations import ObservationManager
from tscli.env.rewards import StepOutcome, compute_reward
from tscli.env.terminations import terminated as terminated_by
from tscli.env.robot_runtime import RobotRuntime
from tscli.pybullet.dynamics import PyBulletDynamics
from tscli.pybullet.cross_check import PyBulletCheck
from tscli.env.timing import StageTimes
from tscli.env.episode_random import EpisodeDraws, episode_keys, mix64
from tscli.env.scenes import EpisodeScene, draw_obstacles
from tscli.env.joint_line import joint_path_blocked
from tscli.env.target_pool import ScenePool, build_pool, draw_episodes
from tscli.errors import TaskspaceError
from tscli.ik.incremental import IncrementalIK, IncrementalIKConfig
from tscli.ik.lm import LMConfig
from tscli.kinematics.multi import MultiRobotKinematics
from tscli.kinematics.rotations import pose_error
from tscli.robots.pack import RobotPack

NUM_ACTIONS = 6

PROGRESS_DISTANCE_M = 0.001
PROGRESS_ANGLE = math.radians(0.5)
"""What counts as progress for `steps_without_progress`: a new best distance or angle by this much."""


@dataclass
class StepPlan:
    """What a step commands, per env.

    Attributes:
        applied: (B, 6) the policy action that takes effect (after the action delay).
        step: (B, 6) the executed step in action units (the action, or base + residual).
        commanded: (B, 4, 4) the commanded tool pose.
        warm_start: (B, n) joints the IK starts from (joint-path base), or None (the current joints).
    """

    applied: torch.Tensor
    step: torch.Tensor
    commanded: torch.Tensor
    warm_start: torch.Tensor | None


@dataclass
class StepMove:
    """A planned step solved and checked, not yet taken.

    Attributes:
        plan: the `StepPlan` (a runtime layer may replace its step and pose).
        joints: (B, n) the IK result (tracked joints in dynamic mode).
        position_error, angle_error: (B,) how far the IK result misses the commanded pose.
        report: the feasibility report of `joints`. tool: (B, 4, 4) tool poses at `joints`.
        events: (B, 6) bool feasibility events (EVENT_KINDS order).
    """

    plan: StepPlan
    joints: torch.Tensor
    position_error: torch.Tensor
    angle_error: torch.Tensor
    report: object
    tool: torch.Tensor
    events: torch.Tensor


@dataclass
class EpisodeNumbers:
    """Global episode indices under `env.episode_seeds`: env e's k-th episode is first[e] + k × stride.

    Attributes:
        first: (B,) long, each env's first episode.
        stride: added at every reset of an env (B by default: envs never share an index).
    """

    first: torch.Tensor
    stride: int


def split_envs(num_envs: int, count: int, weights: list[float]) -> list[int]:
    """Envs per robot: proportional to weights (equal if empty), each at least one."""
    w = torch.tensor(weights or [1.0] * count, dtype=torch.float64)
    if len(w) != count or (w <= 0).any():
        raise TaskspaceError(f"env.robot_weights: need {count} positive weights, got {weights}")
    share = (w / w.sum() * num_envs).floor().long().clamp_min(1)
    share[torch.argmax(w)] += num_envs - int(share.sum())
    if (share < 1).any():
        raise TaskspaceError(f"env.num_envs = {num_envs} is too small for {count} robots")
    return share.tolist()


class ReachEnv:
    """N envs over several robots, one shared task-space policy.

    Attributes:
        cfg: the EnvConfig.
        robots: one RobotRuntime per robot, in slice order.
        pools: pre-sampled scenes per robot.
        robot_index: (B,) index into robots of each env.
        q: (B, n_max) joints, padded with zeros past each robot's dof.
        ik: one incremental IK over all envs (a heterogeneous `MultiRobotKinematics` batch).
        collision: one feasibility check over all envs (`MultiRobotCollision`, same robot_index).
        action: the action term (`tscli.env.actions`, the recipe's [actions]).
        observation: the observation terms (`ObservationManager`, the recipe's [observations]).
        tool, target, commanded: (B, 4, 4) poses in each robot's base frame.
        motion_time: (B,) seconds of synchronous joint motion in the episode so far (each step at
            the speed of its slowest joint's velocity limit); step_time: (B,) that of the last step.
        obstacles: (B, K) obstacle slots.
        total_steps: env steps taken by all envs together (drives the phase schedule).
        metrics: finished-episode statistics per robot.
        episode_id: (B,) long, the global index of each env's current episode (`EpisodeNumbers`;
            used only with `env.episode_seeds`). episode_key: (B,) int64, its key (`episode_keys`).
    """

    def __init__(self, cfg: EnvConfig, packs: list[RobotPack], device: str = "cpu",
                 robots: list[RobotRuntime] | None = None, episodes: EpisodeNumbers | None = None):
        """Args:
            robots: prebuilt robot runtimes, one per pack, over contiguous env slices that cover
                every env (a process cell's floor and tool); None: built from cfg, over the
                slices `split_envs` gives.
            episodes: the global episode index of each env's episodes under `env.episode_seeds`;
                None: env e's k-th episode is e + k × B.
        """
        if len(packs) != len(cfg.robots):
            raise TaskspaceError("ReachEnv: one pack per entry of env.robots is needed")
        self.cfg = cfg
        self.device = device
        self.num_envs = cfg.num_envs
        self.num_actions = NUM_ACTIONS
        self.max_episode_length = cfg.episode_length
        self.generator = torch.Generator().manual_seed(cfg.seed)
        if robots is None:
            counts = split_envs(cfg.num_envs, len(packs), cfg.robot_weights)
            bounds = [(sum(counts[:i]), sum(counts[:i + 1])) for i in range(len(counts))]
            robots = [RobotRuntime.build(pack, slice(a, b), cfg) for pack, (a, b) in zip(packs, bounds)]
        elif [r.envs.start for r in robots] != [0] + [r.envs.stop for r in robots[:-1]] \
                or robots[-1].envs.stop != cfg.num_envs or any(r.count < 1 for r in robots):
            raise TaskspaceError(f"ReachEnv: prebuilt robots must cover the {cfg.num_envs} envs in contiguous "
                                 f"slices, got {[(r.envs.start, r.envs.stop) for r in robots]}")
        self.robots: list[RobotRuntime] = list(robots)
        self.pools: list[ScenePool] = self._build_pools()
        B = self.num_envs
        self.n_max = max(r.kinematics.dof for r in self.robots)
        self.robot_index = torch.cat([torch.full((r.count,), i) for i, r in enumerate(self.robots)])
        self.reach = torch.cat([torch.full((r.count,), r.reach) for r in self.robots])
        self.workspace_lo = torch.cat([r.workspace_lo.expand(r.count, 3) for r in self.robots])
        self.workspace_hi = torch.cat([r.workspace_hi.expand(r.count, 3) for r in self.robots])
        self.ik = IncrementalIK(MultiRobotKinematics([r.kinematics for r in self.robots], self.robot_index),
                                IncrementalIKConfig(max_iterations=cfg.ik_iterations,
                                                    lm=LMConfig(damping_min=cfg.ik_damping)))
        self.collision = MultiRobotCollision([r.collision for r in self.robots], self.robot_index)
        self.ik_dt = cfg.control_period_s if cfg.sim2real.limit_joint_velocity else None
        eye = torch.eye(4).repeat(B, 1, 1)
        self.q = torch.zeros(B, self.n_max)
        self.target_q = torch.zeros(B, self.n_max)
        ((action_name, action_params),) = cfg.actions.items()
        self.action = ACTION_TERMS[action_name][0](self, action_params)
        self.tool, self.target, self.commanded = eye.clone(), eye.clone(), eye.clone()
        K = cfg.obstacles.max_count
        self.obstacles = Obstacles(kind=torch.zeros(B, K, dtype=torch.long), pose=eye[:, None].repeat(1, K, 1, 1),
                                   size=torch.zeros(B, K, 3), valid=torch.zeros(B, K, dtype=torch.bool))
        self.previous_action = torch.zeros(B, NUM_ACTIONS)
        self.previous_step = torch.zeros(B, NUM_ACTIONS)
        self.events = torch.zeros(B, len(EVENT_KINDS))
        self.clearances = torch.ones(B, 3)
        self.obstacle_clearance = torch.ones(B, K)
        self.episode_length_buf = torch.zeros(B, dtype=torch.long)
        self.episode_return = torch.zeros(B)
        self.events_seen = torch.zeros(B, len(EVENT_KINDS), dtype=torch.bool)
        self.path_length = torch.zeros(B)
        self.motion_time = torch.zeros(B)
        self.step_time = torch.zeros(B)
        self.joint_path_blocked = torch.zeros(B, dtype=torch.bool)
        self.probes_match_state = False
        self.best_distance = torch.zeros(B)
        self.best_angle = torch.zeros(B)
        self.steps_without_progress = torch.zeros(B, dtype=torch.long)
        self.action_queue = torch.zeros(cfg.sim2real.action_delay_steps, B, NUM_ACTIONS)
        self.total_steps = 0
        self.metrics = EpisodeMetrics([r.pack.id for r in self.robots])
        self.last_reward_terms: dict[str, torch.Tensor] = {}
        self.times = StageTimes()
        self.verifier = PyBulletCheck(self, cfg.verify_with_pybullet) if cfg.verify_with_pybullet > 0 else None
        if cfg.mode not in ("kinematic", "dynamic"):
            raise TaskspaceError(f"env.mode = {cfg.mode!r}: use \"kinematic\" or \"dynamic\"")
        self.dynamics = None
        self.distance = torch.zeros(B)
        self.angle = torch.zeros(B)
        self.observation = ObservationManager(self, cfg.observations)
        episodes = episodes or EpisodeNumbers(torch.arange(B), B)
        if episodes.first.shape != (B,):
            raise TaskspaceError(f"ReachEnv: EpisodeNumbers.first must have shape ({B},), got {tuple(episodes.first.shape)}")
        self.episode_stride = int(episodes.stride)
        self.episode_id = episodes.first.to(torch.long) - self.episode_stride  # the first reset adds the stride
        self.episode_key = torch.zeros(B, dtype=torch.int64)
        self._reset_envs(torch.ones(B, dtype=torch.bool))
        if cfg.mode == "dynamic":
            self.dynamics = PyBulletDynamics(self)
            self.dynamics.place(torch.arange(B), self.q)
        self._obs = self._observe()

    def _build_pools(self) -> list[ScenePool]:
        """The start pool of each robot (`build_pool`, from the env's generator)."""
        return [build_pool(r, self.cfg.targets, self.generator) for r in self.robots]

    # ------------------------------------------------------------------ phase
    @property
    def phase_index(self) -> int:
        return phase_at(self.cfg.phases, self.total_steps)

    def step_scales(self) -> tuple[torch.Tensor, float]:
        """The current phase's largest step: translation (B,) in m per env, rotation in rad."""
        return action_scales(self.cfg.phases[self.phase_index], self.reach, self.cfg.scale_actions_by_reach)

    # ------------------------------------------------------------------ resets
    def _reset_envs(self, mask: torch.Tensor) -> None:
        """Draw new scenes for the envs where mask (B,) is True and start their episodes."""
        self._draw_scenes(mask)
        if mask.any():
            self.action.reset(self, mask.nonzero().flatten())
        self._start_episodes(mask)

    def _draw_scenes(self, mask: torch.Tensor) -> None:
        """Start joints, target and obstacles of the envs where mask (B,) is True: from the env's
        generator, or with `env.episode_seeds` each from its episode's key (the next index of the env)."""
        if self.cfg.episode_seeds:
            self.episode_id[mask] += self.episode_stride
        for i, robot in enumerate(self.robots):
            local = mask[robot.envs].nonzero().flatten()
            if local.numel() == 0:
                continue
            ids = local + robot.envs.start
            n = robot.kinematics.dof
            targets = obstacle_draws = self.generator
            if self.cfg.episode_seeds:
                keys = episode_keys(self.cfg.seed, robot.pack.id, self.episode_id[ids])
                self.episode_key[ids] = keys
                targets, obstacle_draws = EpisodeDraws(keys, "targets"), EpisodeDraws(keys, "obstacles")
            start_q, start_tool, target_pose, target_q = draw_episodes(robot, self.pools[i], ids.numel(),
                                                                       self.cfg.targets, targets)
            scene = EpisodeScene(robot, start_q, target_q, start_tool, target_pose, self.cfg.obstacles.clearance_m,
                                 self.obstacles.count)
            obstacles = draw_obstacles(scene, self.cfg.scenes, self.cfg.obstacles, obstacle_draws)
            self.q[ids, :n] = start_q
            self.target_q[ids, :n] = target_q
            self.tool[ids] = start_tool
            self.commanded[ids] = start_tool
            self.target[ids] = target_pose
            for name in ("kind", "pose", "size", "valid"):
                getattr(self.obstacles, name)[ids] = getattr(obstacles, name)
            if self.cfg.scene_diagnostics:
                self.joint_path_blocked[ids] = joint_path_blocked(robot, start_q, target_q, obstacles)

    def _start_episodes(self, mask: torch.Tensor) -> None:
        """Zero the per-episode state of the envs where mask (B,) is True (their scene is set)."""
        self.previous_action[mask] = 0.0
        self.previous_step[mask] = 0.0
        self.events[mask] = 0.0
        self.clearances[mask] = 1.0
        self.obstacle_clearance[mask] = 1.0
        self.episode_length_buf[mask] = 0
        self.episode_return[mask] = 0.0
        self.events_seen[mask] = False
        self.path_length[mask] = 0.0
        self.motion_time[mask] = 0.0
        if self.action_queue.shape[0]:
            self.action_queue[:, mask] = 0.0
        if self.dynamics is not None:
            self.dynamics.place(mask.nonzero().flatten(), self.q[mask])
        _, distance, angle = pose_error(self.tool[mask], self.target[mask])
        self.distance[mask] = distance
        self.angle[mask] = angle
        self.best_distance[mask] = distance
        self.best_angle[mask] = angle
        self.steps_without_progress[mask] = 0

    # ------------------------------------------------------------------ observation
    def _observe(self) -> dict[str, torch.Tensor]:
        obs = self.observation.compute(self)
        self.probes_match_state = True
        noise = self.cfg.sim2real.observation_noise
        if noise > 0 and self.cfg.episode_seeds:  # per episode and step
            draws = EpisodeDraws(mix64(self.episode_key + self.episode_length_buf), "observation_noise")
            obs = obs + noise * draws.randn(torch.arange(self.num_envs), obs.shape[1])
        elif noise > 0:
            obs = obs + noise * torch.randn(obs.shape, generator=self.generator)
        return {"policy": obs}

    def get_observations(self) -> dict[str, torch.Tensor]:
        """The observation groups: {"policy": (B, D)} (no joint angles)."""
        return self._obs

    # ------------------------------------------------------------------ step
    def step(self, actions: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor, dict]:
        """Advance every env by one step; see the module docstring for the pipeline."""
        return self.finish(self.solve(self.plan(actions)))

    def plan(self, actions: torch.Tensor, policy_share: torch.Tensor | None = None) -> StepPlan:
        """The commanded tool poses of policy actions (B, 6) (the first stage of `step`).

        Args:
            policy_share: (B,) factor on the residual policy's share of the step (0: the base step
                alone), for a runtime layer; None: 1.
        """
        with self.times.stage("action"):
            actions = actions.detach().to(torch.float32).clamp(-1.0, 1.0)
            if self.action_queue.shape[0]:
                applied = self.action_queue[0].clone()
                self.action_queue = torch.cat([self.action_queue[1:], actions[None]])
            else:
                applied = actions
            max_translation, max_rotation = self.step_scales()
            step, warm_start = self.action.plan(self, applied, max_translation, max_rotation, policy_share)
            commanded = commanded_pose(self.tool, step, max_translation, max_rotation)
        return StepPlan(applied, step, commanded, warm_start)

    def solve(self, plan: StepPlan) -> StepMove:
        """IK of the plan's commanded poses and the feasibility of the result (no state changes)."""
        with self.times.stage("ik"):
            # one heterogeneous solve for all robots: per-call overhead dominates small batches
            result = self.ik.solve(self.q, plan.commanded, dt=self.ik_dt, warm_start=plan.warm_start)
        joints = result.joints
        if self.dynamics is not None:
            with self.times.stage("pybullet"):
                joints = self.dynamics.track(result.joints)
        with self.times.stage("feasibility"):
            link_poses, report, tool, events = self._check(joints, result.position_error, result.angle_error)
        return StepMove(plan, joints, result.position_error, result.angle_error, report, tool, events)

    def finish(self, move: StepMove, episode_flags: dict[str, torch.Tensor] | None = None
               ) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor, dict]:
        """Take the move (rejecting infeasible ones), reward, terminate, reset and observe.

        Args:
            episode_flags: name → (B,) bool per-episode flags of runtime layers, recorded with the
                episodes that end this step (EPISODE_FIELDS of the same name).
        """
        cfg, times = self.cfg, self.times
        plan, joints, events, report, tool = move.plan, move.joints, move.events, move.report, move.tool
        self.commanded = plan.commanded
        previous_tool = self.tool.clone()
        distance_before, angle_before = self.distance, self.angle
        with times.stage("feasibility"):
            self.probes_match_state = False
            # a physical (dynamic-mode) robot cannot take a step back: only kinematic moves are rejected
            reject = cfg.reject_infeasible and self.dynamics is None
            take = ~events[:, :5].any(dim=1) if reject else torch.ones_like(events[:, 0])
            q_new = torch.where(take[:, None], joints, self.q)
            # synchronous joint motion: the slowest joint at its velocity limit sets the step time
            self.step_time = ((q_new - self.q).abs() / self.ik.kin.velocity).amax(dim=1)
            self.motion_time += self.step_time
            self.q = q_new
            self.tool = torch.where(take[:, None, None], tool, self.tool)
            self.clearances = torch.stack([report.min_obstacle_distance, report.min_tool_distance,
                                           report.min_self_distance], dim=1).nan_to_num(posinf=1e3)
            if report.obstacle_clearance.shape[1]:
                self.obstacle_clearance = report.obstacle_clearance.nan_to_num(posinf=1e3)
        if self.verifier is not None:
            with times.stage("pybullet"):
                self.verifier.check(self, events, joints)  # the configurations the events are of
        with times.stage("reward"):
            self.path_length += torch.linalg.norm(self.tool[:, :3, 3] - previous_tool[:, :3, 3], dim=-1)
            _, self.distance, self.angle = pose_error(self.tool, self.target)
            distance, angle = self.distance, self.angle
            self._count_steps_without_progress(distance, angle)
            tighten = 1.0 - cfg.phases[self.phase_index].success_margin
            success = ((distance <= tighten * cfg.pos_tolerance_m)
                       & (angle <= tighten * math.radians(cfg.angle_tolerance_deg)))
            event_map = {kind: events[:, i] for i, kind in enumerate(EVENT_KINDS)}
            # obstacles only: the tool's distance to its own wrist is always small
            clearance = (self.obstacle_clearance.amin(dim=1) if self.obstacle_clearance.shape[1]
                         else torch.full_like(distance, float("inf")))
            self.previous_action = plan.applied  # this step's action, for the reward terms and the observation
            self.previous_step = plan.step
            outcome = StepOutcome(distance_before, distance, angle_before, angle, self.reach, event_map, success,
                                  clearance, self)
            reward, terms = compute_reward(outcome, cfg.rewards)
            self.last_reward_terms = terms

            self.episode_length_buf += 1
            self.episode_return += reward
            self.events_seen |= events
            self.events = events.float()
            self.total_steps += self.num_envs

            terminated = terminated_by(outcome, cfg.terminations)
            time_out = (self.episode_length_buf >= self.max_episode_length) & ~terminated
            done = terminated | time_out
            extras: dict = {"time_outs": time_out, "log": {}}
        if done.any():
            with times.stage("reset"):
                self._record(done, success, distance, angle, extras["log"], episode_flags or {})
                self._reset_envs(done)
        for name, value in terms.items():
            extras["log"][f"/reward/{name}"] = value.mean()
        extras["log"]["/env/phase"] = float(self.phase_index)
        with times.stage("observation"):
            self._obs = self._observe()
        return self._obs, reward, done, extras

    def _check(self, joints: torch.Tensor, position_error: torch.Tensor, angle_error: torch.Tensor):
        """Link poses, feasibility report, tool poses (B, 4, 4) and events (B, 6) of joints (B, n),
        one heterogeneous check for all robots, like the IK solve."""
        link_poses = self.ik.kin.link_poses(joints)
        report = self.collision.check(link_poses, joints, self.obstacles, position_error, angle_error,
                                      exact=self.cfg.exact_collision)
        tool = self.collision.tool_poses(link_poses)
        events = torch.stack([report.self_collision, report.obstacle_collision, report.tool_collision,
                              report.workspace_violation | report.floor_violation,
                              report.joint_limit_violation, report.ik_failure], dim=1)
        return link_poses, report, tool, events

    def _count_steps_without_progress(self, distance: torch.Tensor, angle: torch.Tensor) -> None:
        """Reset the counter (B,) where distance or angle (B,) beat the episode's best by the progress step."""
        progress = (distance < self.best_distance - PROGRESS_DISTANCE_M) | (angle < self.best_angle - PROGRESS_ANGLE)
        self.best_distance = torch.where(progress, torch.minimum(self.best_distance, distance), self.best_distance)
        self.best_angle = torch.where(progress, torch.minimum(self.best_angle, angle), self.best_angle)
        self.steps_without_progress = torch.where(progress, 0, self.steps_without_progress + 1)

    def _record(self, done, success, distance, angle, log: dict, episode_flags: dict[str, torch.Tensor]) -> None:
        """Store the finished episodes' metrics (with the runtime layers' per-episode flags (B,)) and
        add their per-robot means to the log."""
        for robot in self.robots:
            sl = robot.envs
            d = done[sl]
            if not d.any():
                continue
            record = episode_record(success[sl][d], distance[sl][d], angle[sl][d], self.episode_length_buf[sl][d],
                                    self.episode_return[sl][d], self.events_seen[sl][d], self.path_length[sl][d],
                                    self.motion_time[sl][d], self.joint_path_blocked[sl][d],
                                    {name: flag[sl][d] for name, flag in episode_flags.items()})
            self.metrics.add(robot.pack.id, record)
            for key in ("success", "final_distance_m", "final_angle_deg", "length", "collision",
                        "self_collision", "ik_failure", "workspace_violation"):
                log[f"/robot/{robot.pack.id}/{key}"] = record[key].mean()

    # ------------------------------------------------------------------ checkpointing
    STATE_TENSORS = ("q", "target_q", "tool", "target", "commanded", "previous_action", "previous_step",
                     "events", "clearances", "obstacle_clearance", "joint_path_blocked",
                     "episode_length_buf", "episode_return", "events_seen", "path_length", "motion_time",
                     "distance", "angle", "best_distance", "best_angle", "steps_without_progress", "action_queue")

    def state_dict(self) -> dict:
        """Everything that changes while stepping (pools are rebuilt from the seed)."""
        state = {name: getattr(self, name).clone() for name in self.STATE_TENSORS}
        state["obstacles"] = {k: getattr(self.obstacles, k).clone() for k in ("kind", "pose", "size", "valid")}
        state["generator"] = self.generator.get_state()
        state["total_steps"] = self.total_steps
        state["observations"] = self._obs["policy"].clone()
        state["action"] = self.action.state_dict()
        if self.cfg.episode_seeds:
            state["episode_id"], state["episode_key"] = self.episode_id.clone(), self.episode_key.clone()
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restore a `state_dict()` of an env built from the same config."""
        for name in self.STATE_TENSORS:
            if name not in state:
                raise TaskspaceError(f"checkpoint env state lacks {name!r}: it was written by another version of "
                                     "taskspace; fix: start a new run from its recipe.toml")
            if getattr(self, name).shape != state[name].shape:
                raise TaskspaceError(f"checkpoint env state {name!r} has shape {tuple(state[name].shape)}, "
                                     f"this env has {tuple(getattr(self, name).shape)}: was the recipe changed?")
            setattr(self, name, state[name].clone())
        for k, v in state["obstacles"].items():
            setattr(self.obstacles, k, v.clone())
        self.generator.set_state(state["generator"])
        self.action.load_state_dict(state["action"])
        self.total_steps = int(state["total_steps"])
        if self.cfg.episode_seeds:
            if "episode_id" not in state:
                raise TaskspaceError("checkpoint env state has no episode indices (written with env.episode_seeds "
                                     "off); fix: resume with the recipe the run was started with")
            self.episode_id, self.episode_key = state["episode_id"].clone(), state["episode_key"].clone()
        self._obs = {"policy": state["observations"].clone()}
