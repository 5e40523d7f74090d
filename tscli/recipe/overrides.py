"""`--set key.path=value` overrides, applied to the parsed TOML before validation.

The value is read as a TOML value (`1e-3`, `true`, `["crx10ia"]`, `{name = "fine", ...}`); a bare
word such as `myrun` or `cuda:0` is taken as a string. Key paths use the recipe's spelling
("ppo.learning_rate", "env.obstacles.max_count", "phases[1].max_rotation_deg" or "phases.1...").
Unknown keys are left for validation to report, so they get the same did-you-mean.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from typing import Any

from tscli.errors import RecipeError

_KEY_TOKEN = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_BARE_WORD = re.compile(r"^[A-Za-z_./~][A-Za-z0-9_.:/~\-]*$")
_TOML_WORDS = {"true", "false", "inf", "nan"}


@dataclass(frozen=True)
class Override:
    """One parsed `--set`.

    Attributes:
        arg: the argument as given ("ppo.learning_rate=1e-3").
        tokens: key path as table keys (str) and list indices (int).
        value: the parsed TOML value.
    """

    arg: str
    tokens: tuple[str | int, ...]
    value: Any

    @property
    def path(self) -> str:
        """Canonical key path ("phases[1].until_step")."""
        out = ""
        for token in self.tokens:
            out += f"[{token}]" if isinstance(token, int) else (f".{token}" if out else token)
        return out


def _bad(arg: str, why: str, fix: str) -> RecipeError:
    line = f"--set {arg}: {why}; fix: {fix}"
    return RecipeError(line, [line])


def parse_override(arg: str) -> Override:
    """Parse one `KEY=VALUE`; raise RecipeError naming the argument and the fix if it is malformed."""
    if "=" not in arg:
        raise _bad(arg, "expected KEY=VALUE", "write it as --set table.key=value, e.g. --set ppo.learning_rate=3e-4")
    key, text = (part.strip() for part in arg.split("=", 1))
    if not key:
        raise _bad(arg, "the key is empty", "name a key before '=', e.g. --set env.num_envs=256")
    tokens: list[str | int] = []
    for part in key.split("."):
        if part.isdigit() and tokens:
            tokens.append(int(part))
            continue
        match = _KEY_TOKEN.match(part)
        if not match:
            raise _bad(arg, f"'{key}' is not a key path",
                       "use dotted names with optional [index], e.g. env.obstacles.max_count or phases[1].until_step")
        tokens.append(match.group(1))
        tokens.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group(2)))
    if text == "":
        raise _bad(arg, "the value is empty", 'give a TOML value, e.g. 3, 1e-3, true, "text" or ["a", "b"]')
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as exc:
        if _BARE_WORD.match(text) and text.lower() not in _TOML_WORDS:
            value = text
        else:
            raise _bad(arg, f"'{text}' is not a TOML value ({exc})",
                       'quote strings and use TOML syntax for lists, e.g. env.robots=["crx10ia"]') from None
    return Override(arg, tuple(tokens), value)


def apply_overrides(raw: dict[str, Any], overrides: list[Override]) -> dict[str, str]:
    """Write overrides into a parsed recipe in place, creating missing tables on the way.

    Returns:
        canonical key path → the `--set` argument, to mark problems that an override caused.

    Raises:
        RecipeError: a path goes through a value that is not a table, or indexes past a list.
    """
    origins: dict[str, str] = {}
    for override in overrides:
        node: Any = raw
        walked = ""
        for depth, token in enumerate(override.tokens):
            last = depth == len(override.tokens) - 1
            here = f"{walked}[{token}]" if isinstance(token, int) else (f"{walked}.{token}" if walked else token)
            if isinstance(token, int):
                if not isinstance(node, list):
                    raise _bad(override.arg, f"'{walked}' is not a list", f"drop the index [{token}]")
                if token >= len(node):
                    raise _bad(override.arg, f"'{walked}' has {len(node)} entries, index {token} is out of range",
                               f"use an index below {len(node)}, or set the whole list: --set '{walked}=[...]'")
                if last:
                    node[token] = override.value
                else:
                    node = node[token]
            else:
                if not isinstance(node, dict):
                    raise _bad(override.arg, f"'{walked}' is a value, not a table",
                               f"set '{walked}' itself, e.g. --set {walked}=...")
                if last:
                    node[token] = override.value
                else:
                    node = node.setdefault(token, {} if isinstance(override.tokens[depth + 1], str) else [])
            walked = here
        origins[override.path] = override.arg
    return origins
