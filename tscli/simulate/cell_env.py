"""The policy controller of `taskspace simulate` and the reach env it steps, one robot per env in its cell.

    runs = run_policy(setups, solutions, policy, recipe)   # the controller: SegmentRuns per setup
    env = CellEnv(recipe.env, setups)        # one env per setup: its cell's obstacles, floor and tool
    env.place(ids, target_poses, goal_qs)     # next segments: new episodes from the current joints
    runtime = PolicyRuntime(env, recipe.eval) # the policy's runtime layers, as in eval

Episodes never draw random scenes here: the joints carry over from one segment to the next and
the obstacles are the cell's; no start pool is sampled (each env starts at its setup's start
joints). The recipe's terminations are off (a segment ends when the runner
says so: target reached, or the episode length spent); the IK steps are not clamped to velocity
limit × control period (the controller makes a path, which is timed afterwards: a robot with slow
joints takes the same steps as a fast one); the observation, action scaling and runtime layers
are the policy's own.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import torch

from tscli.collision.obstacles import Obstacles
from tscli.env.actions import JointPathResidual
from tscli.env.config import EnvConfig
from tscli.env.reach_env import ReachEnv
from tscli.kinematics.rotations import pose_error
from tscli.simulate.controllers import LINEAR_PATH_BLOCKED, TIMEOUT, SegmentRun, line_poses, no_motion, off_the_line
from tscli.simulate.setup import RobotSetup
from tscli.simulate.targets import TargetIK, approach_waypoints, goal_joints


class CellEnv(ReachEnv):
    """A `ReachEnv` with one env per robot setup whose scenes are set by `place` (see the module
    docstring); the setups may be different robots, or one robot at different placements.
    Consecutive setups that share one robot runtime (the same robot, floor and tool: the
    problems of `bench motion`, a setup's rollouts) are one robot of the env, checked and solved
    in one batched call."""

    def __init__(self, env_cfg: EnvConfig, setups: list[RobotSetup], seed: int = 0):
        cfg = copy.deepcopy(env_cfg)
        groups = _runtime_groups(setups)
        cfg.robots = [setups[g.start].pack.id for g in groups]
        cfg.robot_weights = []
        cfg.num_envs = len(setups)
        cfg.seed = seed
        cfg.terminations = {}
        cfg.scene_diagnostics = False
        cfg.exact_collision = True  # the steps' collision verdicts on the meshes, as the trajectory checker's
        cfg.verify_with_pybullet = 0
        cfg.sim2real.limit_joint_velocity = False  # a path, timed afterwards (module docstring)
        cfg.targets.pool_size = min(cfg.targets.pool_size, 64)
        K = max(s.obstacles.count for s in setups)
        cfg.obstacles.max_count = K
        cfg.obstacles.min_count = 0
        for phase in cfg.phases:
            phase.success_margin = 0.0
        self._cells: list[RobotSetup] | None = None
        self._starts = [s.start_q for s in setups]
        robots = [dataclasses.replace(setups[g.start].robot, envs=g) for g in groups]
        super().__init__(cfg, [setups[g.start].pack for g in groups], robots=robots)
        self._cells = setups
        self.obstacles = Obstacles.cat([s.obstacles.to(dtype=torch.float32) for s in setups], K)
        for i, s in enumerate(setups):
            self.q[i, :s.dof] = s.start_q
            self.tool[i] = s.robot.kinematics.fk(s.start_q[None])[0]

    def _build_pools(self) -> list:
        return []  # the cells give the start joints: nothing to sample

    def _draw_scenes(self, mask: torch.Tensor) -> None:
        """Construction only (later segments are set by `place`): each env at its setup's start
        joints, with its target there."""
        if self._cells is not None:
            return
        for i, q in enumerate(self._starts):
            robot = self.robots[int(self.robot_index[i])]
            if bool(mask[i]):
                self.q[i, :q.numel()] = q
                self.target_q[i, :q.numel()] = q
                tool = robot.kinematics.fk(q[None])[0]
                self.tool[i], self.commanded[i], self.target[i] = tool, tool, tool

    def place(self, ids: torch.Tensor, target: torch.Tensor, goal_q: list[torch.Tensor | None]) -> None:
        """Start a segment in the envs ids (R,) from their current joints: target (R, 4, 4) tool-link
        poses in the base frames, goal_q per env the IK solution (n,) the joint-path base steers to
        (None: the action term's own, nearest the current joints)."""
        self.target[ids] = target
        self.commanded[ids] = self.tool[ids]
        self.action.reset(self, ids)
        if isinstance(self.action, JointPathResidual):
            for i, g in zip(ids.tolist(), goal_q):
                if g is not None:
                    self.action.goal_q[i, :g.numel()] = g
        mask = torch.zeros(self.num_envs, dtype=torch.bool)
        mask[ids] = True
        self._start_episodes(mask)
        self._obs = self._observe()


APPROACH_TOLERANCE = (0.03, math.radians(15.0))
"""(m, rad) how close the policy must come to each approach pose of a free segment before it moves
on towards the target (`Rollouts.approach_m`): waypoints, not targets."""


def _runtime_groups(setups: list[RobotSetup]) -> list[slice]:
    """The env slices of runs of consecutive setups with the same `RobotRuntime` object."""
    groups: list[slice] = []
    for i, s in enumerate(setups):
        if groups and s.robot is setups[i - 1].robot:
            groups[-1] = slice(groups[-1].start, i + 1)
        else:
            groups.append(slice(i, i + 1))
    return groups


POLICY_EPISODES = 2
"""Episodes (of the recipe's length) the policy controller gets per segment: where the first
ends short of the target the env starts a second from where the robot stands (a retry, with
the runtime layers reset), as a cell controller would."""


@dataclasses.dataclass(frozen=True)
class Rollouts:
    """K seeded rollouts of the policy per setup, in one batch.

    Attributes:
        count: rollouts per setup (K ≥ 1). Rollout 0 is the policy's own deterministic one;
            rollouts 1..K-1 add Gaussian noise of std `noise` to every action (a generator
            seeded with the run's seed), so they leave the policy's local minima by other ways.
        noise: that std, in the action's units (the env clips the step the noisy action makes
            as it clips the policy's own).
        branches: rollout k aims its joint path at the k-th quickest of the target's distinct
            collision-free IK solutions (`goal_joints` rank k, modulo their number) instead of
            the quickest; False: every rollout at the quickest.
        approach_m: > 0: every free segment of every rollout first goes to an approach: poses
            back from the target along one of the TCP's axes, every 0.1 m up to this far, in the
            IK branch the rollout aims at, each with a free joint line to the next one in
            (`approach_waypoints`, rollout k its k-th such axis); it goes to the outermost, then
            through the others into the target. 0: straight to the target.

    The rollout kept per setup is decided from the controller's own step verdicts (no result
    of the trajectory checker): the rollout that reached every target in the fewest steps, else
    rollout 0. A setup's other rollouts stop when one of its rollouts has reached every target.
    """

    count: int = 1
    noise: float = 0.3
    branches: bool = False
    approach_m: float = 0.0


def run_policy_rollouts(setups: list[RobotSetup], solutions: list[list[TargetIK]], policy, recipe,
                        rollouts: Rollouts, seed: int = 0) -> tuple[list[list[SegmentRun]], list[int]]:
    """`run_policy` with `rollouts.count` rollouts per setup in one batch (`Rollouts`): the
    segment runs of the rollout kept per setup, and its number (0..K-1) per setup."""
    K, N = rollouts.count, len(setups)
    if K == 1:
        return run_policy(setups, solutions, policy, recipe, seed, approach_m=rollouts.approach_m), [0] * N
    noise = torch.cat([torch.zeros(N)] + [torch.full((N,), float(rollouts.noise))] * (K - 1))
    index = [k for k in range(K) for _ in range(N)]
    batch = run_policy(setups * K, solutions * K, policy, recipe, seed, action_noise=noise,
                       groups=list(range(N)) * K, ranks=index if rollouts.branches else None,
                       approach_m=rollouts.approach_m, approach_choices=index)
    kept_runs, kept = [], []
    for i in range(N):
        done = [k for k in range(K) if _reached_all(batch[k * N + i], len(setups[i].targets))]
        k = min(done, key=lambda k: sum(int(r.rows.shape[0]) for r in batch[k * N + i])) if done else 0
        kept.append(k)
        kept_runs.append(batch[k * N + i])
    return kept_runs, kept


def _reached_all(runs: list[SegmentRun], targets: int) -> bool:
    return len(runs) == targets and all(r.failure is None for r in runs)


def run_policy(setups: list[RobotSetup], solutions: list[list[TargetIK]], policy, recipe,
               seed: int = 0, action_noise: torch.Tensor | None = None,
               groups: list[int] | None = None, ranks: list[int] | None = None, approach_m: float = 0.0,
               approach_choices: list[int] | None = None) -> list[list[SegmentRun]]:
    """The policy controller on several robot setups at once: one `CellEnv` with an env per setup,
    stepped together through the recipe's runtime layers (one batched step costs about what one
    env's does). The segment runs of each setup, in order.

    A free segment is at most `POLICY_EPISODES` episodes towards the target (the second starts
    where the first ended); a linear one of W waypoints gives the policy the Cartesian waypoints
    (`line_poses`) one after another, each within the target's tolerances, at most
    `POLICY_EPISODES` × episode length + 2 W steps in all. With `approach_m` a free segment goes
    through its approach poses first (`Rollouts.approach_m`; each within `APPROACH_TOLERANCE`),
    with one more episode length of steps.

    Args:
        solutions: per setup, the `TargetIK` of each target.
        policy: a `tscli.policy.loaded.LoadedPolicy`. recipe: the policy's `Recipe`.
        action_noise: (B,) std of Gaussian noise added to each setup's actions (seeded with
            `seed`); None: the policy's actions as they are.
        groups: per setup a group number: when a setup has reached all its targets, the other
            setups of its group stop where they are (rollouts of one problem); None: no groups.
        ranks: per setup the rank of the joint goal of its free segments (`goal_joints`: 0 the
            quickest solution to reach, 1 the next, ...); None: 0 for all.
        approach_m: the approach distance of free segments (0: none).
        approach_choices: per setup which approach axis (`approach_waypoints`' choice); None: 0.
    """
    from tscli.runtime.runtime import PolicyRuntime

    env = CellEnv(recipe.env, setups, seed)
    env.total_steps = policy.trained_steps if policy.trained_steps is not None else recipe.total_steps
    runtime = PolicyRuntime(env, recipe.eval)
    runs: list[list[SegmentRun]] = [[] for _ in setups]
    ranks = ranks or [0] * len(setups)
    choices = approach_choices or [0] * len(setups)
    lanes = [_Lane(s, sol, env.max_episode_length, r, approach_m, c)
             for s, sol, r, c in zip(setups, solutions, ranks, choices)]
    generator = torch.Generator().manual_seed(seed)
    tcp = torch.stack([s.tcp for s in setups])  # (B, 4, 4) tool link ← TCP per env
    with torch.inference_mode():
        _place(env, lanes, [lane.next_segment(runs[i]) for i, lane in enumerate(lanes)])
        while any(lane.active for lane in lanes):
            actions = policy.act(runtime.get_observations()["policy"])
            if action_noise is not None:
                noise = torch.randn(actions.shape, generator=generator) * action_noise[:, None]
                actions = actions + noise.to(actions.dtype)
            runtime.step(actions)
            reached = _reached(env, lanes, tcp)
            placing = []
            for i, lane in enumerate(lanes):
                if lane.active:
                    placing.append(lane.after_step(env.q[i, :lane.setup.dof].clone(),
                                                   bool(runtime.policy_commanded[i]), runs[i], reached[i]))
                else:
                    placing.append(None)
            if groups is not None:
                _stop_siblings(lanes, runs, groups, placing)
            _place(env, lanes, placing)
    return runs


def _reached(env: CellEnv, lanes: list["_Lane"], tcp: torch.Tensor) -> list[bool]:
    """Per lane whether its TCP (tool link ← TCP per env: tcp (B, 4, 4)) is within the tolerances
    of its current goal (False for the lanes that are done), the TCP poses of all envs of a robot
    by one FK call."""
    out = [False] * len(lanes)
    for robot in env.robots:
        ids = [i for i in range(robot.envs.start, robot.envs.stop) if lanes[i].active]
        if not ids:
            continue
        index = torch.tensor(ids)
        poses = robot.kinematics.fk(env.q[index, :robot.kinematics.dof]) @ tcp[index]
        _, d, a = pose_error(poses, torch.stack([lanes[i].goals[lanes[i].k] for i in ids]))
        tolerance = torch.tensor([lanes[i].tolerances[lanes[i].k] for i in ids], dtype=d.dtype)  # (R, 2)
        for i, ok in zip(ids, ((d <= tolerance[:, 0]) & (a <= tolerance[:, 1])).tolist()):
            out[i] = ok
    return out


def _stop_siblings(lanes: list["_Lane"], runs: list[list[SegmentRun]], groups: list[int], placing: list) -> None:
    """Stop the active lanes of every group one of whose lanes has reached all its targets."""
    done = {groups[i] for i, lane in enumerate(lanes)
            if not lane.active and _reached_all(runs[i], len(lane.setup.targets))}
    for j, lane in enumerate(lanes):
        if lane.active and groups[j] in done:
            lane.active = False
            placing[j] = None


def _place(env, lanes: list["_Lane"], goals: list[tuple[torch.Tensor, torch.Tensor | None] | None]) -> None:
    """Place the new goals (tool-link pose, joint goal) of the lanes that have one, in one call."""
    ids = [i for i, g in enumerate(goals) if g is not None]
    if ids:
        env.place(torch.tensor(ids), torch.stack([goals[i][0] for i in ids]), [goals[i][1] for i in ids])


class _Lane:
    """The policy controller's progress through the targets of one setup (one env)."""

    def __init__(self, setup: RobotSetup, solutions: list[TargetIK], episode_length: int, rank: int = 0,
                 approach_m: float = 0.0, approach_choice: int = 0):
        self.setup, self.solutions, self.episode_length, self.rank = setup, solutions, episode_length, rank
        self.approach_m, self.approach_choice = approach_m, approach_choice
        self.tcp_inv = torch.linalg.inv(setup.tcp)
        self.q = setup.start_q.clone()
        self.index = -1
        self.active = True

    def next_segment(self, runs: list[SegmentRun]) -> tuple[torch.Tensor, torch.Tensor | None] | None:
        """Move on to the next target with IK solutions (recording skipped ones); its first goal,
        or None when the process is done."""
        while True:
            self.index += 1
            if self.index >= len(self.setup.targets):
                self.active = False
                return None
            if self.solutions[self.index].reason is None:
                break
            runs.append(SegmentRun(self.index, no_motion(self.setup), self.solutions[self.index].reason))
        target = self.setup.targets[self.index]
        if target.motion == "linear" and off_the_line(self.setup, self.index, self.q):
            runs.append(SegmentRun(self.index, no_motion(self.setup), LINEAR_PATH_BLOCKED, 0.0))
            return self.next_segment(runs)
        tolerance = (target.tolerance_m, target.tolerance_rad)
        if target.motion == "linear":  # the waypoints stay in the branch (LM from q): no joint goals
            self.goals = line_poses(self.setup.tcp_poses(self.q[None])[0], target.tcp_base)
            self.joint_goals = [None] * self.goals.shape[0]
            self.tolerances = [tolerance] * self.goals.shape[0]
            self.budget = POLICY_EPISODES * self.episode_length + 2 * self.goals.shape[0]
        else:
            joints = goal_joints(self.setup, self.solutions[self.index], self.index, self.q, self.rank)
            self.goals, self.joint_goals, self.tolerances = target.tcp_base[None], [joints], [tolerance]
            self.budget = POLICY_EPISODES * self.episode_length
            way = self._approach(joints)
            if way:
                self.goals = torch.stack([pose for pose, _ in way] + [target.tcp_base])
                self.joint_goals = [q for _, q in way] + [joints]
                self.tolerances = [APPROACH_TOLERANCE] * len(way) + [tolerance]
                self.budget += self.episode_length
        self.k, self.rows, self.own = 0, [], []
        return self._goal()

    def _approach(self, joints: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """The approach waypoints of a free segment aiming at joints (n,) (`approach_waypoints`),
        or [] (none asked for, the TCP already that close to the target, or no axis gives one)."""
        if self.approach_m <= 0:
            return []
        _, d, _ = pose_error(self.setup.tcp_poses(self.q[None]), self.setup.targets[self.index].tcp_base[None])
        if float(d) <= self.approach_m:
            return []
        return approach_waypoints(self.setup, self.index, joints, self.approach_m, self.approach_choice)

    def _goal(self) -> tuple[torch.Tensor, torch.Tensor | None]:
        return self.goals[self.k] @ self.tcp_inv, self.joint_goals[self.k]

    def after_step(self, q: torch.Tensor, own: bool, runs: list[SegmentRun], reached: bool
                   ) -> tuple[torch.Tensor, torch.Tensor | None] | None:
        """Record a step to q (n,) (`own`: the policy's; `reached`: the current goal reached, within
        its tolerances); the next goal to place when this one was reached or the budget is spent."""
        self.q = q
        self.rows.append(q)
        self.own.append(own)
        target = self.setup.targets[self.index]
        if reached:
            self.k += 1
            if self.k < self.goals.shape[0]:
                return self._goal()
        elif len(self.rows) < self.budget:
            return None
        W = self.goals.shape[0]
        failure = None if self.k == W else (LINEAR_PATH_BLOCKED if target.motion == "linear" else TIMEOUT)
        runs.append(SegmentRun(self.index, torch.stack(self.rows), failure,
                               self.k / W if target.motion == "linear" else None,
                               torch.tensor(self.own, dtype=torch.bool)))
        return self.next_segment(runs)

