"""One problem found in a recipe, and how a list of them becomes one `RecipeError`."""

from __future__ import annotations

from dataclasses import dataclass

from tscli.errors import RecipeError


@dataclass(frozen=True)
class Problem:
    """A single thing wrong with a recipe.

    Attributes:
        key: dotted key path as written in the recipe ("ppo.learning_rate", "phases[1].until_step").
        message: what is wrong ("= -0.001 must be > 0").
        fix: what to write instead ("set a positive learning rate, e.g. 3e-4").
    """

    key: str
    message: str
    fix: str

    def line(self, source: str, origin: str = "") -> str:
        """The one-line report: file (and the `--set` it came from), key, problem, fix."""
        where = f"{source} ({origin})" if origin else source
        return f"{where}: {self.key}: {self.message}; fix: {self.fix}"


def is_under(key: str, prefix: str) -> bool:
    """Whether `key` is `prefix` or a key inside it ("phases[1].name" is under "phases")."""
    return key == prefix or key.startswith(prefix + ".") or key.startswith(prefix + "[")


def raise_problems(problems: list[Problem], source: str, origins: dict[str, str] | None = None) -> None:
    """Raise one RecipeError listing every problem, one line each; do nothing if there are none.

    Args:
        problems: problems in the order they were found.
        source: the recipe file, as shown to the user.
        origins: `--set` key path → the `--set` argument that wrote it, to mark overridden keys.
    """
    if not problems:
        return
    origins = origins or {}
    lines = []
    for problem in problems:
        origin = next((f"--set {arg}" for path, arg in origins.items()
                       if is_under(problem.key, path) or is_under(path, problem.key)), "")
        lines.append(problem.line(source, origin))
    count = f"{len(lines)} problem" + ("s" if len(lines) > 1 else "")
    raise RecipeError(f"invalid recipe {source} ({count}):\n" + "\n".join(lines), lines)
