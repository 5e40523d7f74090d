"""Errors of the collision model."""

from tscli.errors import TaskspaceError


class CollisionModelError(TaskspaceError):
    """The pack, link names or tool do not fit together."""
