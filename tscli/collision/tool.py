"""The tool (end-effector) collision geometry: capsules fixed to the tool link."""

from __future__ import annotations

from dataclasses import dataclass

from tscli.robots.pack import Capsule

DEFAULT_TOOL_LENGTH = 0.05
DEFAULT_TOOL_RADIUS = 0.025


@dataclass(frozen=True)
class ToolGeometry:
    """Capsules of the tool, in the frame of `link` (the pack's tool link when None).

    Attributes:
        capsules: the tool's exact geometry (the FCL reference uses the same capsules).
        link: frame the capsules are expressed in; None means `pack.tool_link`.
        skip_links: robot links never checked against the tool; None means the rule of
            `CollisionModel.from_pack` (links moved by all but at most one of the tool's joints).
    """

    capsules: tuple[Capsule, ...]
    link: str | None = None
    skip_links: tuple[str, ...] | None = None

    @staticmethod
    def default(length: float = DEFAULT_TOOL_LENGTH, radius: float = DEFAULT_TOOL_RADIUS) -> "ToolGeometry":
        """A capsule along the tool link's +z: segment from 0 to `length`, `radius` (m)."""
        return ToolGeometry(capsules=(Capsule(p0=(0.0, 0.0, 0.0), p1=(0.0, 0.0, length), radius=radius),))

    @staticmethod
    def none() -> "ToolGeometry":
        """No tool: the tool checks report no collision."""
        return ToolGeometry(capsules=())
