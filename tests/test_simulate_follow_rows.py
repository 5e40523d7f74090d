"""A retimed segment whose spline is blocked where the controller's rows are not is retimed
closer to the rows (`tscli.simulate.runner.follow_rows`): rows riding a joint limit, which a cubic
spline through them overshoots, end up clean and within the limits."""

from __future__ import annotations

import torch

from tscli.policy.recipe import eval_recipe
from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
from tscli.robots.registry import discover
from tscli.simulate.process import load_process
from tscli.simulate.runner import _Piece, follow_rows, timed_rows
from tscli.simulate.setup import build_setups, placements
from tscli.simulate.timing import joint_limits
from tscli.simulate.trajectory import check_path

CELL = '''name = "free"

[[robots]]
id = "gofa5"

[[targets]]
name = "a"
position_m = [0.45, 0.0, 0.40]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
'''


def test_rows_riding_a_joint_limit_are_followed_without_passing_it(tmp_path):
    cell = tmp_path / "free.toml"
    cell.write_text(CELL)
    process = load_process(cell)
    registry = discover(())
    chosen = placements(process, None, list(registry.packs))
    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR, None).policy.recipe_path)
    setup = build_setups(process, [registry.get(p.id) for p in chosen], chosen, recipe.env)[0]
    pack = setup.pack
    q0 = setup.start_q.double()
    j, k = 5, 3  # the last joint rides its upper limit while joint 4 moves
    upper = float(pack.upper[j])
    rows = [q0.clone()]
    for s in torch.linspace(0.2, 1.0, 5, dtype=torch.float64):  # up to the limit, steeply
        q = q0.clone()
        q[j] = q0[j] + s * (upper - q0[j])
        rows.append(q)
    for s in torch.linspace(0.1, 1.0, 10, dtype=torch.float64):  # along it
        q = rows[5].clone()
        q[k] = q0[k] + 0.8 * s
        rows.append(q)
    for s in torch.linspace(0.2, 1.0, 5, dtype=torch.float64):  # and back down
        q = rows[15].clone()
        q[j] = upper - s * (upper - q0[j])
        rows.append(q)
    rows = torch.stack(rows).to(setup.start_q.dtype)
    assert not check_path(setup, rows).collides.any()  # the rows themselves are clean

    limits = joint_limits(pack)
    spline = _Piece(*timed_rows(setup, rows, limits), check_path(setup, timed_rows(setup, rows, limits)[0]))
    assert spline.method == "toppra"
    assert float(spline.rows[:, j].max()) > upper  # the spline through them overshoots the limit ...
    assert spline.check.collides.any()  # ... and the checker blocks it

    followed = follow_rows(setup, rows, limits, None, spline)
    assert followed.method in ("toppra-dense", "ruckig-stops")
    assert not followed.check.collides.any()
    assert float(followed.rows[:, j].max()) <= upper + 1e-6
    assert followed.times[-1] >= spline.times[-1] * 0.99  # following the rows closer is not faster
    torch.testing.assert_close(followed.rows[-1], rows[-1])


def test_a_step_past_a_joint_limit_is_reported_as_joint_limit_not_collision(tmp_path):
    """The verdict's reason names what blocked: rows that leave the joint limits, no contact."""
    from tscli.simulate.controllers import SegmentRun
    from tscli.simulate.runner import evaluate_runs

    cell = tmp_path / "free.toml"
    cell.write_text(CELL)
    process = load_process(cell)
    registry = discover(())
    chosen = placements(process, None, list(registry.packs))
    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR, None).policy.recipe_path)
    setup = build_setups(process, [registry.get(p.id) for p in chosen], chosen, recipe.env)[0]
    j = 5
    past = setup.start_q.clone()
    past[j] = setup.pack.upper[j] + 0.05
    rows = torch.stack([setup.start_q + (past - setup.start_q) * s for s in (0.5, 1.0)]
                       + [setup.start_q.clone()])
    run = SegmentRun(target=0, rows=rows)
    check = check_path(setup, torch.cat([setup.start_q[None], rows]))
    assert check.past_limits.any() and not check.contacts.any()
    segment = evaluate_runs(setup, [run], 0.0, "joint_path", timing="velocity").summary["segments"][0]
    assert segment["reason"] == "joint_limit"
