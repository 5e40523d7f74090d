"""The reach environment: valid scenes, a solvable MDP, counted events, determinism."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from tscli.collision.obstacles import SPHERE
from tscli.env.actions import commanded_pose, error_in_action_units, joint_path_step, straight_step
from tscli.env.config import EnvConfig, PhaseConfig
from tscli.env.events import EVENT_KINDS
from tscli.env.reach_env import ReachEnv, split_envs
from tscli.kinematics.rotations import pose_error
from tscli.robots.registry import discover

BUILTINS = ["lrmate200id4s", "crx10ia", "gofa5"]


@pytest.fixture(scope="module")
def registry():
    return discover()


def make_env(registry, observe: tuple[str, ...] = (), joint_path: bool = False, **overrides) -> ReachEnv:
    """An env of EnvConfig(**overrides) with the default terms, plus the observation terms `observe`
    and, with `joint_path`, the joint_path_residual action term."""
    from tscli.env.actions import ResidualParams
    from tscli.env.observations import OBSERVATION_TERMS

    cfg = EnvConfig(num_envs=overrides.pop("num_envs", 24), **overrides)
    for name in observe:
        cfg.observations[name] = OBSERVATION_TERMS[name].params()
    if joint_path:
        cfg.actions = {"joint_path_residual": ResidualParams()}
    cfg.targets.pool_size = 256
    return ReachEnv(cfg, [registry.get(r) for r in cfg.robots])


def scripted_action(env: ReachEnv) -> torch.Tensor:
    """Proportional controller through the env's own action interface (base-frame deltas)."""
    e, _, _ = pose_error(env.tool, env.target)
    max_translation, max_rotation = env.step_scales()
    return error_in_action_units(e, max_translation, max_rotation)


def test_split_envs():
    assert split_envs(25, 3, []) == [8, 8, 9] or sum(split_envs(25, 3, [])) == 25
    assert sum(split_envs(25, 3, [])) == 25
    assert split_envs(10, 2, [3.0, 1.0]) == [8, 2]


def test_vecenv_interface(registry):
    from rsl_rl.env import VecEnv

    from tscli.train.vec_env import RslRlVecEnv

    env = make_env(registry)
    vec = RslRlVecEnv(env)
    obs = vec.get_observations()
    assert isinstance(vec, VecEnv) and isinstance(obs, TensorDict) and obs["policy"].shape[0] == env.num_envs
    assert torch.equal(obs["policy"], env.get_observations()["policy"])
    assert (vec.num_envs, vec.num_actions, vec.max_episode_length) == (env.num_envs, 6, env.max_episode_length)
    obs2, reward, done, extras = vec.step(torch.zeros(env.num_envs, 6))
    assert isinstance(obs2, TensorDict) and obs2["policy"].shape == obs["policy"].shape
    assert reward.shape == done.shape == (env.num_envs,)
    assert extras["time_outs"].dtype == torch.bool and "log" in extras
    assert torch.isfinite(obs2["policy"]).all()
    vec.episode_length_buf = torch.full_like(env.episode_length_buf, 7)  # rsl-rl's random start writes it
    assert (env.episode_length_buf == 7).all()


