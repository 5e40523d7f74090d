"""Batched distance primitives against dense sampling (float64)."""

import math

import torch

from tscli.collision.geometry import (
    GOLDEN,
    convex_sdf,
    cylinder_core,
    point_segment_distance,
    segment_sdf_lower_bound,
    segment_segment_distance,
)

F64 = torch.float64


def soa(x):
    """(..., 3) → (3, ...): the geometry functions take coordinates first."""
    return x.movedim(-1, 0)


def _samples(a, b, n=2001):
    t = torch.linspace(0, 1, n, dtype=F64)
    return a[:, None] + t[None, :, None] * (b - a)[:, None]


def test_segment_segment_matches_dense_sampling():
    g = torch.Generator().manual_seed(0)
    n = 400
    p0, p1, q0, q1 = (torch.randn(n, 3, generator=g, dtype=F64) * 0.3 for _ in range(4))
    # parallel, degenerate and crossing cases mixed in
    q1[:50] = q0[:50] + (p1[:50] - p0[:50]) * 0.7
    p1[50:80] = p0[50:80]
    q1[60:100] = q0[60:100]
    q0[100:120], q1[100:120] = p0[100:120] - 0.1 * (p1[100:120] - p0[100:120]), p1[100:120]
    d = segment_segment_distance(soa(p0), soa(p1), soa(q0), soa(q1))
    # reference: the point–segment distance (exact) minimised over dense points of p0–p1
    sp = _samples(p0, p1, 4001)
    dense = point_segment_distance(soa(sp), soa(q0[:, None]), soa(q1[:, None])).amin(dim=1)
    length = torch.linalg.vector_norm(p1 - p0, dim=-1)
    assert (d <= dense + 1e-9).all()
    assert (dense - d <= length / 4000 + 1e-9).all()
    assert torch.allclose(d[100:120], torch.zeros(20, dtype=F64), atol=1e-12)


def test_segment_segment_is_symmetric_and_batched_over_any_shape():
    g = torch.Generator().manual_seed(1)
    p0, p1, q0, q1 = (torch.randn(4, 5, 3, generator=g, dtype=F64) for _ in range(4))
    d = segment_segment_distance(soa(p0), soa(p1), soa(q0), soa(q1))
    assert d.shape == (4, 5)
    assert torch.allclose(d, segment_segment_distance(soa(q1), soa(q0), soa(p1), soa(p0)), atol=1e-12)


def test_point_segment_matches_dense_sampling():
    g = torch.Generator().manual_seed(2)
    p, a, b = (torch.randn(300, 3, generator=g, dtype=F64) for _ in range(3))
    b[:20] = a[:20]
    d = point_segment_distance(soa(p), soa(a), soa(b))
    dense = torch.linalg.vector_norm(_samples(a, b, 4001) - p[:, None], dim=-1).amin(dim=1)
    length = torch.linalg.vector_norm(b - a, dim=-1)
    assert (d <= dense + 1e-12).all() and (dense - d <= length / 4000 + 1e-12).all()


def test_box_sdf_inside_outside_and_faces():
    core = torch.tensor([[0.1, 0.2, 0.3]], dtype=F64)
    pts = torch.tensor([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.2, 0.3, 0.0], [0.05, 0.0, 0.0]], dtype=F64)
    d = convex_sdf(soa(pts), soa(core.expand(4, 3)), torch.zeros(4, dtype=F64))
    expected = torch.tensor([-0.1, 0.2, math.hypot(0.1, 0.1), -0.05], dtype=F64)
    assert torch.allclose(d, expected, atol=1e-12)


def test_cylinder_sdf_inside_outside_and_rim():
    core = cylinder_core(torch.tensor([0.1], dtype=F64), torch.tensor([0.2], dtype=F64))  # (3, 1)
    pts = torch.tensor([[0.0, 0.0, 0.0], [0.3, 0.4, 0.0], [0.0, 0.0, 0.5], [0.6, 0.8, 0.6], [0.0, 0.05, 0.1]], dtype=F64)
    d = convex_sdf(soa(pts), core.expand(3, 5), torch.ones(5, dtype=F64))
    expected = torch.tensor([-0.1, 0.4, 0.3, math.hypot(0.9, 0.4), -0.05], dtype=F64)
    assert torch.allclose(d, expected, atol=1e-12)


def test_golden_lower_bound_is_below_and_close_to_the_true_minimum():
    g = torch.Generator().manual_seed(3)
    n = 400
    a = torch.randn(n, 3, generator=g, dtype=F64) * 0.3
    b = torch.randn(n, 3, generator=g, dtype=F64) * 0.3
    size = torch.rand(n, 3, generator=g, dtype=F64) * 0.2 + 0.01
    cyl = (torch.rand(n, generator=g) < 0.5).to(F64)
    core = torch.lerp(soa(size), cylinder_core(size[:, 0], size[:, 2]), cyl)  # (3, n)
    iterations = 16
    lb = segment_sdf_lower_bound(soa(a), soa(b), core, cyl, iterations)
    dense = convex_sdf(soa(_samples(a, b, 5001)), core[:, :, None], cyl[:, None]).amin(dim=1)
    length = torch.linalg.vector_norm(b - a, dim=-1)
    assert (lb <= dense).all()
    # never further below than the guaranteed slack (plus the dense sampling resolution)
    assert (dense - lb <= length * GOLDEN**iterations + length / 5000 + 1e-12).all()
