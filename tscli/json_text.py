"""JSON helpers: NaN/inf to null, and text that stays readable (lists of numbers on one line)."""

from __future__ import annotations

import json
import math
import re

_FLAT_LIST = re.compile(r"\[\s*((?:[-+0-9.eE]+|true|false|null)(?:\s*,\s*(?:[-+0-9.eE]+|true|false|null))*)\s*\]")


def dumps(doc) -> str:
    """`json.dumps(doc, indent=1)` with every innermost list of scalars joined onto one line."""
    text = json.dumps(doc, indent=1, allow_nan=False)
    previous = None
    while previous != text:  # lists of lists collapse from the inside out
        previous = text
        text = _FLAT_LIST.sub(lambda m: "[" + ",".join(v.strip() for v in m.group(1).split(",")) + "]", text)
    return text + "\n"


def finite_or_none(x):
    """JSON has no NaN: NaN/inf → None, recursively."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_none(v) for v in x]
    return x
