"""The planner controller's core (`tscli.simulate.planner`): OMPL RRT-Connect with a batched
validity check, the final re-check, time parameterization and the robot feasibility adapter."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("ompl")

from tscli.collision.obstacles import Box, Obstacles  # noqa: E402
from tscli.simulate.planner import (PlannedPath, PlannerConfig, PlannerError, densify,  # noqa: E402
                                    edge_states, feasibility_checker, path_states, plan_joint_path,
                                    time_parameterize)

LO, HI = -np.ones(2), np.ones(2)
START, GOAL = np.array([-0.5, 0.0]), np.array([0.5, 0.0])


def wall_with_gap(q: np.ndarray) -> np.ndarray:
    """A wall |x| < 0.05 across the square with a gap 0.5 < y < 0.7: (M, 2) → (M,) valid."""
    q = np.asarray(q)
    return ~((np.abs(q[:, 0]) < 0.05) & ~((q[:, 1] > 0.5) & (q[:, 1] < 0.7)))


def solid_wall(q: np.ndarray) -> np.ndarray:
    return ~(np.abs(np.asarray(q)[:, 0]) < 0.05)


def test_edge_states_step_at_most_the_resolution_with_both_ends():
    s = edge_states(np.array([0.0, 0.0]), np.array([0.1, -0.035]), 0.01)
    assert s.shape == (11, 2)
    assert np.array_equal(s[0], [0.0, 0.0]) and np.allclose(s[-1], [0.1, -0.035])
    assert np.abs(np.diff(s, axis=0)).max() <= 0.01 + 1e-12
    assert edge_states(np.zeros(2), np.array([0.0101, 0.0]), 0.01).shape == (3, 2)


def test_edge_states_are_the_same_states_in_both_directions():
    a, b = np.array([0.3, -0.2, 0.7]), np.array([-0.1, 0.45, 0.2])
    assert np.array_equal(edge_states(a, b, 0.013), edge_states(b, a, 0.013)[::-1])


def test_the_final_check_refuses_a_simplified_path_that_fails_it(monkeypatch):
    """Where the simplified path fails the caller's check the raw one is returned; where both
    fail, no path ("invalid_path")."""
    import tscli.simulate.planner as planner

    through_wall = np.array([START, [0.0, 0.2], GOAL])
    through_gap = np.array([START, [0.0, 0.6], GOAL])
    monkeypatch.setattr(planner, "_solve", lambda *a, **k: [through_wall, through_gap])
    r = plan_joint_path(wall_with_gap, LO, HI, START, GOAL[None])
    assert r.status == "exact" and np.array_equal(r.waypoints, through_gap)
    monkeypatch.setattr(planner, "_solve", lambda *a, **k: [through_wall, through_wall.copy()])
    r = plan_joint_path(wall_with_gap, LO, HI, START, GOAL[None])
    assert r.status == "invalid_path" and r.waypoints is None


def test_rrt_connect_finds_the_gap_when_the_straight_line_is_blocked():
    assert not wall_with_gap(edge_states(START, GOAL, 0.01)).all()  # the joint line hits the wall
    r = plan_joint_path(wall_with_gap, LO, HI, START, GOAL[None], PlannerConfig(seed=3))
    assert r.status == "exact" and r.goal_index == 0
    assert np.array_equal(r.waypoints[0], START) and np.array_equal(r.waypoints[-1], GOAL)
    assert r.waypoints.shape[0] >= 3
    fine = path_states(r.waypoints, 0.001)
    assert wall_with_gap(fine).all()  # every state along the path, 10x finer than planned
    crossing = fine[np.abs(fine[:, 0]) < 0.05]
    assert len(crossing) and ((crossing[:, 1] > 0.5) & (crossing[:, 1] < 0.7)).all()  # through the gap
    assert r.states_checked > 0 and r.check_calls > 0 and r.planning_time_s > 0
    assert np.all(r.waypoints >= LO) and np.all(r.waypoints <= HI)


def test_the_same_seed_gives_the_same_path_and_another_seed_may_differ():
    runs = [plan_joint_path(wall_with_gap, LO, HI, START, GOAL[None], PlannerConfig(seed=s)) for s in (5, 5, 6)]
    assert all(r.status == "exact" for r in runs)
    assert np.array_equal(runs[0].waypoints, runs[1].waypoints)
    assert runs[0].states_checked == runs[1].states_checked


def test_a_free_straight_line_is_the_path_without_planning():
    r = plan_joint_path(wall_with_gap, LO, HI, np.array([-0.5, 0.6]), np.array([[0.5, 0.6]]))
    assert r.status == "exact" and r.waypoints.shape == (2, 2) and r.check_calls == 3  # start, goals, line


def test_invalid_start_and_invalid_goals_are_reported():
    inside_wall = np.array([0.0, 0.0])
    r = plan_joint_path(wall_with_gap, LO, HI, inside_wall, GOAL[None])
    assert r == PlannedPath(None, "invalid_start", r.planning_time_s, 1, None, 1)
    r = plan_joint_path(wall_with_gap, LO, HI, np.array([-1.5, 0.0]), GOAL[None])  # outside the bounds
    assert r.status == "invalid_start" and r.states_checked == 0
    r = plan_joint_path(wall_with_gap, LO, HI, START, np.array([[0.0, 0.0], [2.0, 0.0]]))  # in the wall, out
    assert r.status == "invalid_goal" and r.waypoints is None


def test_several_goals_the_path_ends_at_a_valid_one():
    goals = np.array([[0.0, 0.0], [0.5, 0.3], [0.6, -0.2]])  # the first is inside the wall
    r = plan_joint_path(wall_with_gap, LO, HI, START, goals, PlannerConfig(seed=1))
    assert r.status == "exact" and r.goal_index in (1, 2)
    assert np.array_equal(r.waypoints[-1], goals[r.goal_index])
    assert wall_with_gap(path_states(r.waypoints, 0.001)).all()


def test_no_path_within_the_budget_is_a_timeout():
    r = plan_joint_path(solid_wall, LO, HI, START, GOAL[None], PlannerConfig(time_budget_s=0.05))
    assert r.status == "timeout" and r.waypoints is None and r.goal_index is None
    assert 0.05 <= r.planning_time_s < 1.0


def test_malformed_input_is_refused():
    with pytest.raises(PlannerError, match="goals"):
        plan_joint_path(wall_with_gap, LO, HI, START, np.zeros((1, 3)))
    with pytest.raises(PlannerError, match="finite"):
        plan_joint_path(wall_with_gap, np.array([-np.inf, -1.0]), HI, START, GOAL[None])
    with pytest.raises(PlannerError, match="resolution_rad"):
        plan_joint_path(wall_with_gap, LO, HI, START, GOAL[None], PlannerConfig(resolution_rad=0.0))
    with pytest.raises(PlannerError, match="one bool per row"):
        plan_joint_path(lambda q: np.ones(1, dtype=bool), LO, HI, START, np.stack([GOAL, -GOAL]))


def test_time_parameterize_and_densify_on_a_hand_example():
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, 2.0]])
    velocity = np.array([1.0, 2.0])
    # edge 1: joint 0 is the slower (1 rad at 1 rad/s = 1 s vs 0.25 s); edge 2: joint 1 (1.5 / 2 = 0.75 s)
    assert np.allclose(time_parameterize(waypoints, velocity), [0.0, 1.0, 1.75])
    q = densify(waypoints, velocity, 0.5)  # t = 0, 0.5, 1.0, 1.5, 1.75
    assert np.allclose(q, [[0, 0], [0.5, 0.25], [1.0, 0.5], [1.0, 1.5], [1.0, 2.0]])
    assert (np.abs(np.diff(q, axis=0)) / velocity).max() <= 0.5 + 1e-12  # within the limits per period
    assert densify(waypoints[:1], velocity, 0.5).shape == (1, 2)
    with pytest.raises(PlannerError, match="velocity"):
        time_parameterize(waypoints, np.array([1.0, 0.0]))
    with pytest.raises(PlannerError, match="control_period_s"):
        densify(waypoints, velocity, 0.0)


def test_a_plan_prints_nothing_at_all():
    """OMPL's log and nanobind's reference-leak report at exit must not reach users."""
    code = ("import numpy as np\n"
            "from tscli.simulate.planner import plan_joint_path, PlannerConfig\n"
            "wall = lambda q: ~((np.abs(q[:, 0]) < 0.05) & ~((q[:, 1] > 0.5) & (q[:, 1] < 0.7)))\n"
            "r = plan_joint_path(wall, -np.ones(2), np.ones(2), np.array([-0.5, 0.0]), np.array([[0.5, 0.0]]))\n"
            "assert r.status == 'exact'\n"
            "r = plan_joint_path(lambda q: ~(np.abs(q[:, 0]) < 0.05), -np.ones(2), np.ones(2),\n"
            "                    np.array([-0.5, 0.0]), np.array([[0.5, 0.0]]), PlannerConfig(time_budget_s=0.05))\n"
            "assert r.status == 'timeout'\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout == "" and out.stderr == "", out.stderr[-2000:]


# ------------------------------------------------------------------ a real robot

@pytest.fixture(scope="module")
def crx():
    from tscli.env.config import EnvConfig
    from tscli.env.robot_runtime import RobotRuntime
    from tscli.robots.registry import get_pack

    pack = get_pack("crx10ia")
    return pack, RobotRuntime.build(pack, slice(0, 1), EnvConfig(num_envs=1))


def test_feasibility_checker_is_no_collision_no_floor_no_joint_limit(crx):
    pack, robot = crx
    home = np.array(pack.home)
    box_at_tool = Obstacles.from_specs([[Box((0.55, -0.15, 0.55), (0.1, 0.1, 0.1))]])
    assert feasibility_checker(robot, None)(home[None]).tolist() == [True]
    assert feasibility_checker(robot, box_at_tool)(home[None]).tolist() == [False]
    free = feasibility_checker(robot, Obstacles.empty(1))
    below_floor = home + np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.0])  # the tool at z < 0
    # forearm into the upper arm (on the meshes; at J3 = 4.3 only the capsules touch)
    folded = np.array([-2.59, -0.19, 4.38, -0.41, 0.1, -0.41])
    beyond = home.copy()
    beyond[0] = pack.upper[0] + 0.1
    assert free(np.stack([home, below_floor, folded, beyond])).tolist() == [True, False, False, False]
    q = robot.kinematics.random_q(256, torch.Generator().manual_seed(0))
    report, _ = robot.check(q, None, exact=True)  # the two-level verdict: contacts decided on the meshes
    expected = ~(report.collision | report.floor_violation | report.joint_limit_violation)
    assert np.array_equal(free(q.double().numpy()), expected.numpy()) and 0 < expected.sum() < 256
    fast, _ = robot.check(q, None)
    assert (fast.collision & ~report.collision).any()  # capsule false alarms the verdict clears


def test_crx10ia_plans_around_a_box_on_the_joint_line(crx):
    pack, robot = crx
    box = Obstacles.from_specs([[Box((0.55, -0.15, 0.55), (0.1, 0.1, 0.1))]])
    is_valid = feasibility_checker(robot, box)
    lo, hi = (t.double().numpy() for t in robot.kinematics.sampling_bounds())
    start, goal = np.array(pack.home), np.array(pack.home)
    start[0], goal[0] = 1.0, -1.0  # J1 swings the tool through the box
    assert is_valid(np.stack([start, goal])).all() and not is_valid(edge_states(start, goal, 0.01)).all()
    r = plan_joint_path(is_valid, lo, hi, start, goal[None], PlannerConfig(seed=0))
    assert r.status == "exact"
    assert np.array_equal(r.waypoints[0], start) and np.array_equal(r.waypoints[-1], goal)
    fine = path_states(r.waypoints, 0.001)  # 10x finer than the planner's resolution
    report, _ = robot.check(torch.as_tensor(fine, dtype=torch.float32), box.expand(len(fine)))
    assert not report.collision.any() and not report.floor_violation.any()
    assert not report.joint_limit_violation.any()
    velocity = np.array(pack.velocity)
    assert time_parameterize(r.waypoints, velocity)[-1] >= 2.0 / velocity[0]  # at least the J1 swing
