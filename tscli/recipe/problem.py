"""How a recipe's problems (`tscli.toml_reader.Problem`) become one `RecipeError`."""

from __future__ import annotations

from tscli.errors import RecipeError
from tscli.toml_reader import Problem


def is_under(key: str, prefix: str) -> bool:
    """Whether `key` is `prefix` or a key inside it ("phases[1].name" is under "phases")."""
    return key == prefix or key.startswith(prefix + ".") or key.startswith(prefix + "[")


def file_of(key: str, files: dict[str, str], default: str) -> str:
    """The file that wrote `key`: that of the most specific path in `files` (key path → file) that
    `key` is under, or `default` (the recipe named on the command line) where none is."""
    paths = [path for path in files if is_under(key, path)]
    return files[max(paths, key=len)] if paths else default


def raise_problems(problems: list[Problem], source: str, origins: dict[str, str] | None = None,
                   files: dict[str, str] | None = None) -> None:
    """Raise one RecipeError listing every problem, one line each; do nothing if there are none.

    Args:
        problems: problems in the order they were found.
        source: the recipe file, as shown to the user.
        origins: `--set` key path → the `--set` argument that wrote it, to mark overridden keys.
        files: key path → the file of an `extends` chain that wrote it (`recipe_key_files`); a
            problem of such a key names that file instead of `source`.
    """
    if not problems:
        return
    origins = origins or {}
    lines = []
    for problem in problems:
        origin = next((f"--set {arg}" for path, arg in origins.items()
                       if is_under(problem.key, path) or is_under(path, problem.key)), "")
        where = source if origin else file_of(problem.key, files or {}, source)
        lines.append(problem.line(where, origin))
    count = f"{len(lines)} problem" + ("s" if len(lines) > 1 else "")
    raise RecipeError(f"invalid recipe {source} ({count}):\n" + "\n".join(lines), lines)
