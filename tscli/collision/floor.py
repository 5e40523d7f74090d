"""Which collision links can reach the floor.

A link that no movable joint moves (the base and links fixed to it) stands on the floor and is
never checked against it. Neither is a link whose height does not depend on the joints (only
joints about vertical axes, or horizontal slides, between it and the base: the shoulder housing
turned by J1 of most arms) when its mesh stays above the floor: its lowest point is the same in
every configuration, so the check could only ever fail through the capsules' slack around the
mesh. Such a link whose mesh does reach below the floor stays checked (it always violates).
"""

from __future__ import annotations

import numpy as np
import torch

from tscli.errors import PackError
from tscli.robots.pack import RobotPack

HEIGHT_SAMPLES = 16
"""Random configurations used to tell whether a link's height depends on the joints."""
HEIGHT_TOL = 1e-9
"""Largest change (m, and of the rotation's z row) for a link's height to count as constant."""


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
    """The links among `links` whose height is the same in every configuration and whose mesh
    lies wholly above `floor_z` (base frame, m)."""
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
        if np.abs(z_row - z_row[0]).max() > HEIGHT_TOL:
            continue
        try:
            vertices = np.asarray(trimesh.load(meshes[name], force="mesh").vertices, dtype=np.float64)
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise PackError(f"{meshes[name]}: cannot load collision mesh: {exc}") from None
        if len(vertices) and float((vertices @ z_row[0, :3] + z_row[0, 3]).min()) >= floor_z:
            out.append(name)
    return out
