"""Errors of evaluation: a policy that does not fit the env, an incomplete run folder, a refused overwrite."""

from tscli.errors import TaskspaceError


class EvalError(TaskspaceError):
    """A policy cannot be loaded or evaluated (missing file, size mismatch, bad checkpoint)."""
