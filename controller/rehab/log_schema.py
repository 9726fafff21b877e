"""The checks a read applies to each session-log event, derived from the event TypedDicts
(``rehab/events.py``).

A log is a file anyone can edit; an event whose fields are not what ``SessionLog`` writes (``"rep":
"x"``, a list where a mapping belongs) is refused as one ``FILE:LINE`` line here, so no reader meets
it later as a TypeError. Fields an event type does not declare are not checked; event kinds not
listed are kept as they are.
"""
from __future__ import annotations

import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Union

from controller.errors import UserError
from controller.rehab.events import EVENT_TYPES

Check = Callable[[Any], bool]


@dataclass(frozen=True)
class FieldSpec:
    check: Check
    expected: str
    required: bool = False


def _is_int(v: Any) -> bool:
    return v.__class__ is int or (isinstance(v, int) and not isinstance(v, bool))


def _is_num(v: Any) -> bool:
    cls = v.__class__        # JSON gives exact floats and ints: those first, without a call (a log has millions)
    if cls is float:
        return v - v == 0.0                # false for inf and nan
    if cls is int:
        return True
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _num_or_null(v: Any) -> bool:
    return v is None or _is_num(v)


_SCALARS: dict[Any, tuple[Check, str]] = {
    int: (_is_int, "an integer"),
    float: (_is_num, "a number"),
    str: (lambda v: isinstance(v, str), "a string"),
    bool: (lambda v: isinstance(v, bool), "true or false"),
    type(None): (lambda v: v is None, "null"),
}


def _check_of(hint: Any) -> tuple[Check, str]:
    """A check for a value of type ``hint`` as JSON gives it (tuples are lists) and how to name it."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Annotated:
        check, _ = _check_of(args[0])
        text, *length = hint.__metadata__
        if length:
            n = int(length[0])
            return (lambda v: check(v) and len(v) == n), str(text)
        return check, str(text)
    if hint == float | None:
        return _num_or_null, "a number"
    if hint in _SCALARS:
        return _SCALARS[hint]
    if origin in (Union, types.UnionType):
        parts = [(_check_of(a), a) for a in args]
        checks = [check for (check, _), _ in parts]
        named = [what for (_, what), a in parts if a is not type(None)]
        return (lambda v: any(c(v) for c in checks)), " or ".join(named)
    if origin is list:
        item, what = _check_of(args[0])
        return (lambda v: isinstance(v, list) and all(map(item, v))), "a list of " + what.removeprefix("a ") + "s"
    if origin is dict:
        value, what = _check_of(args[1])
        return (lambda v: isinstance(v, dict) and all(map(value, v.values()))), f"a mapping of {what}s"
    if typing.is_typeddict(hint):
        fields = {k: _check_of(h)[0] for k, h in typing.get_type_hints(hint, include_extras=True).items()}
        needed: frozenset[str] = hint.__required_keys__

        def mapping(v: Any) -> bool:
            return isinstance(v, dict) and all(c(v[k]) if k in v else k not in needed for k, c in fields.items())

        return mapping, f"a mapping {{{', '.join(k for k in fields if k in needed)}}}"
    raise TypeError(f"no check for {hint!r}")   # a new field type in events.py: teach this function


def _schema_of(event_type: type) -> dict[str, FieldSpec]:
    required: frozenset[str] = getattr(event_type, "__required_keys__", frozenset())
    specs = {}
    for key, hint in typing.get_type_hints(event_type, include_extras=True).items():
        if key == "event":
            continue
        check, expected = _check_of(hint)
        specs[key] = FieldSpec(check, expected, key in required)
    return specs


SCHEMA: dict[str, dict[str, FieldSpec]] = {kind.value: _schema_of(t) for kind, t in EVENT_TYPES.items()}


def check_event(event: dict[str, Any], source: str, line: int) -> None:
    """Refuse an event whose known fields do not have the types the writer gives them."""
    kind = event.get("event")
    if not isinstance(kind, str):
        raise UserError(f"the 'event' field must be a string, got {kind!r}"[:200], source, line)
    for key, spec in SCHEMA.get(kind, {}).items():
        if key not in event:
            if spec.required:
                raise UserError(f"{kind} event has no {key!r} field", source, line)
            continue
        if not spec.check(event[key]):
            shown = repr(event[key])
            shown = shown if len(shown) <= 40 else shown[:37] + "..."
            raise UserError(f"{kind} event: {key} must be {spec.expected}, got {shown}", source, line)
