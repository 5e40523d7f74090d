"""Mesh helpers shared by the pack generators (built-in packs, the UR plugin)."""

from __future__ import annotations

import numpy as np
import trimesh


def capsule_mesh(p0, p1, radius: float) -> trimesh.Trimesh:
    """A triangulated capsule (vertices on the capsule surface) from p0 to p1."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=radius)
        mesh.apply_translation(p0)
        return mesh
    mesh = trimesh.creation.capsule(height=length, radius=radius, count=[12, 16])
    rotation = trimesh.geometry.align_vectors([0, 0, 1], axis / length)
    rotation[:3, 3] = (p0 + p1) / 2
    mesh.apply_transform(rotation)
    return mesh
