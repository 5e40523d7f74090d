"""Runtime layers on a policy: the safety filter and the stall handover (`tscli.runtime`)."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
import torch

from test_env import make_env
from tscli.collision.obstacles import SPHERE
from tscli.env.config import PhaseConfig
from tscli.env.reach_env import ReachEnv
from tscli.kinematics.rotations import pose_error
from tscli.robots.registry import discover
from tscli.runtime.config import EvalConfig
from tscli.runtime.runtime import PolicyRuntime


@pytest.fixture(scope="module")
def registry():
    return discover()


def _sphere_ahead_along_x(env, distance_m: float) -> None:
    env.obstacles.valid[:] = False
    env.obstacles.valid[:, 0] = True
    env.obstacles.kind[:, 0] = SPHERE
    env.obstacles.size[:, 0] = torch.tensor([0.02, 0.0, 0.0])
    env.obstacles.pose[:, 0] = torch.eye(4)
    env.obstacles.pose[:, 0, :3, 3] = env.tool[:, :3, 3] + torch.tensor([distance_m, 0.0, 0.0])
    env.target = env.tool.clone()
    env.target[:, 2, 3] -= 0.4  # far away below: no episode ends by success
    env._obs = env._observe()  # the probes see the new sphere


@pytest.mark.parametrize("safety_filter", [False, True])
def test_safety_filter_replaces_a_colliding_step_by_the_closest_feasible_probe_step(registry, safety_filter):
    env = make_env(registry, num_envs=3, robots=["crx10ia"], observe=("direction_probes",),
                   phases=[PhaseConfig("fine", 0.05, 10.0, 10**9)])
    runtime = PolicyRuntime(env, EvalConfig(safety_filter=safety_filter))
    _sphere_ahead_along_x(env, 0.06)
    before = env.tool[:, :3, 3].clone()
    action = torch.tensor([[1.0, 0.3, 0.0, 0.0, 0.0, 0.0]]).repeat(3, 1)  # mostly into the sphere, a bit +y
    _, _, done, _ = runtime.step(action)
    record = env.metrics.episodes_of("crx10ia")
    if not safety_filter:  # the paper's env: the collision is counted and ends the episode
        assert done.all() and (record["collision"] == 1).all() and (record["safety_filter"] == 0).all()
        return
    # +y is the only unblocked probe step within 90° of the action: the tool took it, nothing collided
    assert not done.any() and runtime.safety_filter.stepped_in.all()
    assert (env.events[:, :3] == 0).all()
    assert torch.allclose(env.tool[:, :3, 3] - before, torch.tensor([0.0, 0.05, 0.0]).expand(3, 3), atol=2e-3)
    # a step with no feasible probe step within 90° (straight into the sphere) is rejected as before
    _sphere_ahead_along_x(env, 0.06)
    _, _, done, _ = runtime.step(torch.tensor([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]]).repeat(3, 1))
    record = env.metrics.episodes_of("crx10ia")
    assert done.all() and (record["collision"] == 1).all() and (record["safety_filter"] == 1).all()
    assert not runtime.safety_filter.stepped_in.any()  # the new episodes start unfiltered


def test_choose_fallback_takes_the_feasible_step_with_the_largest_cosine():
    from tscli.env.probes import ProbeResult
    from tscli.runtime.safety_filter import choose_fallback
    steps = torch.tensor([[[1.0, 0, 0, 0, 0, 0]], [[0.0, 1, 0, 0, 0, 0]], [[0.7, 0.7, 0, 0, 0, 0]],
                          [[-1.0, 0, 0, 0, 0, 0]]])  # (C=4, B=1, 6)
    probes = ProbeResult(poses=torch.eye(4).expand(4, 1, 4, 4), joints=torch.arange(4.0).reshape(4, 1, 1),
                         blocked=torch.tensor([[True], [False], [False], [False]]),
                         position_error=torch.arange(4.0).reshape(4, 1) / 1000, angle_error=torch.zeros(4, 1),
                         steps=steps)
    pick = choose_fallback(torch.tensor([[1.0, 0.1, 0, 0, 0, 0]]), [probes])
    assert pick.available.item() and pick.joints.item() == 2.0  # +x is blocked: the diagonal
    assert pick.position_error.item() == pytest.approx(0.002)  # and that probe's own IK residual
    none = choose_fallback(torch.tensor([[0.0, -1.0, 0, 0, 0, 0]]), [probes])
    assert not none.available.item()  # nothing feasible within 90° of −y


def test_the_eval_table_turns_the_layers_on_for_eval_only(registry):
    from tscli.recipe.load import recipe_from_dict
    from tscli.train.trainer import build_env

    recipe = recipe_from_dict({"env": {"num_envs": 3, "robots": ["crx10ia"]},
                               "observations": {"direction_probes": {}},
                               "phases": [{"name": "fine", "max_translation_m": 0.05, "max_rotation_deg": 10.0,
                                           "until_step": 10**9}],
                               "eval": {"safety_filter": True}}, "<test>")
    env = build_env(recipe)  # what training steps: ReachEnv.step, no layer
    _sphere_ahead_along_x(env, 0.06)
    _, _, done, _ = env.step(torch.tensor([[1.0, 0.3, 0.0, 0.0, 0.0, 0.0]]).repeat(3, 1))
    assert done.all()  # the collision ends the episode
    assert PolicyRuntime(env, recipe.eval).safety_filter is not None


def test_training_imports_no_runtime_layer():
    code = ("import sys, tscli.train.trainer, tscli.cli.train_cmd; "
            "print(sorted(m for m in sys.modules if m.startswith('tscli.runtime.') and m != 'tscli.runtime.config'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def _stalling_policy(env: ReachEnv) -> torch.Tensor:
    """The action (B, 6) that cancels the base step: a residual policy that never moves."""
    max_translation, max_rotation = env.step_scales()
    base, _ = env.action.base_step(env, pose_error(env.tool, env.target)[0], max_translation, max_rotation)
    return -base / env.action.gain


@pytest.mark.parametrize("handover", [False, True])
def test_stall_handover_gives_a_stalled_episode_to_the_base_step(registry, handover):
    # a policy that cancels the base step forever times out; with the handover the base step
    # takes over after `stall_handover_steps` steps without progress and reaches the target
    env = make_env(registry, num_envs=12, robots=["crx10ia"], episode_length=60, joint_path=True,
                   phases=[PhaseConfig("fine", 0.05, 10.0, 10**9)])
    runtime = PolicyRuntime(env, EvalConfig(stall_handover=handover, stall_handover_steps=5))
    env.cfg.obstacles.max_count = 0
    env._reset_envs(torch.ones(env.num_envs, dtype=torch.bool))
    finished = torch.zeros(env.num_envs, dtype=torch.bool)
    for _ in range(59):
        _, _, done, _ = runtime.step(_stalling_policy(env))
        finished |= done
    record = env.metrics.episodes_of("crx10ia")
    if not handover:
        assert not finished.any() and (record["stall_handover"] == 0).all()  # stalled to the end
        return
    assert finished.all()
    assert record["success"].mean() >= 0.9 and (record["stall_handover"] == 1).all(), record
    assert (record["length"] >= 6).all()  # not before the stall: 5 steps standing still first


def _block_the_joint_line(env: ReachEnv) -> None:
    """One sphere at the wrist half-way along each env's joint line to its goal, clear of the arm now."""
    from tscli.env.joint_line import joint_path_blocked

    robot = env.robots[0]
    env.obstacles.valid[:] = False
    wrist = robot.kinematics.link_poses((env.q[:, :6] + env.action.goal_q[:, :6]) / 2)[:, -1, :3, 3]
    env.obstacles.valid[:, 0] = True
    env.obstacles.kind[:, 0] = SPHERE
    env.obstacles.size[:, 0] = torch.tensor([0.03, 0.0, 0.0])
    env.obstacles.pose[:, 0] = torch.eye(4)
    env.obstacles.pose[:, 0, :3, 3] = wrist
    assert joint_path_blocked(robot, env.q[:, :6], env.action.goal_q[:, :6], env.obstacles).all()
    assert not joint_path_blocked(robot, env.q[:, :6], env.q[:, :6], env.obstacles).any()


