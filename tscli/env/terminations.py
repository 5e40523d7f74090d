"""Termination terms: what ends an episode besides success and the time-out (both always on).

A term is a function `term(step, params) -> (B,) bool` of the step's `StepOutcome`; a recipe lists
the ones it uses as `[terminations.<name>]` tables. Each feasibility event (`EVENT_KINDS`) is a
term of its own name. `register_termination_term` adds one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import torch

from tscli.env.events import EVENT_KINDS
from tscli.env.rewards import StepOutcome
from tscli.env.terms import NoParams


def _event(kind: str) -> Callable[[StepOutcome, NoParams], torch.Tensor]:
    def ends(s: StepOutcome, p: NoParams) -> torch.Tensor:
        return s.events[kind]

    ends.__name__ = kind
    ends.__doc__ = f"The step had a {kind.replace('_', ' ')} event."
    return ends


@dataclass(frozen=True)
class TerminationTerm:
    """A registered term: `fn(step, params) -> (B,) bool` and its parameter dataclass."""

    fn: Callable[[StepOutcome, Any], torch.Tensor]
    params: type = NoParams


TERMINATION_TERMS: dict[str, TerminationTerm] = {kind: TerminationTerm(_event(kind)) for kind in EVENT_KINDS}
"""Term name → term."""

def register_termination_term(name: str, fn: Callable[[StepOutcome, Any], torch.Tensor],
                              params: type = NoParams) -> None:
    """Add a term; a recipe then lists it as `[terminations.<name>]`. ValueError if the name is taken."""
    if name in TERMINATION_TERMS:
        raise ValueError(f"termination term {name!r} exists already")
    TERMINATION_TERMS[name] = TerminationTerm(fn, params)


def terminated(s: StepOutcome, terminations: dict[str, Any]) -> torch.Tensor:
    """(B,) bool: success, or any listed term."""
    out = s.success.clone()
    for name, params in terminations.items():
        out |= TERMINATION_TERMS[name].fn(s, params)
    return out
