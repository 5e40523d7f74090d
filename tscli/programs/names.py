"""Program and identifier names each controller accepts."""

from __future__ import annotations

import re


def identifier(name: str, limit: int, upper: bool = False) -> str:
    """Letters, digits and underscores only, starting with a letter, at most `limit` characters."""
    text = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not text or not text[0].isalpha():
        text = "P" + text
    text = text[:limit]
    return text.upper() if upper else text
