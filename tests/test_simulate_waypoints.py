"""Retiming a segment near its rows (`tscli.simulate.runner`): a free segment of the policy (and
the planner) is retimed through its waypoints (`retimed_piece`, `waypoint_rows`): a jittery joint
line is faster through them than through every row and stays within the deviation bound of the
rows; where a retimed path is blocked and the rows are not, the segment is retimed closer to the
rows (`follow_rows`); a step that only passes a joint limit is reported as `joint_limit`."""

from __future__ import annotations

import pytest
import torch

from conftest import cell_setups, polyline_distance
from tscli.simulate.controllers import SegmentRun
from tscli.simulate.runner import (PATH_DEVIATION_M, _Piece, evaluate_runs, follow_rows, retimed_piece, timed_rows,
                                   waypoint_rows)
from tscli.simulate.timing import joint_limits
from tscli.simulate.trajectory import check_path
from tscli.simulate.waypoints import deviation_m, subsample

CELL = '''name = "free"

[[robots]]
id = "gofa5"

[[targets]]
name = "a"
position_m = [0.45, 0.0, 0.40]
quat_xyzw = [1.0, 0.0, 0.0, 0.0]
'''


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    return cell_setups(tmp_path_factory.mktemp("free") / "free.toml", CELL)[1][0]


JOINT, ALONG = 5, 3
"""The joint whose upper limit `riding_limit_rows` rides, and the joint that moves meanwhile."""


def riding_limit_rows(setup) -> torch.Tensor:
    """(21, n) rows from the start: JOINT steeply up to its upper limit, along it while ALONG
    moves, and back down: corners a spline through them overshoots."""
    q0 = setup.start_q.double()
    upper = float(setup.pack.upper[JOINT])
    rows = [q0.clone()]
    for s in torch.linspace(0.2, 1.0, 5, dtype=torch.float64):
        q = q0.clone()
        q[JOINT] = q0[JOINT] + s * (upper - q0[JOINT])
        rows.append(q)
    for s in torch.linspace(0.1, 1.0, 10, dtype=torch.float64):
        q = rows[5].clone()
        q[ALONG] = q0[ALONG] + 0.8 * s
        rows.append(q)
    for s in torch.linspace(0.2, 1.0, 5, dtype=torch.float64):
        q = rows[15].clone()
        q[JOINT] = upper - s * (upper - q0[JOINT])
        rows.append(q)
    return torch.stack(rows).to(setup.start_q.dtype)


def test_a_jittery_joint_line_is_faster_through_its_waypoints_and_stays_within_the_bound(setup):
    q0 = setup.start_q.double()
    q1 = q0 + torch.tensor([0.6, -0.3, 0.4, 0.2, -0.3, 0.5], dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    steps = torch.rand(30, generator=g, dtype=torch.float64) + 0.3  # uneven steps along the line ...
    share = torch.cat([torch.zeros(1, dtype=torch.float64), steps.cumsum(0) / steps.sum()])[:, None]
    rows = q0[None] + share * (q1 - q0)[None]
    noise = torch.randn(rows.shape, generator=g, dtype=torch.float64) * 3e-4  # ... with jitter across it
    noise[0] = noise[-1] = 0.0
    rows = (rows + noise).to(setup.start_q.dtype)
    assert not check_path(setup, rows).collides.any()
    limits = joint_limits(setup.pack)

    full = retimed_piece(setup, rows, limits)
    fast = retimed_piece(setup, rows, limits, waypoints=True)
    assert full.method == "toppra" and fast.method.endswith("-waypoints")
    assert fast.times[-1] < 0.9 * full.times[-1]  # the spline through every jittery row is slow
    assert not fast.check.collides.any()
    torch.testing.assert_close(fast.rows[0], rows[0])
    torch.testing.assert_close(fast.rows[-1], rows[-1])  # the target's row kept

    keep = subsample(rows.double().numpy(), setup.tcp_positions, PATH_DEVIATION_M)
    assert len(keep) < rows.shape[0]
    assert float(deviation_m(rows.double().numpy(), keep, setup.tcp_positions).max()) <= PATH_DEVIATION_M
    # the retimed trajectory's TCP stays within the bound of the rows' TCP path
    row_tcp = setup.tcp_positions(rows.double().numpy())
    traj_tcp = fast.check.tcp[:, :3, 3].double().numpy()
    assert float(polyline_distance(traj_tcp, row_tcp).max()) <= PATH_DEVIATION_M + 1e-4


def test_a_blocked_path_through_the_waypoints_falls_back_to_the_rows(setup):
    j, upper = JOINT, float(setup.pack.upper[JOINT])
    rows = riding_limit_rows(setup)
    assert not check_path(setup, rows).collides.any()
    limits = joint_limits(setup.pack)

    reduced = waypoint_rows(setup, rows)
    assert 2 < reduced.shape[0] < rows.shape[0]
    through = timed_rows(setup, reduced, limits)[0]
    assert check_path(setup, through).collides.any()  # the spline through the corners passes the limit

    piece = retimed_piece(setup, rows, limits, waypoints=True)
    assert piece.method in ("toppra-dense", "ruckig-stops")  # today's path: the rows, followed closer
    assert not piece.check.collides.any()
    assert float(piece.rows[:, j].max()) <= upper + 1e-6
    torch.testing.assert_close(piece.rows[-1], rows[-1])


def test_rows_riding_a_joint_limit_are_followed_without_passing_it(setup):
    rows = riding_limit_rows(setup)
    upper = float(setup.pack.upper[JOINT])
    assert not check_path(setup, rows).collides.any()  # the rows themselves are clean

    limits = joint_limits(setup.pack)
    timed = timed_rows(setup, rows, limits)
    spline = _Piece(*timed, check_path(setup, timed[0]))
    assert spline.method == "toppra"
    assert float(spline.rows[:, JOINT].max()) > upper  # the spline through them overshoots the limit ...
    assert spline.check.collides.any()  # ... and the checker blocks it

    followed = follow_rows(setup, rows, limits, None, spline)
    assert followed.method in ("toppra-dense", "ruckig-stops")
    assert not followed.check.collides.any()
    assert float(followed.rows[:, JOINT].max()) <= upper + 1e-6
    assert followed.times[-1] >= spline.times[-1] * 0.99  # following the rows closer is not faster
    torch.testing.assert_close(followed.rows[-1], rows[-1])


def test_a_step_past_a_joint_limit_is_reported_as_joint_limit_not_collision(setup):
    """The verdict's reason names what blocked: rows that leave the joint limits, no contact."""
    past = setup.start_q.clone()
    past[JOINT] = setup.pack.upper[JOINT] + 0.05
    rows = torch.stack([setup.start_q + (past - setup.start_q) * s for s in (0.5, 1.0)] + [setup.start_q.clone()])
    check = check_path(setup, torch.cat([setup.start_q[None], rows]))
    assert check.past_limits.any() and not check.contacts.any()
    run = SegmentRun(target=0, rows=rows)
    segment = evaluate_runs(setup, [run], 0.0, "joint_path", timing="velocity").summary["segments"][0]
    assert segment["reason"] == "joint_limit"
