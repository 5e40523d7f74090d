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


class RecipeError(TaskspaceError):
    """A training recipe is invalid; the message lists every problem, one line each.

    Attributes:
        problems: the problem lines (file, key, what is wrong, fix), in the order found.
    """

    def __init__(self, message: str, problems: list[str] | None = None) -> None:
        super().__init__(message)
        self.problems = list(problems) if problems is not None else [message]
