"""Flags that several commands share, defined once so that each means the same everywhere."""
from __future__ import annotations

from typing import Any

IGNORE_MISSING_HELP = "skip the channels the hand does not have (default: one error naming the channel)"


def add_ignore_missing(p: Any) -> None:
    """``--ignore-missing``: a gesture's tracks for channels the hand lacks are dropped with a
    warning instead of failing (docs/hands.md); for every gesture the command loads, a
    sequence's steps and a session's gesture blocks too."""
    p.add_argument("--ignore-missing", action="store_true", help=IGNORE_MISSING_HELP)
