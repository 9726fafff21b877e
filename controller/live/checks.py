"""Checking live commands before anything moves: channel names, numbers, ranges, durations.

Every check raises ``ValueError`` naming the channel and what is expected — also for a number no
float can hold (``10**400``), which ``float()`` would raise as ``OverflowError``; a command that
fails one check changes nothing (the whole command is checked before any of it is used). The
ranges are those of ``controller.formats.bounds`` (docs/play.md, "Bounds").
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from numbers import Real
from typing import Any

from controller.formats import bounds
from controller.names import CHANNELS

DEG_LIMIT = bounds.JOINT_DEG.hi      # a joint angle beyond ±this is no posture (the constraints clamp the rest)
MAX_DURATION_S = bounds.TRANSITION_S.hi


def channels_of(hand: Any) -> tuple[str, ...]:
    """The hand's channel names: ``hand.channels`` where the model has them, else the fixed 15."""
    channels = getattr(hand, "channels", None)
    return tuple(channels) if channels else CHANNELS


def number(channel: str, value: object, unit: str) -> float:
    """One finite number for ``channel`` (bools and strings are not numbers, and an integer beyond
    any float is not finite)."""
    x = bounds.finite(value)
    if x is not None:
        return x
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{channel}: {_shown(value)} is not a number (expected {unit})")
    try:
        shown = str(float(value))           # nan, inf
    except OverflowError:
        shown = "an integer beyond any float"
    raise ValueError(f"{channel}: {shown} is not a finite number (expected {unit})")


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def joint_command(values: object, channels: Sequence[str], what: str = "set_pose") -> dict[int, float]:
    """``{channel: degrees}`` → ``{index: degrees}``; ValueError on the first bad entry."""
    return _command(values, channels, what, "degrees", -DEG_LIMIT, DEG_LIMIT)


def u_command(values: object, channels: Sequence[str], what: str = "set_u") -> dict[int, float]:
    """``{channel: u}`` (contraction, 0..1) → ``{index: u}``; ValueError on the first bad entry."""
    return _command(values, channels, what, "a contraction u in 0..1", 0.0, 1.0)


def _command(values: object, channels: Sequence[str], what: str, unit: str, lo: float, hi: float
             ) -> dict[int, float]:
    if not isinstance(values, Mapping):
        raise ValueError(f"{what} takes a mapping {{channel: value}}, got {type(values).__name__}")
    index = {name: i for i, name in enumerate(channels)}
    out: dict[int, float] = {}
    for name, value in values.items():
        if not isinstance(name, str) or name not in index:
            raise ValueError(f"unknown channel {name!r} in {what}; expected names like {channels[0]} "
                             f"({len(channels)} channels)")
        x = number(name, value, unit)
        if not lo <= x <= hi:
            raise ValueError(f"{name}: {x:g} is out of range (expected {unit}, {lo:g}..{hi:g})")
        out[index[name]] = x
    return out


def duration(value: object) -> float | None:
    """None, or a transition time in (0, MAX_DURATION_S] seconds."""
    if value is None:
        return None
    x = number("duration", value, "seconds")
    if not bounds.TRANSITION_S.contains(x):
        raise ValueError(f"duration: {x:g} s is out of range (expected 0 < duration <= {MAX_DURATION_S:g} s)")
    return x


def rate(value: object, name: str = "rate_hz") -> float:
    """A loop rate in (0, 2000] Hz (``bounds.RATE_HZ``)."""
    x = number(name, value, "Hz")
    if not bounds.RATE_HZ.contains(x):
        raise ValueError(f"{name}: {x:g} is out of range (expected 0 < {name} <= {bounds.RATE_HZ.hi:g} Hz)")
    return x
