"""The `[tool]` table → the TCP offset and the tool's collision geometry.

`tcp_offset` is the TCP in the tool link frame (targets are TCP poses: tool link pose · offset =
TCP pose). `tool_geometry` gives the capsules the feasibility check uses for the tool:
- capsules written in `[tool]` (tool link frame) as they are;
- a tool mesh enclosed in up to `MAX_TOOL_CAPSULES` capsules (`capsule_fit.fit_capsules`, whose
  union encloses the mesh: conservative);
- without `[tool]`, or with a `[tool]` that gives only the TCP, the caller's default (the env's
  tool capsule, `ToolGeometry.default`).
The default's `link` and `skip_links` are kept in every case.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tscli.collision.capsule_fit import fit_capsules
from tscli.collision.tool import ToolGeometry
from tscli.robots.pack import Capsule
from tscli.simulate.cell import pose_matrix
from tscli.simulate.model import ToolSpec

MAX_TOOL_CAPSULES = 4
"""Most capsules a tool mesh becomes."""


def tcp_offset(spec: ToolSpec | None) -> np.ndarray:
    """The TCP pose in the tool link frame (4, 4) float64; the identity without a `[tool]` table."""
    if spec is None:
        return np.eye(4)
    return pose_matrix(spec.tcp_position_m, spec.tcp_quat_xyzw)


def tool_geometry(spec: ToolSpec | None, default: ToolGeometry) -> ToolGeometry:
    """The tool's collision capsules in the tool link frame (rules in the module docstring).

    Args:
        spec: the process's `[tool]` table, or None.
        default: the geometry used when `spec` gives none (its link and skip_links are kept).
    """
    if spec is None:
        return default
    if spec.capsules is not None:
        capsules = tuple(Capsule(p0=tuple(p0), p1=tuple(p1), radius=float(r)) for p0, p1, r in spec.capsules)
        return replace(default, capsules=capsules)
    if spec.mesh_vertices is not None:
        capsules = fit_capsules(np.asarray(spec.mesh_vertices), spec.mesh_faces, max_capsules=MAX_TOOL_CAPSULES)
        return replace(default, capsules=tuple(capsules))
    return default
