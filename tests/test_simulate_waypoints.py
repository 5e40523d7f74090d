"""A free segment of the policy (and the planner) is retimed through its waypoints (`tscli.simulate.runner.retimed_piece`,
`waypoint_rows`): a jittery joint line is faster through them than through every row and stays
within the deviation bound of the rows; where the path through the waypoints is blocked and the
rows are not, the segment falls back to the rows (`follow_rows`)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tscli.policy.recipe import eval_recipe
from tscli.policy.source import SHARED_POLICY_DIR, choose_policy
from tscli.robots.registry import discover
from tscli.simulate.process import load_process
from tscli.simulate.runner import PATH_DEVIATION_M, retimed_piece, timed_rows, waypoint_rows
from tscli.simulate.setup import build_setups, placements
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
    cell = tmp_path_factory.mktemp("free") / "free.toml"
    cell.write_text(CELL)
    process = load_process(cell)
    registry = discover(())
    chosen = placements(process, None, list(registry.packs))
    recipe = eval_recipe(choose_policy(SHARED_POLICY_DIR, None).policy.recipe_path)
    return build_setups(process, [registry.get(p.id) for p in chosen], chosen, recipe.env)[0]


def tcp_fn(setup):
    return lambda q: setup.tcp_poses(torch.as_tensor(q, dtype=torch.float32)).double().numpy()[:, :3, 3]


def polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """(P,) distance of each point (P, 3) from the polyline through line (L, 3)."""
    a, b = line[:-1][None], line[1:][None]  # (1, L - 1, 3)
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0.0, 1.0)
    return np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)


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

    keep = subsample(rows.double().numpy(), tcp_fn(setup), PATH_DEVIATION_M)
    assert len(keep) < rows.shape[0]
    assert float(deviation_m(rows.double().numpy(), keep, tcp_fn(setup)).max()) <= PATH_DEVIATION_M
    # the retimed trajectory's TCP stays within the bound of the rows' TCP path
    row_tcp = tcp_fn(setup)(rows.double().numpy())
    traj_tcp = fast.check.tcp[:, :3, 3].double().numpy()
    assert float(polyline_distance(traj_tcp, row_tcp).max()) <= PATH_DEVIATION_M + 1e-4


def test_a_blocked_path_through_the_waypoints_falls_back_to_the_rows(setup):
    q0 = setup.start_q.double()
    j, k = 5, 3  # the last joint rides its upper limit while joint 4 moves: corners a spline overshoots
    upper = float(setup.pack.upper[j])
    rows = [q0.clone()]
    for s in torch.linspace(0.2, 1.0, 5, dtype=torch.float64):
        q = q0.clone()
        q[j] = q0[j] + s * (upper - q0[j])
        rows.append(q)
    for s in torch.linspace(0.1, 1.0, 10, dtype=torch.float64):
        q = rows[5].clone()
        q[k] = q0[k] + 0.8 * s
        rows.append(q)
    for s in torch.linspace(0.2, 1.0, 5, dtype=torch.float64):
        q = rows[15].clone()
        q[j] = upper - s * (upper - q0[j])
        rows.append(q)
    rows = torch.stack(rows).to(setup.start_q.dtype)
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
