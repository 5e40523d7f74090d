"""Observation terms: robot-agnostic features of the env's state, no joint angles.

A term is a function `term(env, params) -> (B, width)` of the env's state, or, where it keeps
state of its own, a class built once per env as `Term(env, params)` and called as `term(env)`.
`params` is the term's parameter dataclass, filled from the recipe's `[observations.<name>]`
table (an empty table for a term without parameters). A recipe lists the terms it uses; a term
not listed is not computed. The policy input is the listed terms concatenated in the order of
`OBSERVATION_TERMS` (not the file's), so the layout does not depend on how a recipe orders its
tables. Lengths are divided by the robot's reach so one policy serves a 0.55 m and a 1.25 m arm;
"fine" features, tanh(error / scale), resolve the last millimetres and degrees that reach-scaled
features squash. docs/environment.md lists each term; `register_observation_term` adds one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import torch

from tscli.env.actions import JointPathResidual, error_in_action_units
from tscli.env.probes import ActionProbes, DirectionProbes
from tscli.env.joint_line import joint_path_blocked
from tscli.env.terms import FinePosition, FineRotation, LineSamples, NearestObstacleCount, NoParams
from tscli.kinematics.rotations import pose_error

if TYPE_CHECKING:
    from tscli.env.state import EnvState


def _six_d(R: torch.Tensor) -> torch.Tensor:
    """Continuous 6-D rotation representation: the first two columns (B, 6)."""
    return torch.cat([R[:, :, 0], R[:, :, 1]], dim=-1)


def target_position(env: EnvState, p: NoParams) -> torch.Tensor:
    """Target minus tool position in the base frame / reach (3)."""
    return (env.target[:, :3, 3] - env.tool[:, :3, 3]) / env.reach[:, None]


def target_position_fine(env: EnvState, p: FinePosition) -> torch.Tensor:
    """tanh((target − tool position) / scale_m) (3)."""
    return torch.tanh((env.target[:, :3, 3] - env.tool[:, :3, 3]) / p.scale_m)


def target_in_action_units(env: EnvState, p: NoParams) -> torch.Tensor:
    """The pose error in units of the current phase's action scale, clipped to [−1, 1] (6): the
    action that would close the gap in one step if the IK followed exactly."""
    e, _, _ = pose_error(env.tool, env.target)
    return error_in_action_units(e, *env.step_scales())


def target_orientation(env: EnvState, p: NoParams) -> torch.Tensor:
    """6-D representation of R_target · R_toolᵀ (identity = 1 0 0 0 1 0) (6)."""
    return _six_d(env.target[:, :3, :3] @ env.tool[:, :3, :3].transpose(1, 2))


def target_rotation_fine(env: EnvState, p: FineRotation) -> torch.Tensor:
    """tanh(log(R_target · R_toolᵀ) / scale_deg) (3), base frame."""
    e, _, _ = pose_error(env.tool, env.target)
    return torch.tanh(e[:, 3:] / math.radians(p.scale_deg))


def tool_in_workspace(env: EnvState, p: NoParams) -> torch.Tensor:
    """Tool position mapped to [−1, 1] across the workspace box (3)."""
    centre = (env.workspace_lo + env.workspace_hi) / 2
    half = (env.workspace_hi - env.workspace_lo) / 2
    return (env.tool[:, :3, 3] - centre) / half


def tool_orientation(env: EnvState, p: NoParams) -> torch.Tensor:
    """6-D representation of the tool orientation in the base frame (6)."""
    return _six_d(env.tool[:, :3, :3])


def workspace_bounds(env: EnvState, p: NoParams) -> torch.Tensor:
    """Distance to each of the 6 workspace faces / reach, clipped to [0, 1] (6)."""
    pos = env.tool[:, :3, 3]
    d = torch.cat([pos - env.workspace_lo, env.workspace_hi - pos], dim=-1) / env.reach[:, None]
    return d.clamp(0.0, 1.0)


OBSTACLE_FEATURES = 11
"""Features per obstacle slot in `nearest_obstacles`."""


def _take(t: torch.Tensor, order: torch.Tensor) -> torch.Tensor:
    """Rows of t (B, K, ...) in `order` (B, K')."""
    B = order.shape[0]
    return torch.gather(t, 1, order.view(B, -1, *([1] * (t.dim() - 2))).expand(-1, -1, *t.shape[2:]))


def _pad_slots(feats: torch.Tensor, K: int) -> torch.Tensor:
    """(B, K', F) → (B, K·F), zero slots appended when the scene has fewer than K slots."""
    B, k, F = feats.shape
    if k < K:
        feats = torch.cat([feats, feats.new_zeros(B, K - k, F)], dim=1)
    return feats.reshape(B, K * F)


def nearest_obstacles(env: EnvState, p: NearestObstacleCount) -> torch.Tensor:
    """The K = count obstacles nearest to the tool, padded: rel. centre / reach (3), size / reach
    (3), kind one-hot (3), present flag (1), body clearance / reach clipped to [−1, 1] (1) → (11 K)."""
    K = p.count
    obs = env.obstacles
    B = env.tool.shape[0]
    if K == 0:
        return env.tool.new_zeros(B, 0)
    if obs.count == 0:
        return env.tool.new_zeros(B, OBSTACLE_FEATURES * K)
    rel = obs.pose[:, :, :3, 3] - env.tool[:, None, :3, 3]
    dist = torch.where(obs.valid, rel.norm(dim=-1), torch.full_like(rel[..., 0], float("inf")))
    order = dist.argsort(dim=1)[:, :K]
    valid = torch.gather(obs.valid, 1, order).float()
    rel = rel / env.reach[:, None, None]
    kinds = torch.nn.functional.one_hot(_take(obs.kind, order), 3).float()
    clearance = (_take(env.obstacle_clearance, order) / env.reach[:, None]).clamp(-1.0, 1.0)
    feats = torch.cat([_take(rel, order), _take(obs.size, order) / env.reach[:, None, None], kinds, valid[..., None],
                       clearance[..., None]], dim=-1)
    return _pad_slots(feats * valid[..., None], K)


class DirectionProbeTerm:
    """Whether a step of the current phase's max translation along ±x, ±y, ±z (base frame) would be
    blocked (6), and tanh(clearance of that probe pose / 5 cm) (6) (`tscli.env.probes`).

    Attributes:
        probes: the `DirectionProbes`; its `last` result is a fallback of the safety filter.
    """

    def __init__(self, env: EnvState, p: NoParams):
        self.probes = DirectionProbes(env.ik.kin, env.collision, env.ik.config)

    def __call__(self, env: EnvState) -> torch.Tensor:
        return self.probes(env.q, env.tool, env.obstacles, env.step_scales()[0], env.ik_dt)


class ActionProbeTerm:
    """Whether repeating the last step, and whether the step straight at the target (clipped to the
    phase's scale), would be blocked (2), and tanh(clearance there / 5 cm) (2) (`tscli.env.probes`).

    Attributes:
        probes: the `ActionProbes`; its `last` result is a fallback of the safety filter.
    """

    def __init__(self, env: EnvState, p: NoParams):
        self.probes = ActionProbes(env.ik.kin, env.collision, env.ik.config)

    def __call__(self, env: EnvState) -> torch.Tensor:
        max_translation, max_rotation = env.step_scales()
        return self.probes(env.q, env.tool, env.target, env.previous_step, env.obstacles, max_translation,
                           max_rotation, env.ik_dt)


def clearances(env: EnvState, p: NoParams) -> torch.Tensor:
    """Last step's min obstacle, tool and self distances / reach, clipped to [−1, 1] (3)."""
    return (env.clearances / env.reach[:, None]).clamp(-1.0, 1.0)


def previous_action(env: EnvState, p: NoParams) -> torch.Tensor:
    """The action of the last step (6)."""
    return env.previous_action


def ik_tracking_error(env: EnvState, p: NoParams) -> torch.Tensor:
    """Commanded minus achieved pose of the last step, / the phase's action scale (6)."""
    e, _, _ = pose_error(env.tool, env.commanded)
    return error_in_action_units(e, *env.step_scales())


def last_events(env: EnvState, p: NoParams) -> torch.Tensor:
    """Feasibility events of the last step, 0/1 in EVENT_KINDS order (6)."""
    return env.events


def action_scale(env: EnvState, p: NoParams) -> torch.Tensor:
    """The phase's max translation / reach and max rotation / π (2)."""
    max_translation, max_rotation = env.step_scales()
    return torch.stack([max_translation / env.reach, torch.full_like(env.reach, max_rotation / math.pi)], dim=-1)


def robot_scale(env: EnvState, p: NoParams) -> torch.Tensor:
    """The robot's reach in metres (1): the only robot-specific number the policy sees."""
    return env.reach[:, None]


def time_left(env: EnvState, p: NoParams) -> torch.Tensor:
    """Fraction of the episode still left (1)."""
    return (1.0 - env.episode_length_buf.float() / env.max_episode_length)[:, None]


STALL_STEPS = 20
"""`steps_without_progress` saturates at this many steps."""


def steps_without_progress(env: EnvState, p: NoParams) -> torch.Tensor:
    """Steps since the tool last came closer to the target than ever before in the episode (by 1 mm
    or 0.5°), min(steps, 20) / 20 (1): a deterministic policy that repeats a blocked step sees the
    same observation forever; this one changes while it is stuck."""
    return (env.steps_without_progress.float().clamp(max=STALL_STEPS) / STALL_STEPS)[:, None]


def base_step(env: EnvState, p: NoParams) -> torch.Tensor:
    """The step a zero action takes, in linear action units (6): the joint-path base step of
    `joint_path_residual` actions — where the base heads, e.g. which way it turns through a
    half-turn, whose shortest rotation the pose error cannot tell; zeros for actions without one."""
    if not isinstance(env.action, JointPathResidual):
        return torch.zeros(env.num_envs, 6)
    e, _, _ = pose_error(env.tool, env.target)
    return env.action.base_step(env, e, *env.step_scales())[0]


class BasePathClearTerm:
    """1 where the joint line from the current joints to the goal joints of `joint_path_residual`
    actions is clear (obstacles, self-collision, floor and workspace, at `samples` points), else 0
    (1): whether a zero action would get there; zeros for actions without a goal.

    Attributes:
        last: (B,) the value last observed, i.e. the one the policy's next action is taken on
            (the `residual_on_clear_line` reward reads it).
    """

    def __init__(self, env: EnvState, p: LineSamples):
        self.samples = p.samples
        self.last = torch.zeros(env.num_envs)

    def __call__(self, env: EnvState) -> torch.Tensor:
        out = torch.zeros(env.num_envs, 1)
        if isinstance(env.action, JointPathResidual):
            goal_q = env.action.goal_q
            for robot in env.robots:
                sl, n = robot.envs, robot.kinematics.dof
                ids = torch.arange(sl.start, sl.stop)
                blocked = joint_path_blocked(robot, env.q[sl, :n], goal_q[sl, :n], env.obstacles.select(ids),
                                             self.samples, workspace=True)
                out[sl, 0] = (~blocked).to(out.dtype)
        self.last = out[:, 0].clone()
        return out


@dataclass(frozen=True)
class ObservationTerm:
    """A registered term: `fn(env, params)`, or a class built as `fn(env, params)` and called with
    the env (`stateful`), and its parameter dataclass."""

    fn: Callable[..., Any]
    params: type = NoParams
    stateful: bool = False


OBSERVATION_TERMS: dict[str, ObservationTerm] = {
    "target_position": ObservationTerm(target_position),
    "target_position_fine": ObservationTerm(target_position_fine, FinePosition),
    "target_in_action_units": ObservationTerm(target_in_action_units),
    "target_orientation": ObservationTerm(target_orientation),
    "target_rotation_fine": ObservationTerm(target_rotation_fine, FineRotation),
    "tool_in_workspace": ObservationTerm(tool_in_workspace),
    "tool_orientation": ObservationTerm(tool_orientation),
    "workspace_bounds": ObservationTerm(workspace_bounds),
    "nearest_obstacles": ObservationTerm(nearest_obstacles, NearestObstacleCount),
    "direction_probes": ObservationTerm(DirectionProbeTerm, stateful=True),
    "action_probes": ObservationTerm(ActionProbeTerm, stateful=True),
    "clearances": ObservationTerm(clearances),
    "previous_action": ObservationTerm(previous_action),
    "ik_tracking_error": ObservationTerm(ik_tracking_error),
    "last_events": ObservationTerm(last_events),
    "action_scale": ObservationTerm(action_scale),
    "robot_scale": ObservationTerm(robot_scale),
    "time_left": ObservationTerm(time_left),
    "steps_without_progress": ObservationTerm(steps_without_progress),
    "base_step": ObservationTerm(base_step),
    "base_path_clear": ObservationTerm(BasePathClearTerm, LineSamples, stateful=True),
}
"""Term name → term, in the order of the observation vector."""

def register_observation_term(name: str, fn: Callable[..., Any], params: type = NoParams,
                              stateful: bool = False) -> None:
    """Add a term (appended last in the observation order); a recipe then lists it as
    `[observations.<name>]`. Raises ValueError if the name is taken."""
    if name in OBSERVATION_TERMS:
        raise ValueError(f"observation term {name!r} exists already")
    OBSERVATION_TERMS[name] = ObservationTerm(fn, params, stateful)


def observed_obstacle_count(observations: dict[str, Any]) -> int:
    """K of the `nearest_obstacles` term, 0 when it is not listed."""
    term = observations.get("nearest_obstacles")
    return term.count if term is not None else 0


class ObservationManager:
    """The env's observation: its recipe's terms, built once, computed in OBSERVATION_TERMS order.

    Attributes:
        terms: (name, callable env → (B, w)) in observation order.
    """

    def __init__(self, env: EnvState, observations: dict[str, Any]):
        self.terms: list[tuple[str, Callable[[EnvState], torch.Tensor]]] = []
        for name, term in OBSERVATION_TERMS.items():
            if name not in observations:
                continue
            params = observations[name]
            if term.stateful:
                self.terms.append((name, term.fn(env, params)))
            else:
                self.terms.append((name, lambda e, fn=term.fn, p=params: fn(e, p)))

    def get(self, name: str) -> Any:
        """The built term of that name (a stateful term's object), or None if not listed."""
        return next((fn for n, fn in self.terms if n == name), None)

    def compute(self, env: EnvState) -> torch.Tensor:
        """The policy observation (B, D): the listed terms concatenated."""
        return torch.cat([fn(env) for _, fn in self.terms], dim=-1)
