"""Validation of rehab files for `handctl validate` and `handctl session --check`.

``validate_file(path)`` checks one session script or patient profile on its own (against the default
hand, or ``hand``): every format error, with ``FILE:LINE``, and for a script everything its plan
needs (gesture files, a ROM that leaves no room on some joint). ``pair_notices(script, profile)``
says what a profile will do to a script — "block 'fist' asks index.pip up to 100° but profile
post-surgery allows 70°; they will be limited to 70°" — as ``Notice``s (a ``UserError`` subclass with
``severity = "note"``): the script still runs, limited. ``check_paths(paths)`` does both for every
session × profile pair among the paths, the way ``handctl validate SCRIPT PROFILE`` can report them.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from controller.errors import UserError
from controller.formats.yamlio import load_file
from controller.rehab.limits import HandView, intersect
from controller.rehab.planner import Notice, plan_session
from controller.rehab.profile import load_profile
from controller.rehab.script import MAX_FILE_BYTES, load_script

if TYPE_CHECKING:
    from controller.model.hand import HandModel


def _hand(hand: HandModel | str | None) -> HandModel:
    """The hand to validate against: the given model, or one loaded from a path (None: the default hand)."""
    if hand is None or isinstance(hand, str):
        from controller.model.handfile import load_hand_arg

        return load_hand_arg(hand)
    return hand


def kind_of(path: str) -> str | None:
    """"session", "profile" or None, from the file's top-level keys."""
    data = load_file(path, MAX_FILE_BYTES)
    if isinstance(data, dict):
        if "blocks" in data:
            return "session"
        if "patient" in data or "rom" in data:
            return "profile"
    return None


def validate_file(path: str, hand: HandModel | None = None) -> list[UserError]:
    """Every problem of one session script or profile file (empty: valid)."""
    try:
        kind = kind_of(path)
        if kind == "session":
            from controller.rehab.gestures import gesture_loader

            model = _hand(hand)
            plan_session(load_script(path), None, HandView.of(model), 1.0, gesture_loader(model))
        elif kind == "profile":
            profile = load_profile(path)
            intersect(HandView.of(_hand(hand)), profile)
        else:
            return [UserError("not a rehab file: a session script has a top-level 'blocks:' list, a patient "
                              "profile a 'patient:' key", path, 1)]
    except UserError as err:
        if err.file is None:
            err.file = path
        return [err]
    return []


def pair_notices(script_path: str, profile_path: str, hand: HandModel | None = None) -> list[Notice]:
    """What ``profile`` will change in ``script`` (limits, speeds, the hand's constraints, the timer)."""
    from controller.rehab.gestures import gesture_loader

    model = _hand(hand)
    plan = plan_session(load_script(script_path), load_profile(profile_path), HandView.of(model), 1.0,
                        gesture_loader(model))
    return list(plan.notices)


def check_paths(paths: Sequence[str], hand: HandModel | None = None) -> list[UserError]:
    """Problems of each rehab file alone, then the notices of every session × profile pair."""
    out: list[UserError] = []
    sessions: list[str] = []
    profiles: list[str] = []
    model = _hand(hand)
    for path in paths:
        problems = validate_file(path, model)
        out.extend(problems)
        if not problems:
            kind = kind_of(path)
            (sessions if kind == "session" else profiles).append(path)
    for script in sessions:
        for profile in profiles:
            try:
                out.extend(pair_notices(script, profile, model))
            except UserError as err:      # e.g. a script ROM with no overlap with the profile's
                out.append(err)
    return out


def is_note(problem: UserError) -> bool:
    return getattr(problem, "severity", "error") == "note"


def format_problems(problems: Iterable[UserError]) -> list[str]:
    """``FILE:LINE: message`` lines, notes marked as such."""
    lines = []
    for p in problems:
        where = f"{p.file}:{p.line}: " if p.line is not None else f"{p.file}: "
        lines.append(where + ("note: " if is_note(p) else "") + p.message)
    return lines
