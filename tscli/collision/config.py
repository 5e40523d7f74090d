"""Settings of the feasibility check (workspace, floor, tolerances, search accuracy)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FeasibilityConfig:
    """What counts as infeasible, and how hard to search.

    Attributes:
        workspace_lo, workspace_hi: axis-aligned box (base frame, m) the tool link origin must
            stay inside; None disables the workspace check.
        floor_z: height of the floor (base frame, m); no moving link and no tool capsule may
            reach below it. None disables the floor check.
        joint_limit_tol: a joint further than this outside [lower, upper] (rad) is a violation.
        ik_position_tol, ik_angle_tol: IK residuals above these (m, rad) are an IK failure.
        golden_iterations: golden-section iterations of the capsule-vs-box/cylinder search;
            the conservative slack is segment length * 0.618**iterations (16 → 0.46 mm per metre).
        distance_cutoff: capsule–obstacle pairs whose cheap lower bound (obstacle centre to
            segment, minus capsule and bounding radii) exceeds this (m) skip the exact search;
            distances below the cutoff are exact (up to the search slack, from below), larger
            ones are lower bounds. Collision flags do not depend on it.
        margin: extra clearance (m); a distance below `margin` counts as a collision.
    """

    workspace_lo: tuple[float, float, float] | None = None
    workspace_hi: tuple[float, float, float] | None = None
    floor_z: float | None = 0.0
    joint_limit_tol: float = 1e-6
    ik_position_tol: float = 1e-4
    ik_angle_tol: float = 1e-3
    golden_iterations: int = 16
    distance_cutoff: float = 0.05
    margin: float = 0.0
