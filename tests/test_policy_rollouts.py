"""The policy's seeded rollouts (`tscli.simulate.cell_env.Rollouts`): rollout 0 is the policy's
own run; the others add seeded action noise and so take other paths; a problem's rollouts stop
once one of them has reached its targets; the rollout kept is decided from the controller's own
step verdicts."""

from __future__ import annotations

import pytest
import torch

from conftest import cell_setups
from tscli.policy.recipe import eval_recipe
from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
from tscli.simulate.cell_env import Rollouts, run_policy, run_policy_rollouts
from tscli.simulate.targets import goal_joints, motion_time, target_solutions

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