def test_the_env_eval_and_simulate_import_no_rsl_rl():
    import subprocess
    import sys

    code = ("import sys, tscli.eval.sharded, tscli.simulate.sharded, tscli.simulate.controllers; "
            "print(sorted(m for m in ('rsl_rl', 'tensordict', 'torch._dynamo', 'trimesh', 'pytorch_kinematics') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_reset_scenes_are_valid(registry):
    env = make_env(registry, num_envs=48)
    for robot in env.robots:
        sl, n = robot.envs, robot.kinematics.dof
        # the target is reachable: it is the tool pose of target_q, which is collision-free
        report, tool = robot.check(env.target_q[sl, :n], None)
        assert torch.allclose(tool, env.target[sl], atol=1e-5)
        assert report.feasible.all()
        start_report, start_tool = robot.check(env.q[sl, :n], None)
        assert start_report.feasible.all()
        assert torch.allclose(start_tool, env.tool[sl], atol=1e-5)
        # obstacles are clear of the start and of the target configuration
        obstacles = type(env.obstacles)(*(getattr(env.obstacles, k)[sl] for k in ("kind", "pose", "size", "valid")))
        for q in (env.q[sl, :n], env.target_q[sl, :n]):
            rep, _ = robot.check(q, obstacles)
            assert not rep.obstacle_collision.any() and not rep.tool_collision.any()
            assert (rep.min_obstacle_distance >= env.cfg.obstacles.clearance_m - 1e-4).all()
        d = torch.linalg.norm(env.target[sl, :3, 3] - env.tool[sl, :3, 3], dim=-1)
        assert (d >= env.cfg.targets.min_distance * robot.reach - 1e-6).all()


def test_scripted_controller_solves_every_robot(registry):
    """Proof that the MDP is solvable and the action frame is right (no obstacles: a straight
    line to the target does not avoid them)."""
    cfg_phases = [PhaseConfig("fine", 0.05, 10.0, 10**9)]
    env = make_env(registry, num_envs=60, phases=cfg_phases, episode_length=100)
    env.cfg.obstacles.max_count = 0
    env._reset_envs(torch.ones(env.num_envs, dtype=torch.bool))
    for _ in range(220):
        env.step(scripted_action(env))
    summary = env.metrics.summary()
    for robot_id in BUILTINS:
        s = summary[robot_id]
        assert s["episodes"] >= 100, s
        assert s["success_rate"] >= 0.95, (robot_id, s)


def test_forced_collision_is_counted_and_terminates(registry):
    env = make_env(registry, num_envs=3)
    # put a sphere right on every tool: the next step must report it
    env.obstacles.valid[:] = False
    env.obstacles.valid[:, 0] = True
    env.obstacles.kind[:, 0] = SPHERE
    env.obstacles.size[:, 0] = torch.tensor([0.05, 0.0, 0.0])
    env.obstacles.pose[:, 0] = env.tool
    _, reward, done, _ = env.step(torch.zeros(3, 6))
    tool_col = EVENT_KINDS.index("tool_collision")
    assert done.all()
    assert (env.events_seen.sum() == 0)  # reset after termination
    summary = env.metrics.summary()
    for robot_id in BUILTINS:
        assert summary[robot_id]["collision_rate"] == 1.0
        assert summary[robot_id]["tool_collision_rate"] == 1.0
    assert (reward < 0).all()
    assert tool_col == 2


def test_same_seed_same_actions_same_results(registry):
    a, b = make_env(registry, num_envs=12), make_env(registry, num_envs=12)
    g = torch.Generator().manual_seed(3)
    for _ in range(30):
        act = torch.rand(12, 6, generator=g) * 2 - 1
        oa, ra, da, _ = a.step(act)
        ob, rb, db, _ = b.step(act)
        assert torch.equal(oa["policy"], ob["policy"]) and torch.equal(ra, rb) and torch.equal(da, db)


def test_state_dict_round_trip(registry):
    a = make_env(registry, num_envs=9)
    for _ in range(5):
        a.step(torch.rand(9, 6) * 2 - 1)
    state = a.state_dict()
    b = make_env(registry, num_envs=9)
    b.load_state_dict(state)
    act = torch.rand(9, 6) * 2 - 1
    oa, ra, _, _ = a.step(act)
    ob, rb, _, _ = b.step(act)
    assert torch.equal(oa["policy"], ob["policy"]) and torch.equal(ra, rb)


def test_phase_switch_changes_action_scale(registry):
    phases = [PhaseConfig("coarse", 0.3, 80.0, 24), PhaseConfig("fine", 0.05, 20.0, 10**9)]
    env = make_env(registry, num_envs=12, phases=phases)
    assert env.phase_index == 0
    t0, r0 = env.step_scales()
    env.step(torch.zeros(12, 6))
    env.step(torch.zeros(12, 6))
    assert env.phase_index == 1
    t1, r1 = env.step_scales()
    assert torch.allclose(t0, torch.full_like(t0, 0.3)) and torch.allclose(t1, torch.full_like(t1, 0.05))
    assert math.isclose(r0, math.radians(80)) and math.isclose(r1, math.radians(20))


def test_action_moves_tool_in_base_frame(registry):
    env = make_env(registry, num_envs=3, phases=[PhaseConfig("fine", 0.01, 1.0, 10**9)])
    env.cfg.obstacles.max_count = 0
    before = env.tool[:, :3, 3].clone()
    action = torch.zeros(3, 6)
    action[:, 2] = 1.0  # +z by 1 cm
    env.step(action)
    moved = env.tool[:, :3, 3] - before
    ok = env.events[:, :5].sum(1) == 0
    assert torch.allclose(moved[ok], torch.tensor([0.0, 0.0, 0.01]).expand_as(moved[ok]), atol=1e-3)


def test_dynamic_mode_tracks_ik_under_position_control(registry):
    env = make_env(registry, num_envs=3, mode="dynamic", phases=[PhaseConfig("fine", 0.05, 10.0, 10**9)])
    env.cfg.obstacles.max_count = 0
    env._reset_envs(torch.ones(3, dtype=torch.bool))
    dt = env.cfg.control_period_s
    for _ in range(60):
        q_before = env.q.clone()
        env.step(scripted_action(env))
        for robot in env.robots:
            sl, n = robot.envs, robot.kinematics.dof
            moved = (env.q[sl, :n] - q_before[sl, :n]).abs()
            # position control never exceeds the velocity limits (reset envs excepted)
            fresh = env.episode_length_buf[sl] == 0
            assert (moved[~fresh] <= robot.kinematics.velocity * dt * 1.05 + 1e-4).all()
    summary = env.metrics.summary()
    assert all(summary[r]["success_rate"] > 0.5 for r in BUILTINS), summary


def test_docs_list_every_observation_reward_and_scene_term():
    from pathlib import Path

    from tscli.env.observations import OBSERVATION_TERMS
    from tscli.env.rewards import REWARD_TERMS
    from tscli.env.scenes import SCENE_TERMS

    doc = (Path(__file__).resolve().parents[1] / "docs" / "environment.md").read_text()
    for name in list(OBSERVATION_TERMS) + list(REWARD_TERMS) + list(SCENE_TERMS):
        assert f"| `{name}` |" in doc, name


def test_proximity_penalty_starts_below_its_distance():
    from tscli.env.rewards import ProximityWeight
    from tscli.env.rewards import StepOutcome, proximity

    z = torch.zeros(3)
    s = StepOutcome(z, z, z, z, torch.ones(3), {}, z.bool(), clearance=torch.tensor([0.1, 0.025, -0.01]))
    cfg = ProximityWeight(weight=1.0, distance_m=0.05)
    assert torch.allclose(proximity(s, cfg), torch.tensor([0.0, -0.5, -1.0]))


def test_joint_path_diagnostic_finds_an_obstacle_on_the_way(registry):
    from tscli.collision.obstacles import Obstacles
    from tscli.env.joint_line import joint_path_blocked

    env = make_env(registry, num_envs=3, robots=["crx10ia"])
    robot = env.robots[0]
    start, target = env.q[:, :6].clone(), env.target_q[:, :6].clone()
    middle = (start + target) / 2
    elbow = robot.kinematics.link_poses(middle)[:, 3, :3, 3]  # a frame half-way along the arm
    pose = torch.eye(4).repeat(3, 1, 1, 1)
    pose[:, 0, :3, 3] = elbow
    on_path = Obstacles(kind=torch.full((3, 1), SPHERE), pose=pose, size=torch.tensor([[[0.05, 0, 0]]]).repeat(3, 1, 1),
                        valid=torch.ones(3, 1, dtype=torch.bool))
    assert joint_path_blocked(robot, start, target, on_path).all()
    none = Obstacles(kind=on_path.kind, pose=on_path.pose, size=on_path.size, valid=torch.zeros(3, 1, dtype=torch.bool))
    free = joint_path_blocked(robot, start, target, none)
    assert free.dtype == torch.bool and free.shape == (3,)
    # self collision along the straight joint path is possible but rare between nearby valid poses
    assert not free.all()


def test_direction_probes_see_an_obstacle_on_one_side(registry):
    env = make_env(registry, num_envs=3, robots=["crx10ia"], observe=("direction_probes",))
    env.obstacles.valid[:] = False
    step = 0.05
    # a sphere 4 cm beyond the tool along +x: a 5 cm probe step that way touches it, −x does not
    env.obstacles.valid[:, 0] = True
    env.obstacles.kind[:, 0] = SPHERE
    env.obstacles.size[:, 0] = torch.tensor([0.02, 0.0, 0.0])
    env.obstacles.pose[:, 0] = torch.eye(4)
    env.obstacles.pose[:, 0, :3, 3] = env.tool[:, :3, 3] + torch.tensor([0.06, 0.0, 0.0])
    features = env.observation.get("direction_probes").probes(env.q, env.tool, env.obstacles, torch.full((3,), step))
    assert features.shape == (3, 12)
    blocked, clearance = features[:, :6], features[:, 6:]
    assert (blocked[:, 0] == 1).all() and (blocked[:, 1] == 0).all()
    assert (clearance[:, 0] < clearance[:, 1]).all()
    obs = env._observe()["policy"]
    plain = make_env(registry, num_envs=3, robots=["crx10ia"])
    assert obs.shape[1] == plain.get_observations()["policy"].shape[1] + 12


@pytest.mark.parametrize("robot_id", BUILTINS + ["ur5e", "ur10e"])
def test_scenes_hold_obstacles_on_every_robot(registry, robot_id):
    """Obstacles are placed clear of the body, not rejected for the tool's distance to its own
    arm (a bug that left every UR5e scene empty)."""
    if robot_id not in registry.packs:
        pytest.skip(f"{robot_id} not installed (plugins/taskspace-ur)")
    env = make_env(registry, num_envs=200, robots=[robot_id])
    counts = env.obstacles.valid.sum(dim=1).float()
    expected = (env.cfg.obstacles.min_count + env.cfg.obstacles.max_count) / 2
    assert counts.mean() >= 0.8 * expected, f"{robot_id}: {counts.mean():.2f} obstacles per scene"
    robot = env.robots[0]
    for q in (env.q, env.target_q):
        rep, _ = robot.check(q[:, : robot.kinematics.dof], env.obstacles)
        clearance = rep.obstacle_clearance.masked_fill(~env.obstacles.valid, float("inf"))
        assert (clearance >= env.cfg.obstacles.clearance_m - 1e-4).all()


def test_success_margin_tightens_training_tolerances_and_eval_drops_it(registry):
    from tscli.policy.recipe import robot_env_config
    from tscli.recipe.load import recipe_from_dict

    done = {}
    for margin in (0.0, 0.5):
        env = make_env(registry, num_envs=4, robots=["crx10ia"],
                       phases=[PhaseConfig("fine", 0.03, 6.0, 10**9, success_margin=margin)])
        env.obstacles.valid[:] = False
        # target 0.7 × the position tolerance beyond the tool, same orientation
        env.target = env.tool.clone()
        env.target[:, 0, 3] += 0.7 * env.cfg.pos_tolerance_m
        _, _, d, _ = env.step(torch.zeros(4, 6))
        done[margin] = d
    assert done[0.0].all(), "inside the tolerance: success"
    assert not done[0.5].any(), "outside 0.5 × the tolerance: training goes on"
    phases = [{"name": "fine", "max_translation_m": 0.03, "max_rotation_deg": 6.0, "until_step": 1000},
              {"name": "precise", "max_translation_m": 0.03, "max_rotation_deg": 6.0, "until_step": 2000,
               "success_margin": 0.5}]
    recipe = recipe_from_dict({"phases": phases}, "<test>", [], default_name="t")
    assert recipe.env.phases[1].success_margin == 0.5
    assert all(p.success_margin == 0.0 for p in robot_env_config(recipe, "crx10ia", 4, 0).phases)


def test_action_probes_see_an_obstacle_on_the_last_action_and_on_the_way_to_the_target(registry):
    from tscli.env.probes import ACTION_PROBE_FEATURES

    env = make_env(registry, num_envs=3, robots=["gofa5"], observe=("action_probes",))
    max_translation, max_rotation = env.step_scales()
    step = float(max_translation[0])
    env.obstacles.valid[:] = False
    env.obstacles.valid[:, 0] = True
    env.obstacles.kind[:, 0] = SPHERE
    env.obstacles.size[:, 0] = torch.tensor([0.02, 0.0, 0.0])
    env.obstacles.pose[:, 0] = torch.eye(4)
    # a sphere just beyond one full step along +y: the last action went +x, the target lies along +y
    env.obstacles.pose[:, 0, :3, 3] = env.tool[:, :3, 3] + torch.tensor([0.0, step + 0.01, 0.0])
    env.target = env.tool.clone()
    env.target[:, 1, 3] += 0.5
    last = torch.zeros(3, 6)
    last[:, 0] = 1.0
    features = env.observation.get("action_probes").probes(env.q, env.tool, env.target, last, env.obstacles, max_translation, max_rotation)
    assert features.shape == (3, ACTION_PROBE_FEATURES)
    assert (features[:, 0] == 0).all() and (features[:, 1] == 1).all(), features
    assert (features[:, 3] < features[:, 2]).all()
    env.previous_action = torch.zeros(3, 6)
    env.previous_action[:, 1] = 1.0  # now the last action also heads for the sphere
    obs = env._observe()["policy"]
    plain = make_env(registry, num_envs=3, robots=["gofa5"])
    assert obs.shape[1] == plain.get_observations()["policy"].shape[1] + ACTION_PROBE_FEATURES
    features = env.observation.get("action_probes").probes(env.q, env.tool, env.target, env.previous_action, env.obstacles,
                                 max_translation, max_rotation)
    assert (features[:, :2] == 1).all()


def test_steps_without_progress_count_a_stall_and_reset_on_progress(registry):
    env = make_env(registry, num_envs=4, robots=["crx10ia"], observe=("steps_without_progress",),
                   phases=[PhaseConfig("fine", 0.03, 6.0, 10**9)])
    env.obstacles.valid[:] = False
    plain = make_env(registry, num_envs=4, robots=["crx10ia"], phases=[PhaseConfig("fine", 0.03, 6.0, 10**9)])
    assert env.get_observations()["policy"].shape[1] == plain.get_observations()["policy"].shape[1] + 1
    for k in range(1, 4):
        obs, _, done, _ = env.step(torch.zeros(4, 6))  # standing still is no progress
        assert not done.any()
        assert (env.steps_without_progress == k).all()
        assert torch.allclose(obs["policy"][:, -1], torch.full((4,), k / 20))
    env.step(scripted_action(env))  # a full step at the target is
    assert (env.steps_without_progress == 0).all()


def test_straight_step_moves_along_the_line_and_arrives_in_one_step_when_close():
    error = torch.tensor([[0.30, -0.15, 0.0, 0.0, 0.0, math.radians(12.0)],
                          [0.004, 0.0, -0.002, math.radians(1.0), 0.0, 0.0]])
    max_translation, max_rotation = torch.tensor([0.03, 0.03]), math.radians(6.0)
    step = straight_step(error, max_translation, max_rotation)
    units = torch.cat([error[:, :3] / max_translation[:, None], error[:, 3:] / max_rotation], dim=-1)
    assert step.abs().amax(dim=1)[0] == pytest.approx(1.0)
    # the far step is the error shrunk as a whole (a per-axis clip would give (1, -1, 0, 0, 0, 1))
    assert torch.allclose(step[0], units[0] / 10.0)
    # the near error fits in one step: the step is exactly the error, so the tool lands on the target
    assert torch.allclose(step[1], units[1])


def test_residual_share_is_nothing_in_the_last_step_and_all_from_two_steps_out():
    from tscli.env.actions import residual_share
    max_translation, max_rotation = torch.full((4,), 0.03), math.radians(6.0)
    error = torch.zeros(4, 6)
    error[:, 0] = torch.tensor([0.02, 0.03, 0.045, 0.09])  # 2/3, 1, 1.5 and 3 steps left
    assert torch.allclose(residual_share(error, max_translation, max_rotation, 1.0), torch.tensor([0.0, 0.0, 0.5, 1.0]))
    assert torch.allclose(residual_share(error, max_translation, max_rotation, 0.0), torch.ones(4))
    error[:, 5] = math.radians(18.0)  # the rotation needs 3 steps: it sets the steps left
    assert torch.allclose(residual_share(error, max_translation, max_rotation, 1.0), torch.ones(4))


def test_joint_path_step_moves_the_tool_to_the_pose_of_a_point_on_the_joint_line(registry):
    env = make_env(registry, num_envs=4, robots=["crx10ia"])
    kin = env.ik.kin
    q, goal = env.q.clone(), env.target_q.clone()
    error, _, _ = pose_error(env.tool, env.target)
    far = (torch.full((4,), 0.01), math.radians(2.0))  # small steps: many steps along the line
    steps_needed = torch.cat([error[:, :3] / 0.01, error[:, 3:] / far[1]], dim=1).abs().amax(dim=1).ceil()
    step, via_q = joint_path_step(q, goal, env.tool, error, kin.fk, *far)
    assert torch.allclose(via_q, q + (goal - q) / steps_needed[:, None])
    via = kin.fk(via_q)
    # the commanded pose is the pose of the point 1/k along the joint line, k the whole steps the
    # straight step would need (unless the tool path bulges past one step)
    commanded = commanded_pose(env.tool, step, far[0], far[1])
    clipped = step.abs().amax(dim=1) >= 1.0 - 1e-6
    _, d, a = pose_error(commanded[~clipped], via[~clipped])
    assert (~clipped).any() and (d <= 1e-4).all() and (a <= 1e-3).all()
    # a step large enough for the whole move lands on the goal's pose, the target
    big, via_q = joint_path_step(q, goal, env.tool, error, kin.fk, torch.full((4,), 10.0), math.radians(360.0))
    assert torch.allclose(via_q, goal)
    _, d, a = pose_error(commanded_pose(env.tool, big, torch.full((4,), 10.0), math.radians(360.0)), env.target)
    assert (d <= 1e-4).all() and (a <= 1e-3).all()


def test_goal_joints_are_the_targets_solution_in_the_starts_configuration():
    from tscli.env.goal import GoalJoints
    from tscli.ik.global_ik import GlobalIK
    from tscli.kinematics import Kinematics, MultiRobotKinematics
    from tscli.robots.registry import get_pack
    kins = [Kinematics.from_pack(get_pack(r)) for r in ("crx10ia", "lrmate200id4s")]
    index = torch.tensor([0] * 300 + [1] * 40)
    multi = MultiRobotKinematics(kins, index)
    g = torch.Generator().manual_seed(15)
    start = torch.cat([kins[0].random_q(300, g), kins[1].random_q(40, g)])
    goal = start + math.radians(45.0) * (2 * torch.rand(340, 6, generator=g) - 1)
    goal = torch.cat([kins[0].clamp(goal[:300]), kins[1].clamp(goal[300:])])
    target = multi.fk(goal)
    ids = torch.arange(340)
    found = GoalJoints(multi, [GlobalIK(k) for k in kins]).solve(ids, target, start, torch.Generator().manual_seed(16))
    _, d, a = pose_error(multi.fk(found), target)
    assert (d <= 1e-3).float().mean() >= 0.99 and (a <= 1e-2).float().mean() >= 0.99
    assert ((found >= multi.lower) & (found <= multi.upper)).all()
    # the solution a controller moving from the start would find: the sampled goal, not another branch
    same = ((found[:300] - goal[:300]).abs().amax(dim=1) <= math.radians(1.0)).float().mean()
    first = GlobalIK(kins[0]).solve(target[:300], q_seed=start[:300], generator=torch.Generator().manual_seed(16))
    same_first = ((first.joints - goal[:300]).abs().amax(dim=1) <= math.radians(1.0)).float().mean()
    assert same >= 0.88 and same >= same_first + 0.1, (same, same_first)  # measured 0.93 against 0.73


def test_joint_path_base_goes_to_the_targets_nearest_solution_and_solves_free_scenes(registry):
    phases = [PhaseConfig("fine", 0.05, 10.0, 10**9)]
    env = make_env(registry, num_envs=30, phases=phases, episode_length=100, joint_path=True,
                   robots=["crx10ia"])
    env.cfg.obstacles.max_count = 0
    env._reset_envs(torch.ones(env.num_envs, dtype=torch.bool))
    _, d, a = pose_error(env.ik.kin.fk(env.action.goal_q), env.target)
    assert (d <= 1e-3).all() and (a <= math.radians(0.5)).all()  # the goal joints solve the target
    for _ in range(150):
        env.step(torch.zeros(env.num_envs, 6))
    summary = env.metrics.summary()["crx10ia"]
    assert summary["episodes"] >= 40 and summary["success_rate"] >= 0.97, summary


def test_base_step_observation_is_the_step_a_zero_action_commands(registry):
    """`base_step` shows the joint-path base's next step: the tool pose a zero action commands is
    the current pose moved by it (in action units); without a base it is zeros."""
    phases = [PhaseConfig("fine", 0.05, 10.0, 10**9)]
    plain = make_env(registry, observe=("base_step",), num_envs=8, phases=phases, robots=["crx10ia"])
    assert torch.equal(plain.get_observations()["policy"][:, -6:], torch.zeros(8, 6))
    env = make_env(registry, observe=("base_step",), num_envs=16, phases=phases, joint_path=True,
                   robots=["crx10ia"], episode_length=100)
    env.cfg.obstacles.max_count = 0
    env._reset_envs(torch.ones(env.num_envs, dtype=torch.bool))
    env.step(torch.zeros(env.num_envs, 6))
    for _ in range(3):
        shown = env.get_observations()["policy"][:, -6:].clone()
        tool = env.tool.clone()
        env.step(torch.zeros(env.num_envs, 6))
        e, _, _ = pose_error(tool, env.commanded)
        commanded = error_in_action_units(e, *env.step_scales())
        moving = env.episode_length_buf > 0  # envs that did not finish (and reset) on this step
        assert moving.sum() >= 8
        assert torch.allclose(shown[moving], commanded[moving], atol=2e-3), (shown[moving] - commanded[moving]).abs().max()
        assert (shown[moving].abs().amax(dim=1) > 0.05).all()  # it heads somewhere


def test_wide_fraction_draws_that_share_of_targets_far_from_the_start(registry):
    from tscli.env.config import TargetConfig
    from tscli.env.robot_runtime import RobotRuntime  # noqa: F401  (the env builds it)
    from tscli.env.target_pool import build_pool, draw_episodes

    env = make_env(registry, num_envs=4, robots=["crx10ia"])
    robot = env.robots[0]
    spans = {}
    for fraction in (0.0, 0.5):
        cfg = TargetConfig(pool_size=256, wide_fraction=fraction, wide_joint_offset_deg=150.0)
        g = torch.Generator().manual_seed(3)
        pool = build_pool(robot, cfg, g)
        start_q, _, _, target_q = draw_episodes(robot, pool, 400, cfg, g)
        spans[fraction] = torch.rad2deg((target_q - start_q).abs().amax(dim=1))
    assert (spans[0.0] <= 45.0 + 1e-3).all()
    far = (spans[0.5] > 45.0).float().mean().item()
    assert 0.35 <= far <= 0.55, far  # half are drawn within ±150°, nearly all of those land beyond 45°


def test_base_path_clear_sees_an_obstacle_on_the_joint_line_to_the_goal(registry):
    from tscli.collision.obstacles import Obstacles
    from tscli.env.observations import BasePathClearTerm, LineSamples

    def base_path_clear(e, p):
        return BasePathClearTerm(e, p)(e)

    phases = [PhaseConfig("fine", 0.05, 10.0, 10**9)]
    plain = make_env(registry, num_envs=4, phases=phases, robots=["crx10ia"])
    assert torch.equal(base_path_clear(plain, LineSamples()), torch.zeros(4, 1))
    env = make_env(registry, num_envs=6, phases=phases, joint_path=True, robots=["crx10ia"])
    env.cfg.obstacles.max_count = 0
    env._reset_envs(torch.ones(env.num_envs, dtype=torch.bool))
    robot = env.robots[0]
    free = base_path_clear(env, LineSamples())
    middle = (env.q[:, :6] + env.action.goal_q[:, :6]) / 2
    elbow = robot.kinematics.link_poses(middle)[:, 3, :3, 3]  # the arm passes here half-way along the line
    pose = torch.eye(4).repeat(6, 1, 1, 1)
    pose[:, 0, :3, 3] = elbow
    env.obstacles = Obstacles(kind=torch.full((6, 1), SPHERE), pose=pose, size=torch.tensor([[[0.05, 0, 0]]]).repeat(6, 1, 1),
                              valid=torch.tensor([True, False] * 3)[:, None])
    clear = base_path_clear(env, LineSamples(samples=9))  # an odd count samples the middle itself
    assert (clear[0::2] == 0).all()  # the sphere on the line
    assert torch.equal(clear[1::2], free[1::2])  # no obstacle: as before
    assert free.sum() >= 4  # in an empty scene most lines are clear (self collision on a line is rare)


def test_residual_on_clear_line_charges_the_action_only_where_the_policy_saw_a_clear_line(registry):
    from tscli.collision.obstacles import Obstacles
    from tscli.env.observations import LineSamples
    from tscli.env.rewards import Weight

    phases = [PhaseConfig("fine", 0.05, 10.0, 10**9)]
    env = make_env(registry, num_envs=6, phases=phases, joint_path=True, robots=["crx10ia"],
                   observations={"base_path_clear": LineSamples(samples=9)},
                   rewards={"residual_on_clear_line": Weight(1.0)})
    env.cfg.obstacles.max_count = 0
    env._reset_envs(torch.ones(env.num_envs, dtype=torch.bool))
    robot = env.robots[0]
    middle = (env.q[:, :6] + env.action.goal_q[:, :6]) / 2
    pose = torch.eye(4).repeat(6, 1, 1, 1)
    pose[:, 0, :3, 3] = robot.kinematics.link_poses(middle)[:, 3, :3, 3]
    env.obstacles = Obstacles(kind=torch.full((6, 1), SPHERE), pose=pose,
                              size=torch.tensor([[[0.05, 0, 0]]]).repeat(6, 1, 1),
                              valid=torch.tensor([True, False] * 3)[:, None])
    env._obs = env._observe()
    seen = env.observation.get("base_path_clear").last.clone()
    assert (seen[0::2] == 0).all() and seen[1::2].sum() >= 2
    action = torch.full((6, 6), 0.5)
    action[4:] = 0.0  # a zero action follows the base: never charged
    env.step(action)
    term = env.last_reward_terms["residual_on_clear_line"]
    expected = torch.where(seen > 0, -0.25, 0.0)
    expected[4:] = 0.0
    assert torch.allclose(term, expected)


def test_ik_damping_reaches_the_step_ik_and_the_probes(registry):
    env = make_env(registry, observe=("direction_probes", "action_probes"), num_envs=6, ik_damping=0.01)
    assert env.ik.config.lm.damping_min == 0.01
    probes = [env.observation.get(name).probes for name in ("direction_probes", "action_probes")]
    assert all(p.ik.config.lm.damping_min == 0.01 for p in probes)
    assert make_env(registry, num_envs=6).ik.config.lm.damping_min == 1e-6
