"""What a form sends, checked before anything is saved: one clear message per problem.

Profile and script YAML go through the rehab trainer's own parsers and checks (the ones
``handctl validate`` and ``session --check`` use), so the form shows the same ``LINE: message`` a
terminal would, with the line marked. Plain fields (names, counts, days, pain scores) are checked
here. A ``FormError`` names the field; nothing is written until every check has passed.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from controller.errors import UserError
from controller.formats import yamlio
from controller.rehab.limits import HandView, intersect
from controller.rehab.profile import Profile, parse_profile
from controller.rehab.script import MAX_FILE_BYTES, SessionScript, parse_script

if TYPE_CHECKING:
    from controller.model.hand import HandModel

MAX_TEXT = 4000            # a comment or a note
MAX_NAME = 120
CODE_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")


class FormError(UserError):
    """One problem of a form: the field, the message, and the line of a YAML field when known."""

    def __init__(self, field: str, message: str, line: int | None = None) -> None:
        super().__init__(message, None, line)
        self.field = field

    def shown(self) -> str:
        """The message as the form shows it (``line N: ...`` for YAML)."""
        return f"line {self.line}: {self.message}" if self.line is not None else self.message


def _yaml(field: str, text: str, what: str) -> object:
    data = text.encode("utf-8", "replace")
    if len(data) > MAX_FILE_BYTES:
        raise FormError(field, f"the {what} is {len(data) // 1024} KiB; a {what} is at most {MAX_FILE_BYTES // 1024} KiB")
    if not text.strip():
        raise FormError(field, f"the {what} is empty")
    try:
        return yamlio.loads(text, field)
    except UserError as err:
        raise FormError(field, err.message, err.line) from None


def _rethrow(field: str, err: UserError) -> FormError:
    line = err.line if err.file in (None, field) else None
    message = err.message if err.file in (None, field) else str(err)
    return FormError(field, message, line)


def profile_text(text: str, code: str, hand: HandModel, field: str = "profile") -> Profile:
    """A profile typed into the form for patient ``code``: parsed, checked against the hand."""
    data = _yaml(field, text, "profile")
    if not isinstance(data, dict) or "patient" not in data:
        raise FormError(field, "not a patient profile: it needs a top-level 'patient:' line", getattr(data, "line", None))
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        profile = parse_profile(data, field, digest)
        intersect(HandView.of(hand), profile)
    except UserError as err:
        raise _rethrow(field, err) from None
    if profile.name != code:
        raise FormError(field, f"patient must be {code!r}, this patient's code (it links the logs to the patient), "
                               f"got {profile.name!r}", yamlio.line_of(data, "patient"))
    return profile


def script_text(text: str, hand: HandModel, field: str = "script") -> SessionScript:
    """A session script from a form or an upload: parsed and planned on the hand (no profile)."""
    from controller.rehab.gestures import gesture_loader
    from controller.rehab.planner import plan_session

    data = _yaml(field, text, "session script")
    if not isinstance(data, dict) or "blocks" not in data:
        raise FormError(field, "not a session script: it needs a top-level 'blocks:' list", getattr(data, "line", None))
    try:
        script = parse_script(data, field, hashlib.sha256(text.encode("utf-8")).hexdigest())
        plan_session(script, None, HandView.of(hand), 1.0, gesture_loader(hand))
    except UserError as err:
        raise _rethrow(field, err) from None
    return script


def code(value: str, field: str = "code") -> str:
    value = value.strip()
    if not 1 <= len(value) <= 40 or not set(value) <= CODE_CHARS:
        raise FormError(field, "a patient code is 1-40 letters, digits, '_', '-' or '.' (an identifier, not a name: "
                               "it goes into every session log)")
    return value


def text(value: str, field: str, limit: int = MAX_TEXT) -> str:
    value = value.replace("\r\n", "\n").strip()
    if len(value) > limit:
        raise FormError(field, f"at most {limit} characters, got {len(value)}")
    return value


def integer(value: str, field: str, lo: int, hi: int, what: str) -> int:
    try:
        n = int(value.strip())
    except ValueError:
        raise FormError(field, f"{what} must be a whole number from {lo} to {hi}, got {value.strip()[:20]!r}") from None
    if not lo <= n <= hi:
        raise FormError(field, f"{what} must be from {lo} to {hi}, got {n}")
    return n


def optional_pain(value: str, field: str = "pain") -> int | None:
    """A pain score 0-10 (the numeric rating scale), or None when left empty."""
    if not value.strip():
        return None
    return integer(value, field, 0, 10, "pain (0 = none, 10 = worst imaginable)")


def day(value: str, field: str) -> str:
    try:
        return _dt.date.fromisoformat(value.strip()).isoformat()
    except ValueError:
        raise FormError(field, f"a day is written YYYY-MM-DD, got {value.strip()[:20]!r}") from None


@dataclass(frozen=True)
class ItemForm:
    """One prescribed script of a program form."""

    script_id: int
    per_week: int
    from_week: int
    to_week: int
