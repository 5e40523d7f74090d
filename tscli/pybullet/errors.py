"""Errors of the PyBullet side."""

from tscli.errors import TaskspaceError


class SimError(TaskspaceError):
    """A PyBullet world cannot be built or is used wrongly (bad slot, shape, URDF)."""
