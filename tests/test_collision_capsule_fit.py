"""Capsule fitting encloses every vertex (and, split, every face) of random meshes."""

import numpy as np
import pytest
import trimesh

from tscli.collision.capsule_fit import (
    DEFAULT_MARGIN,
    CapsuleFitError,
    capsule_volume,
    fit_capsule,
    fit_capsules,
    min_enclosing_circle,
    point_capsule_distance,
)
from tscli.errors import TaskspaceError


def _random_clouds(rng, n=60):
    for i in range(n):
        kind = i % 4
        count = int(rng.integers(1, 400))
        if kind == 0:  # elongated gaussian
            pts = rng.normal(size=(count, 3)) * rng.uniform(0.005, 0.3, size=3)
        elif kind == 1:  # uniform box
            pts = rng.uniform(-1, 1, size=(count, 3)) * rng.uniform(0.01, 0.2, size=3)
        elif kind == 2:  # sphere-ish shell
            pts = rng.normal(size=(count, 3))
            pts = 0.1 * pts / np.linalg.norm(pts, axis=1, keepdims=True)
        else:  # few points, possibly duplicated
            pts = np.repeat(rng.normal(size=(max(1, count % 4), 3)) * 0.1, 2, axis=0)
        rot = trimesh.transformations.random_rotation_matrix(rng.uniform(size=3))[:3, :3]
        yield pts @ rot.T + rng.normal(size=3)


def test_every_vertex_inside_random_clouds():
    rng = np.random.default_rng(0)
    for pts in _random_clouds(rng):
        cap = fit_capsule(pts)
        assert point_capsule_distance(pts, cap).max() <= -DEFAULT_MARGIN + 1e-9


def test_every_vertex_inside_random_meshes():
    rng = np.random.default_rng(1)
    for i in range(20):
        mesh = trimesh.convex.convex_hull(rng.normal(size=(50, 3)) * rng.uniform(0.01, 0.3, size=3))
        cap = fit_capsule(mesh.vertices)
        assert point_capsule_distance(mesh.vertices, cap).max() <= -DEFAULT_MARGIN + 1e-9
        # faces are convex combinations of the vertices: surface samples are inside too
        samples = trimesh.sample.sample_surface(mesh, 2000, seed=i)[0]
        assert point_capsule_distance(samples, cap).max() <= -DEFAULT_MARGIN + 1e-9


def test_capsule_mesh_is_fitted_tightly():
    mesh = trimesh.creation.capsule(height=0.3, radius=0.05, count=[32, 32])
    pose = trimesh.transformations.random_rotation_matrix(np.array([0.1, 0.5, 0.9]))
    pose[:3, 3] = [0.2, -0.1, 0.4]
    mesh.apply_transform(pose)
    cap = fit_capsule(mesh.vertices)
    assert cap.radius == pytest.approx(0.05 + DEFAULT_MARGIN, abs=1e-6)
    assert np.linalg.norm(np.subtract(cap.p1, cap.p0)) == pytest.approx(0.3, abs=1e-3)
    assert capsule_volume(cap) < 1.05 * mesh.volume


def test_single_point_gives_a_sphere_of_the_margin():
    cap = fit_capsule(np.array([[1.0, 2.0, 3.0]]))
    assert cap.p0 == cap.p1 == (1.0, 2.0, 3.0)
    assert cap.radius == pytest.approx(DEFAULT_MARGIN)


def test_split_encloses_the_surface_and_is_tighter():
    a = trimesh.creation.box([0.4, 0.08, 0.08])
    b = trimesh.creation.box([0.08, 0.08, 0.4])
    b.apply_translation([0.16, 0.0, 0.2])
    shape = trimesh.util.concatenate([a, b])
    single = fit_capsule(shape.vertices)
    caps = fit_capsules(shape.vertices, shape.faces, max_capsules=3)
    assert len(caps) > 1
    assert sum(capsule_volume(c) for c in caps) < 0.75 * capsule_volume(single)
    samples = trimesh.sample.sample_surface(shape, 20000, seed=3)[0]
    inside = np.min(np.stack([point_capsule_distance(samples, c) for c in caps]), axis=0)
    assert inside.max() <= 1e-12


