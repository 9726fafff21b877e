"""LeRobot's feature names for a handctl hand, and actions checked before anything moves.

A joint is the feature ``"<channel>.pos"`` (``"index.mcp.pos"``), a float in degrees, for every
channel of the hand config; with servo feedback on, each servo adds ``"servo<id>.load"`` (signed
fraction of rated torque) and ``"servo<id>.temperature"`` (°C), NaN where the servo did not report.
An action names some or all of the joints; every entry is checked before any is used.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from numbers import Real
from typing import Any

POS = ".pos"


def joint_key(channel: str) -> str:
    return channel + POS


def joint_features(channels: Sequence[str]) -> dict[str, type]:
    return {joint_key(ch): float for ch in channels}


def servo_features(ids: Sequence[int]) -> dict[str, type]:
    out: dict[str, type] = {}
    for sid in ids:
        out[f"servo{sid}.load"] = float
        out[f"servo{sid}.temperature"] = float
    return out


def as_number(value: object) -> float | None:
    """``value`` as a float if it is one number (a Python, numpy or 0-d torch scalar), else None.
    Bools and strings are not numbers."""
    if isinstance(value, (bool, str, bytes)):
        return None
    if isinstance(value, Real):
        return float(value)
    item = getattr(value, "item", None)      # numpy and torch 0-d scalars (a dataset's replayed action)
    if callable(item) and getattr(value, "ndim", None) == 0:
        try:
            x = item()
        except (TypeError, ValueError, RuntimeError):
            return None
        if isinstance(x, bool) or not isinstance(x, Real):
            return None
        return float(x)
    return None


class ActionError(ValueError):
    """An action LeRobot handed over that cannot be sent: one line naming the key."""


def parse_action(action: object, channels: Sequence[str], what: str) -> dict[int, float]:
    """``{"<channel>.pos": degrees}`` → ``{channel index: degrees}``; ``ActionError`` (a
    ``ValueError``, LeRobot's error for a bad value) naming the first bad key, before anything is used."""
    if not isinstance(action, Mapping):
        raise ActionError(f"{what}: an action is a dict {{'<channel>.pos': degrees}}, got {type(action).__name__}")
    index = {joint_key(ch): i for i, ch in enumerate(channels)}
    out: dict[int, float] = {}
    for key, value in action.items():
        if not isinstance(key, str) or key not in index:
            raise ActionError(f"{what}: unknown action key {key!r}; this hand's keys are '<channel>.pos' "
                              f"for its {len(channels)} channels, such as {joint_key(channels[0])!r}")
        x = as_number(value)
        if x is None:
            raise ActionError(f"{what}: {key!r}: {_shown(value)} is not a number (expected degrees)")
        if not math.isfinite(x):
            raise ActionError(f"{what}: {key!r}: {x} is not a finite number (expected degrees)")
        out[index[key]] = x
    return out


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