def test_stall_handover_waits_while_the_joint_line_to_the_goal_is_blocked(registry):
    env = make_env(registry, num_envs=3, robots=["crx10ia"], joint_path=True,
                   phases=[PhaseConfig("fine", 0.05, 10.0, 10**9)])
    runtime = PolicyRuntime(env, EvalConfig(stall_handover=True, stall_handover_steps=2, stall_handover_branches=0))
    env.obstacles.valid[:] = False
    _block_the_joint_line(env)
    for _ in range(4):
        _, _, done, _ = runtime.step(_stalling_policy(env))
        assert not done.any()
    assert (env.steps_without_progress >= 2).all() and not runtime.stall_handover.handed_over.any()
    env.obstacles.valid[:] = False  # the line clears: the next stalled step hands over
    runtime.step(_stalling_policy(env))
    assert runtime.stall_handover.handed_over.all()


def test_stall_handover_takes_another_ik_branch_when_the_line_to_the_goal_is_blocked(registry):
    from tscli.env.joint_line import joint_path_blocked

    env = make_env(registry, num_envs=3, robots=["crx10ia"], joint_path=True, episode_length=200,
                   phases=[PhaseConfig("fine", 0.05, 10.0, 10**9)])
    runtime = PolicyRuntime(env, EvalConfig(stall_handover=True, stall_handover_steps=2))
    _block_the_joint_line(env)
    first_goal = env.action.goal_q.clone()
    for _ in range(3):
        runtime.step(_stalling_policy(env))
    switched = runtime.stall_handover.handed_over
    assert switched.sum() >= 2, switched  # these scenes have another branch with a clear line
    goal = env.action.goal_q[switched, :6]
    assert not torch.allclose(goal, first_goal[switched, :6])
    _, d, a = pose_error(env.robots[0].kinematics.fk(goal), env.target[switched])
    assert (d <= 2e-3).all() and (a <= math.radians(1.0)).all()  # the new goal still solves the target
    assert not joint_path_blocked(env.robots[0], env.q[switched, :6], goal, env.obstacles.select(switched.nonzero().flatten()),
                                  workspace=True).any()