def test_split_of_a_straight_capsule_keeps_one():
    mesh = trimesh.creation.capsule(height=0.3, radius=0.05)
    assert len(fit_capsules(mesh.vertices, mesh.faces)) == 1


def test_min_enclosing_circle_holds_all_points_and_touches_two():
    rng = np.random.default_rng(5)
    for _ in range(20):
        pts = rng.normal(size=(int(rng.integers(2, 300)), 2))
        centre, radius = min_enclosing_circle(pts)
        d = np.linalg.norm(pts - centre, axis=1)
        assert d.max() <= radius + 1e-12
        assert (d > radius - 1e-9).sum() >= 2
        # never worse than the circle around the bounding-box centre
        mid = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        assert radius <= np.linalg.norm(pts - mid, axis=1).max() + 1e-12


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((4, 2)), np.array([[0.0, np.nan, 1.0]])])
def test_bad_vertices_raise(bad):
    with pytest.raises(CapsuleFitError):
        fit_capsule(bad)
    assert issubclass(CapsuleFitError, TaskspaceError)


def test_bad_faces_raise():
    with pytest.raises(CapsuleFitError):
        fit_capsules(np.zeros((3, 3)), np.array([[0, 1, 7]]))


def _inside_samples(mesh: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    """Random points inside a closed mesh (rejection by the winding number)."""
    from tscli.collision.fcl_reference import winding_number

    rng = np.random.default_rng(seed)
    pts = rng.uniform(mesh.bounds[0], mesh.bounds[1], size=(n, 3))
    tri = mesh.vertices[mesh.faces]
    inside = np.concatenate([np.abs(winding_number(pts[i : i + 500], tri)) > 0.5 for i in range(0, n, 500)])
    return pts[inside]


def _dumbbell() -> trimesh.Trimesh:
    """Two 0.12 m cubes joined by a 0.3 m bar of 0.03 m: concave, its hull is a fat slab."""
    ends = [trimesh.creation.box([0.12, 0.12, 0.12]).apply_translation([x, 0, 0]) for x in (-0.21, 0.21)]
    bar = trimesh.creation.box([0.3, 0.03, 0.03])
    return trimesh.util.concatenate(ends + [bar])


def test_slab_pieces_follow_a_concave_part_and_enclose_it():
    from tscli.collision.slabs import hull_volume, slab_pieces

    mesh = _dumbbell()
    pieces = slab_pieces(mesh.vertices, mesh.faces)
    assert len(pieces) > 1
    assert sum(hull_volume(p) for p in pieces) < 0.6 * hull_volume(mesh.vertices)
    samples = np.concatenate([_inside_samples(mesh, 4000, 0), mesh.vertices])
    inside = np.zeros(len(samples), dtype=bool)
    for piece in pieces:
        hull = trimesh.convex.convex_hull(piece)
        inside |= (samples @ hull.face_normals.T - (hull.face_normals * hull.triangles[:, 0]).sum(1)).max(1) <= 1e-9
    assert inside.all()


def test_thin_plate_gets_several_thin_capsules_that_enclose_its_volume():
    plate = trimesh.creation.box([0.5, 0.5, 0.02])
    single = fit_capsule(plate.vertices)
    caps = fit_capsules(plate.vertices, plate.faces)
    assert single.radius > 0.25 and 1 < len(caps) <= 6
    assert max(c.radius for c in caps) < 0.08
    assert sum(capsule_volume(c) for c in caps) < 0.5 * capsule_volume(single)
    samples = np.concatenate([_inside_samples(plate, 3000, 1), plate.vertices])
    assert np.min([point_capsule_distance(samples, c) for c in caps], axis=0).max() <= -DEFAULT_MARGIN + 1e-9


def test_capsules_of_a_concave_part_enclose_its_volume():
    mesh = _dumbbell()
    caps = fit_capsules(mesh.vertices, mesh.faces)
    assert len(caps) > 1
    assert sum(capsule_volume(c) for c in caps) < 0.75 * capsule_volume(fit_capsule(mesh.vertices))
    samples = np.concatenate([_inside_samples(mesh, 4000, 2), mesh.vertices])
    assert np.min([point_capsule_distance(samples, c) for c in caps], axis=0).max() <= -DEFAULT_MARGIN + 1e-9
