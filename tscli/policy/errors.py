"""The error of policy loading: a missing or damaged run folder, checkpoint, export or run recipe."""

from tscli.errors import TaskspaceError


class PolicyError(TaskspaceError):
    """A policy cannot be loaded (missing file, size mismatch, bad checkpoint, damaged run recipe)."""
