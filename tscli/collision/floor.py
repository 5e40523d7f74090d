"""Which collision links can reach the floor.

A link that no movable joint moves (the base and links fixed to it) stands on the floor and is
never checked against it. Neither is a link whose height does not depend on the joints (only
joints about vertical axes, or horizontal slides, between it and the base: the shoulder housing
turned by J1 of most arms) when its mesh stays above the floor: its lowest point is the same in
every configuration, so the check could only ever fail through the capsules' slack around the
mesh. Such a link whose mesh does reach below the floor stays checked (it always violates).

"Does not depend" is measured on the mesh, in metres: no vertex's height changes by more than
`HEIGHT_TOL` over the sampled configurations. A URDF that writes a right angle to 4 or 5
decimals (`rpy="1.5708 0 0"`) tilts a vertical axis by a few microradians, which moves the
housing's points by well under a micrometre; such a link counts as constant-height, and its
mesh must clear the floor by `HEIGHT_TOL` (which covers the drift between the samples).
"""

from __future__ import annotations

import numpy as np
import torch

from tscli.errors import PackError
from tscli.robots.pack import RobotPack

HEIGHT_SAMPLES = 16
"""Random configurations used to tell whether a link's height depends on the joints."""
HEIGHT_TOL = 1e-4
"""Largest change (m) of any mesh vertex's height over the samples for a link to count as
constant-height (0.1 mm: far below a capsule's slack around its mesh, far above the drift from
a right angle rounded to 4 decimals, 4e-6 rad, at a metre from the axis)."""


def floor_links(pack: RobotPack, moved: dict[str, tuple[str, ...]], floor_z: float | None,
                margin: float = 0.0) -> tuple[str, ...]:
    """The collision links (pack order) that the floor check tests for a floor at `floor_z` (m).

    Args:
        pack: the robot.
        moved: link -> the movable joints between the base and the link (`movable_ancestry`).
        floor_z: the floor height in the base frame; None gives every moved link.
        margin: the check's clearance margin (m); a constant-height mesh must clear floor_z + margin.
    """
    moving = [link.link for link in pack.links if moved[link.link]]
    if floor_z is None or not moving:
        return tuple(moving)
    clear = set(constant_height_clearance(pack, moving, floor_z + margin))
    return tuple(name for name in moving if name not in clear)


def constant_height_clearance(pack: RobotPack, links: list[str], floor_z: float) -> list[str]:
    """The links among `links` whose mesh heights change by at most `HEIGHT_TOL` over the sampled
    configurations and whose mesh lies at least `HEIGHT_TOL` above `floor_z` (base frame, m)."""
    import trimesh

    from tscli.kinematics.kinematics import Kinematics

    fk = Kinematics.from_pack(pack, dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    lo, hi = torch.tensor(pack.lower, dtype=torch.float64), torch.tensor(pack.upper, dtype=torch.float64)
    q = torch.cat([torch.tensor([pack.home], dtype=torch.float64),
                   lo + (hi - lo) * torch.rand(HEIGHT_SAMPLES, pack.dof, generator=g, dtype=torch.float64)])
    poses = fk.link_poses(q).numpy()  # (S, L, 4, 4)
    index = {name: i for i, name in enumerate(fk.link_names)}
    meshes = {link.link: link.mesh for link in pack.links}
    out = []
    for name in links:
        z_row = poses[:, index[name], 2, :]  # (S, 4): the height of a link-frame point is z_row . (p, 1)
        try:
            vertices = np.asarray(trimesh.load(meshes[name], force="mesh").vertices, dtype=np.float64)
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise PackError(f"{meshes[name]}: cannot load collision mesh: {exc}") from None
        if not len(vertices):
            continue
        heights = vertices @ z_row[:, :3].T + z_row[:, 3]  # (V, S)
        if float(np.ptp(heights, axis=1).max()) > HEIGHT_TOL:
            continue
        if float(heights.min()) >= floor_z + HEIGHT_TOL:
            out.append(name)
    return out
