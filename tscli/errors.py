"""Errors that the CLI turns into one-line messages and a non-zero exit code."""


class TaskspaceError(Exception):
    """Base class of every error raised on bad user input or broken data.

    The message is meant to be shown to the user as it is: it names the file, the field
    and the fix where there is one.
    """


class PackError(TaskspaceError):
    """A robot pack is broken (missing file, bad field, inconsistent data)."""


class RegistryError(TaskspaceError):
    """Packs cannot be listed or found (duplicate ids, unknown id)."""
