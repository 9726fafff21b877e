"""Flags that several commands share, defined once so that each means the same everywhere."""
from __future__ import annotations

import math
from typing import Any

from controller.errors import UserError
from controller.formats.bounds import Bound

IGNORE_MISSING_HELP = "skip the channels the hand does not have (default: one error naming the channel)"


def add_ignore_missing(p: Any) -> None:
    """``--ignore-missing``: a gesture's tracks for channels the hand lacks are dropped with a
    warning instead of failing (docs/hands.md); for every gesture the command loads, a
    sequence's steps and a session's gesture blocks too."""
    p.add_argument("--ignore-missing", action="store_true", help=IGNORE_MISSING_HELP)


def bounded(value: float | None, bound: Bound, flag: str, unit: str = "") -> float | None:
    """A numeric flag's value within its stated maximum (``controller.formats.bounds``; None, the
    flag not given, stays None), else the one line of a bad flag (UserError: exit 1)."""
    if value is None:
        return None
    if not (math.isfinite(value) and bound.contains(value)):
        rel = "<" if bound.lo_open else "<="
        raise UserError(f"{flag} must be within {bound.lo:g} {rel} {flag} <= {bound.hi:g}{unit}, got {value:g}")
    return value
