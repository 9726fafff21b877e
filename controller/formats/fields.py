"""Typed field readers for YAML data, each failing with ``FILE:LINE: message`` (a UserError).

Numbers may be written as YAML numbers or as exact fractions in a string (``"8/11"``), since the
paper states many values as fractions. NaN and infinity are always refused, and so is any number
beyond ``MAX_MAGNITUDE`` (nothing in a hand, gesture or session is that large, and such values
overflow to NaN downstream) or a numeric string longer than ``MAX_NUMBER_TEXT`` characters or with a
four-digit exponent (``Fraction("1e999999999")`` would build that integer exactly).
"""
from __future__ import annotations

import math
import re
from fractions import Fraction
from typing import Any

from controller.errors import UserError
from controller.formats.yamlio import LineDict, LineList, line_of

_MISSING = object()
MAX_MAGNITUDE = 1e9
MAX_NUMBER_TEXT = 64
_BIG_EXPONENT = re.compile(r"[eE]\s*[-+]?\d{4,}")


def _finite(value: Any) -> float | None:
    """The value as a finite float, magnitude not checked; None if it is not a number."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            out = float(value)
        except OverflowError:
            return None
    elif isinstance(value, str):
        text = value.strip()
        if len(text) > MAX_NUMBER_TEXT or _BIG_EXPONENT.search(text):
            return None
        try:
            out = float(Fraction(text))
        except (ValueError, ZeroDivisionError, OverflowError):
            return None
    else:
        return None
    return out if math.isfinite(out) else None


def to_number(value: Any) -> float | None:
    """A finite float within ±MAX_MAGNITUDE from an int, float or ``"a/b"`` string; None if it is not one."""
    out = _finite(value)
    return out if out is not None and abs(out) <= MAX_MAGNITUDE else None


def too_large(value: Any) -> bool:
    """Whether ``value`` is a number refused only for its magnitude (for a precise message)."""
    out = _finite(value)
    return out is not None and abs(out) > MAX_MAGNITUDE


Key = str | int     # a YAML mapping's key: a name, or a number (a servo id)


class Fields:
    """Reads the fields of one YAML mapping, naming the file and line in every error."""

    def __init__(self, data: Any, source: str, what: str = "mapping") -> None:
        if not isinstance(data, dict):
            raise UserError(f"expected a {what} (key: value pairs), got {type(data).__name__}", source,
                            getattr(data, "line", None))
        self.data: LineDict = data  # type: ignore[assignment]
        self.source = source
        self.what = what

    def line(self, key: Any = None) -> int | None:
        return line_of(self.data, key) if key is not None else getattr(self.data, "line", None)

    def error(self, message: str, key: Any = None) -> UserError:
        return UserError(message, self.source, self.line(key))

    def has(self, key: Key) -> bool:
        return key in self.data

    def reject_unknown(self, allowed: set[str] | frozenset[str] | tuple[str, ...]) -> None:
        for key in self.data:
            if key not in allowed:
                names = ", ".join(sorted(allowed))
                raise self.error(f"unknown field {key!r} in {self.what}; expected one of: {names}", key)

    def raw(self, key: Key, default: Any = _MISSING) -> Any:
        if key not in self.data:
            if default is _MISSING:
                raise self.error(f"missing required field {key!r} in {self.what}")
            return default
        return self.data[key]

    def number(self, key: Key, default: Any = _MISSING, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False) -> float:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        out = to_number(value)
        if out is None:
            if too_large(value):
                raise self.error(f"{key} = {_finite(value):g} is beyond any sane value (at most "
                                 f"±{MAX_MAGNITUDE:g}{f', expected <= {hi:g}' if hi is not None else ''})", key)
            if isinstance(value, float):  # nan / inf
                raise self.error(f"{key} must be a finite number, got {value!r}", key)
            raise self.error(f"{key} must be a number (or a fraction like \"8/11\"), got {value!r}", key)
        if lo is not None and (out < lo or (lo_open and out == lo)):
            rel = ">" if lo_open else ">="
            raise self.error(f"{key} must be {rel} {lo:g}, got {out:g}", key)
        if hi is not None and out > hi:
            raise self.error(f"{key} must be <= {hi:g}, got {out:g}", key)
        return out

    def integer(self, key: Key, default: Any = _MISSING, lo: int | None = None, hi: int | None = None) -> int:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"{key} must be an integer, got {value!r}", key)
        if abs(value) > MAX_MAGNITUDE:
            raise self.error(f"{key} = {value:.3g} is beyond any sane value (at most ±{MAX_MAGNITUDE:g})", key)
        if lo is not None and value < lo:
            raise self.error(f"{key} must be >= {lo}, got {value}", key)
        if hi is not None and value > hi:
            raise self.error(f"{key} must be <= {hi}, got {value}", key)
        return value

    def string(self, key: Key, default: Any = _MISSING, choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, str):
            raise self.error(f"{key} must be a string, got {value!r}", key)
        if choices is not None and value not in choices:
            raise self.error(f"{key} must be one of {', '.join(choices)}; got {value!r}", key)
        return value

    def boolean(self, key: Key, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, bool):
            raise self.error(f"{key} must be true or false, got {value!r}", key)
        return value

    def mapping(self, key: Key, default: Any = _MISSING, what: str | None = None) -> Fields:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, dict):
            raise self.error(f"{key} must be a mapping (key: value pairs)", key)
        return Fields(value, self.source, what or str(key))

    def sequence(self, key: Key, default: Any = _MISSING) -> LineList:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, list):
            raise self.error(f"{key} must be a list", key)
        return value  # type: ignore[return-value]
