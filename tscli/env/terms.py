"""What every MDP term kind shares: parameter dataclasses that check themselves.

A term's parameters are a dataclass filled from its recipe table (`[rewards.proximity]`,
`[observations.nearest_obstacles]`, ...): the recipe loader reports unknown keys (with a
did-you-mean among the dataclass's fields) and wrong types, then calls the instance's
`problems()`, if it has one, for its ranges: a list of (key, what is wrong, fix).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class NoParams:
    """A term without parameters (its recipe table is empty)."""


def term_problems(params: object) -> list[tuple[str, str, str]]:
    """The (key, message, fix) range problems a term's parameters report (none if it checks nothing)."""
    check = getattr(params, "problems", None)
    return list(check()) if callable(check) else []
