"""Which movable joints move each link: read from the URDF's joint tree."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from tscli.errors import PackError

MOVABLE = ("revolute", "continuous", "prismatic", "floating", "planar")


def movable_ancestry(urdf: Path, base_link: str, links: list[str]) -> dict[str, tuple[str, ...]]:
    """Link → movable joints between `base_link` and the link, base first.

    Raises PackError when the URDF does not parse or a link is not below `base_link`.
    """
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError) as exc:
        raise PackError(f"{urdf}: cannot read the joint tree: {exc}") from None
    parent_of: dict[str, tuple[str, str, str]] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        parent_of[child.get("link", "")] = (parent.get("link", ""), joint.get("name", ""), joint.get("type", ""))
    out = {}
    for link in links:
        chain: list[str] = []
        node = link
        seen = set()
        while node != base_link:
            if node not in parent_of or node in seen:
                raise PackError(f"{urdf}: link {link!r} is not below base link {base_link!r}")
            seen.add(node)
            node, joint, kind = parent_of[node]
            if kind in MOVABLE:
                chain.append(joint)
        out[link] = tuple(reversed(chain))
    return out
