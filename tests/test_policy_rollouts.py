"""The policy's seeded rollouts (`tscli.simulate.cell_env.Rollouts`): rollout 0 is the policy's
own run; the others add seeded action noise and so take other paths; a problem's rollouts stop
once one of them has reached its targets; the rollout kept is decided from the controller's own
step verdicts; with an approach distance each free segment goes through an approach pose
first."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import torch

from conftest import cell_setups
from tscli.policy.recipe import eval_recipe
from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
from tscli.env.reach_env import ReachEnv
from tscli.errors import TaskspaceError
from tscli.kinematics.rotations import pose_error
from tscli.simulate.cell_env import APPROACH_TOLERANCE, CellEnv, Rollouts, run_policy, run_policy_rollouts
from tscli.simulate.targets import (approach_axes, approach_waypoints, goal_joints, line_free, motion_time,
                                    target_solutions)

CELL = '''name = "two_targets"

[[robots]]
id = "gofa5"

[[targets]]
name = "a"
position_m = [0.45, 0.10, 0.40]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]

[[targets]]
name = "b"
position_m = [0.40, -0.15, 0.30]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
'''


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    _, (setup,) = cell_setups(tmp_path_factory.mktemp("rollouts") / "cell.toml", CELL)
    policy = choose_policy(SHARED_POLICY_DIR, None).policy
    recipe = eval_recipe(policy.recipe_path)
    solutions = target_solutions(setup, torch.Generator().manual_seed(0))
    return setup, solutions, policy, recipe


def rows(runs) -> torch.Tensor:
    return torch.cat([r.rows for r in runs])


def same(a, b) -> bool:
    """The same rows up to float32 rounding, which differs with the batch size (~1e-6 rad)."""
    a, b = rows(a), rows(b)
    return a.shape == b.shape and torch.allclose(a, b, atol=1e-4)


def apart(a, b) -> bool:
    a, b = rows(a), rows(b)
    n = min(a.shape[0], b.shape[0])
    return a.shape != b.shape or float((a[:n] - b[:n]).abs().max()) > 1e-2


def test_noise_free_rollouts_are_the_policys_own_run(cell):
    setup, solutions, policy, recipe = cell
    (own,) = run_policy([setup], [solutions], policy, recipe)
    batch = run_policy([setup] * 3, [solutions] * 3, policy, recipe, action_noise=torch.zeros(3))
    for runs in batch:
        assert same(runs, own)
    (kept,), (k,) = run_policy_rollouts([setup], [solutions], policy, recipe, Rollouts(3, 0.0))
    assert k == 0 and same(kept, own)  # equal step counts: the first is kept


def test_noisy_rollouts_take_other_paths_and_are_seeded(cell):
    setup, solutions, policy, recipe = cell
    noise = torch.tensor([0.0, 0.5, 0.5])
    first = run_policy([setup] * 3, [solutions] * 3, policy, recipe, seed=4, action_noise=noise)
    again = run_policy([setup] * 3, [solutions] * 3, policy, recipe, seed=4, action_noise=noise)
    (own,) = run_policy([setup], [solutions], policy, recipe)
    assert same(first[0], own)  # no noise on rollout 0
    assert apart(first[1], own) and apart(first[1], first[2])
    for a, b in zip(first, again):
        assert torch.equal(rows(a), rows(b))


def test_a_problems_rollouts_stop_when_one_reaches_its_targets(cell):
    setup, solutions, policy, recipe = cell
    (own,) = run_policy([setup], [solutions], policy, recipe)
    assert len(own) == 2 and all(r.failure is None for r in own), "the policy must reach both targets here"
    steps = rows(own).shape[0]
    # rollout 1 wanders (actions drowned in noise, clipped); rollout 0 reaches both targets and
    # its wandering sibling stops on that step: it never records more steps than rollout 0
    batch = run_policy([setup] * 2, [solutions] * 2, policy, recipe, seed=1, action_noise=torch.tensor([0.0, 2.0]),
                       groups=[0, 0])
    alone = run_policy([setup] * 2, [solutions] * 2, policy, recipe, seed=1, action_noise=torch.tensor([0.0, 2.0]))
    assert same(batch[0], own)
    assert sum(r.rows.shape[0] for r in batch[1]) <= steps
    assert sum(r.rows.shape[0] for r in alone[1]) > steps  # without the group it wanders on
    (kept,), (k,) = run_policy_rollouts([setup], [solutions], policy, recipe, Rollouts(2, 2.0), seed=1)
    assert k == 0 and same(kept, own)


def test_branch_ranks_order_the_goals_distinct_solutions_by_motion_time(cell):
    setup, solutions, _, _ = cell
    q = setup.start_q
    target = solutions[0]
    assert target.joints.shape[0] >= 2, "the target must have several IK branches here"
    first = goal_joints(setup, target, 0, q)
    second = goal_joints(setup, target, 0, q, rank=1)
    assert float((second - first).abs().max()) > 0.01  # another branch
    assert float(motion_time(q, second[None], setup.velocity)) >= float(motion_time(q, first[None], setup.velocity))
    assert any(torch.allclose(second, s, atol=1e-6) for s in target.joints)
    ranked = [goal_joints(setup, target, 0, q, rank=r) for r in range(64)]
    count = len({tuple(round(v, 4) for v in r.tolist()) for r in ranked})
    assert torch.equal(ranked[count], first)  # counted modulo the distinct solutions


def test_branch_rollouts_aim_at_other_solutions(cell):
    setup, solutions, policy, recipe = cell
    own, other = run_policy([setup] * 2, [solutions] * 2, policy, recipe, ranks=[0, 1])
    (alone,) = run_policy([setup], [solutions], policy, recipe)
    assert same(own, alone) and apart(other, own)
    (kept,), (k,) = run_policy_rollouts([setup], [solutions], policy, recipe, Rollouts(2, 0.0, branches=True))
    assert k in (0, 1)


def test_approach_axes_put_the_tools_direction_first(cell):
    setup, *_ = cell
    axes = approach_axes(setup)
    assert axes.shape == (6, 3)
    # the default tool is a capsule along the flange's z axis, the TCP at its tip: it points +z
    assert torch.allclose(axes[0], setup.tcp[:3, 2], atol=1e-6)
    assert torch.allclose(torch.linalg.norm(axes, dim=1), torch.ones(6))
    assert torch.linalg.matrix_rank(axes) == 3 and axes.unique(dim=0).shape[0] == 6


def test_approach_waypoint_lies_back_along_an_axis_in_the_goals_branch(cell):
    setup, solutions, _, _ = cell
    goal = goal_joints(setup, solutions[0], 0, setup.start_q)
    tcp_goal = setup.targets[0].tcp_base
    axes = approach_axes(setup)
    seen = []
    for choice in range(2):
        ((pose, q),) = approach_waypoints(setup, 0, goal, 0.1, choice)
        back = (tcp_goal[:3, 3] - pose[:3, 3]) / 0.1  # unit vector, the chosen axis in the base frame
        axis = back @ tcp_goal[:3, :3]  # in the TCP frame
        assert any(torch.allclose(axis, a, atol=1e-4) for a in axes)
        assert torch.allclose(pose[:3, :3], tcp_goal[:3, :3])  # the target's orientation
        _, d, a = pose_error(setup.tcp_poses(q[None]), pose[None])
        assert float(d) < 1e-3 and float(a) < 1e-2  # its joints reach it
        assert float((q - goal).abs().max()) < 1.0  # the goal's branch, not another solution
        assert line_free(setup, q, goal)
        seen.append(axis)
    assert not torch.allclose(seen[0], seen[1])  # choice 1: another axis
    assert torch.allclose(seen[0], axes[0], atol=1e-4)  # choice 0: the tool's direction, free here


def test_an_approach_chain_steps_out_along_one_axis_with_free_lines(cell):
    setup, solutions, _, _ = cell
    goal = goal_joints(setup, solutions[0], 0, setup.start_q)
    tcp_goal = setup.targets[0].tcp_base
    chain = approach_waypoints(setup, 0, goal, 0.3)
    assert len(chain) == 3  # 0.3, 0.2, 0.1 m back, outermost first
    back = [float(torch.linalg.norm(tcp_goal[:3, 3] - pose[:3, 3])) for pose, _ in chain]
    assert back == pytest.approx([0.3, 0.2, 0.1], abs=1e-5)
    directions = [(tcp_goal[:3, 3] - pose[:3, 3]) / d for (pose, _), d in zip(chain, back)]
    assert all(torch.allclose(v, directions[0], atol=1e-4) for v in directions)
    joints = [q for _, q in chain] + [goal]
    assert all(line_free(setup, a, b) for a, b in zip(joints, joints[1:]))
    # far beyond the reach the chain stops where a waypoint has no solution
    long = approach_waypoints(setup, 0, goal, 3.0)
    assert 3 <= len(long) < 30
    assert float(torch.linalg.norm(long[0][0][:3, 3])) < 1.5  # the GoFa reaches 0.95 m


def test_approach_rollouts_pass_through_the_approach_pose(cell):
    setup, solutions, policy, recipe = cell
    (direct,) = run_policy([setup], [solutions], policy, recipe)
    (runs,) = run_policy([setup], [solutions], policy, recipe, approach_m=0.1)
    assert all(r.failure is None for r in runs), "the policy must reach both targets through their approaches"
    goal = goal_joints(setup, solutions[0], 0, setup.start_q)
    ((pose, _),) = approach_waypoints(setup, 0, goal, 0.1)
    first = runs[0].rows
    _, d, a = pose_error(setup.tcp_poses(first), pose[None].expand(first.shape[0], 4, 4))
    near = (d <= APPROACH_TOLERANCE[0]) & (a <= APPROACH_TOLERANCE[1])
    assert bool(near[:-1].any()), "the first segment passes its approach pose before the target"
    _, d_direct, _ = pose_error(setup.tcp_poses(direct[0].rows), pose[None].expand(direct[0].rows.shape[0], 4, 4))
    assert float(d_direct.min()) > float(d[near].min())  # the direct run does not come as close to it


def test_setups_sharing_a_runtime_are_one_robot_of_the_env(cell):
    setup, solutions, policy, recipe = cell
    other = dataclasses.replace(setup, robot=copy.copy(setup.robot))  # the same robot, its own runtime object
    env = CellEnv(recipe.env, [setup, setup, other, setup])
    assert [(r.envs.start, r.envs.stop) for r in env.robots] == [(0, 2), (2, 3), (3, 4)]
    assert env.robot_index.tolist() == [0, 0, 1, 2]
    shared = run_policy([setup, setup], [solutions] * 2, policy, recipe)
    apart = run_policy([setup, other], [solutions] * 2, policy, recipe)
    assert same(shared[0], apart[0]) and same(shared[1], apart[1]) and same(shared[0], apart[1])


def test_prebuilt_robots_must_cover_the_envs(cell):
    setup, _, _, recipe = cell
    cfg = copy.deepcopy(recipe.env)
    cfg.robots, cfg.num_envs = [setup.pack.id] * 2, 3
    gap = [dataclasses.replace(setup.robot, envs=slice(0, 1)), dataclasses.replace(setup.robot, envs=slice(2, 3))]
    with pytest.raises(TaskspaceError, match="contiguous slices"):
        ReachEnv(cfg, [setup.pack] * 2, robots=gap)


def test_the_policys_path_does_not_depend_on_the_joint_velocity_limits(tmp_path):
    """The controller makes a path, timed afterwards: a robot with joints ten times slower takes the
    same steps (no per-control-period joint clamp, which would leave the policy short of every step
    it commands), and only its synchronous step times grow."""
    from tscli.robots.registry import discover
    from tscli.simulate.process import load_process
    from tscli.simulate.setup import build_setups, placements

    (tmp_path / "cell.toml").write_text(CELL)
    process = load_process(tmp_path / "cell.toml")
    pack = discover(()).get("gofa5")
    slow = dataclasses.replace(pack, velocity=tuple(v / 10 for v in pack.velocity))
    policy = choose_policy(SHARED_POLICY_DIR, None).policy
    recipe = eval_recipe(policy.recipe_path)
    assert recipe.env.sim2real.limit_joint_velocity  # the policy was trained with the clamp
    (chosen,) = placements(process, None, [pack.id])
    runs = []
    for p in (pack, slow):
        (setup,) = build_setups(process, [p], [chosen], recipe.env)
        (r,) = run_policy([setup], [target_solutions(setup, torch.Generator().manual_seed(0))], policy, recipe)
        assert all(s.failure is None for s in r), f"the policy reaches both targets with {p.velocity} rad/s"
        runs.append(r)
    assert same(runs[0], runs[1])
    env = CellEnv(recipe.env, [setup])
    assert env.ik_dt is None
