"""Which movable joints move each link: read from the URDF's joint tree (the one URDF parser)."""

from __future__ import annotations

from pathlib import Path

from tscli.errors import PackError
from tscli.kinematics.urdf import parse_urdf


def movable_ancestry(urdf: Path, base_link: str, links: list[str]) -> dict[str, tuple[str, ...]]:
    """Link → movable joints (every type but fixed) between `base_link` and the link, base first.

    Raises PackError when the URDF does not parse or a link is not below `base_link`.
    """
    model = parse_urdf(urdf)
    out = {}
    for link in links:
        chain: list[str] = []
        node = link
        while node != base_link:
            joint = model.parent_joint.get(node)
            if joint is None:
                raise PackError(f"{urdf}: link {link!r} is not below base link {base_link!r}")
            node = joint.parent
            if joint.movable:
                chain.append(joint.name)
        out[link] = tuple(reversed(chain))
    return out
