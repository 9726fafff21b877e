"""``handctl validate``'s checks: what kind of file it is, and everything that can be wrong with it.

The kind is decided by content (the top-level keys): ``fingers:`` → hand config, ``sequence:`` →
sequence, ``blocks:`` → rehab session, ``patient:``/``rom:`` → rehab profile, ``servos:`` (without
``fingers:``) or LeRobot's ``{motor: {id, ..., range_min, range_max}}`` → calibration, a mapping with
gesture fields (or anything that is not a mapping) →
gesture; a mapping with none of these keys is refused as of unknown kind.

A gesture or sequence is loaded against the hand (``--hand``, default configs/hand.yaml), rendered
at ``CHECK_RATE_HZ``, and checked: its final posture must match its ``final:`` field (an error). Load
warnings (clamped curves, jumps) and spans where the hand's constraints had to hold a joint back
from what the motion asks for are reported as warnings: the motion is still valid — the constraints
are the model working as designed — but the author should know.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from controller.errors import UserError
from controller.formats.yamlio import line_of, load_file
from controller.motion.gesture import GESTURE_FIELDS
from controller.transmission.lerobot_calibration import is_lerobot

CHECK_RATE_HZ = 200.0
MAX_CHECK_SAMPLES = 200_000
CLIP_REPORT_DEG = 0.05       # constraint corrections smaller than this are not worth a warning



@dataclass
class Report:
    path: str
    kind: str | None = None
    problems: list[UserError] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def detect_kind(data: Any) -> str:
    """The kind of a loaded YAML document, from its top-level keys (``unknown`` if none fits)."""
    if isinstance(data, dict):
        if "fingers" in data:
            return "hand"
        if "sequence" in data:
            return "sequence"
        if "blocks" in data:
            return "session"
        if "patient" in data or "rom" in data:
            return "profile"
        if "servos" in data or is_lerobot(data):
            return "calibration"
        if data and not any(key in GESTURE_FIELDS for key in data):
            return "unknown"
    return "gesture"


def validate_path(path: str, hand_path: str | None = None, hand_cache: dict[str, Any] | None = None) -> Report:
    """Check one file; never raises a UserError (they are collected in the report)."""
    report = Report(path)
    try:
        data = load_file(path)
        if data is None:   # blanks and comments only: no kind to tell, and no gesture either
            raise UserError("empty file: expected a gesture, sequence, hand config, calibration, session script or "
                            "patient profile", path)
        report.kind = detect_kind(data)
        if report.kind == "hand":
            _validate_hand(path, data, report)
        elif report.kind == "calibration":
            from controller.transmission.calibration_file import load_calibration
            load_calibration(path)
        elif report.kind == "unknown":
            first = next(iter(data))
            raise UserError(f"cannot tell what kind of file this is (first key {first!r}); expected channels: "
                            f"(gesture), sequence:, fingers: (hand config), servos: or LeRobot motors (calibration), blocks: "
                            f"(rehab session) or patient:/rom: (rehab profile)", path, line_of(data, first))
        elif report.kind in ("session", "profile"):
            report.problems.extend(_validate_rehab(path, data, report.kind))
        else:
            hand = _hand(hand_path, hand_cache)
            _validate_motion(path, data, hand, report)
    except UserError as err:
        if err.file is None:
            err.file = path
        report.problems.append(err)
    return report


def _validate_hand(path: str, data: Any, report: Report) -> None:
    """A hand config: its model sections, and for a playable hand (``servos:``) the servo routing,
    bus and safety sections and the calibration file it names, as ``handctl play`` will load them."""
    from controller.model.hand import parse_hand

    hand = parse_hand(data, path)
    if hand.config.has_servos:
        from controller.play.config import load_play_setup

        report.warnings.extend(load_play_setup(hand).warnings)


def _hand(hand_path: str | None, cache: dict[str, Any] | None) -> Any:
    from controller.model.handfile import load_hand_arg
    key = hand_path or ""
    if cache is not None and key in cache:
        return cache[key]
    hand = load_hand_arg(hand_path)
    if cache is not None:
        cache[key] = hand
    return hand


def _validate_rehab(path: str, data: Any, kind: str) -> list[UserError]:
    """The rehab part's validator; without it, at least its loader for the file's kind."""
    try:
        from controller.rehab.validate import validate_file
    except ModuleNotFoundError as err:
        if err.name not in ("controller.rehab", "controller.rehab.validate"):
            raise
    else:
        return list(validate_file(path))
    try:
        if kind == "session":
            from controller.rehab.script import load_script
            load_script(path)
        else:
            from controller.rehab.profile import load_profile
            load_profile(path)
    except ModuleNotFoundError as err:
        if not (err.name or "").startswith("controller.rehab"):
            raise
        return [UserError(f"this looks like a rehab {kind}, but this handctl has no rehab support "
                          f"({err.name} is missing)", path, getattr(data, "line", None))]
    return []


def _validate_motion(path: str, data: Any, hand: Any, report: Report) -> None:
    from controller.model.pose import Pose
    from controller.model.posture import check_final
    from controller.motion.load import motion_from_data
    from controller.motion.render import clips, render

    motion = motion_from_data(data, path, hand)
    report.warnings.extend(motion.warnings)
    pose = Pose(hand, motion.given)
    duration = float(motion.duration)
    rate = CHECK_RATE_HZ if duration * CHECK_RATE_HZ <= MAX_CHECK_SAMPLES else MAX_CHECK_SAMPLES / duration
    rendered = render(motion, pose, rate=rate, passes=1)
    lines: dict[str, int] = dict(getattr(motion, "channel_lines", {}) or {})
    for clip in clips(rendered):
        if clip.max_deg < CLIP_REPORT_DEG:
            continue
        line = lines.get(clip.channel)
        where = f"{path}:{line}" if line else path
        by = f" by {', '.join(clip.constraints)}" if clip.constraints else ""
        report.warnings.append(f"{where}: {clip.channel} is held back{by} from {clip.t_from:.3g} s to "
                               f"{clip.t_to:.3g} s (up to {clip.max_deg:.2f}° from what the curve asks)")
    report.problems.extend(check_final(motion, pose, hand))


def validate_paths(paths: list[str], hand_path: str | None = None,
                   profiles: list[str] | None = None) -> list[Report]:
    """Check every file; then say what each valid profile will do to each valid session script.

    ``profiles`` are extra profile files to pair with the sessions (``--profile``); profiles among
    ``paths`` are paired too. A profile's effect on a script (a ROM or speed it will limit) is a
    warning on the script: the session still runs, limited; a pairing that cannot run is a problem.
    """
    cache: dict[str, Any] = {}
    reports = [validate_path(os.fspath(p), hand_path, cache) for p in paths]
    extra = [validate_path(os.fspath(p), hand_path, cache) for p in profiles or []]
    for report in extra:
        if report.ok and report.kind != "profile":
            report.problems.append(UserError(f"--profile expects a rehab profile, this is a {report.kind} file",
                                             report.path, 1))
    sessions = [r for r in reports if r.ok and r.kind == "session"]
    pairs = [r for r in reports + extra if r.ok and r.kind == "profile"]
    if sessions and pairs:
        _pair_sessions_with_profiles(sessions, pairs, _hand(hand_path, cache))
    return reports + [r for r in extra if not r.ok]


def _pair_sessions_with_profiles(sessions: list[Report], profiles: list[Report], hand: Any) -> None:
    from controller.rehab.validate import is_note, pair_notices

    for session in sessions:
        for profile in profiles:
            try:
                notices = pair_notices(session.path, profile.path, hand)
            except UserError as err:  # e.g. the script's ROM has no overlap with the profile's
                err.message = f"with profile {profile.path}: {err.message}"
                session.problems.append(err)
                continue
            for notice in notices:
                text = f"with profile {profile.path}: {notice.message}"
                if is_note(notice):
                    session.warnings.append(str(UserError(text, notice.file or session.path, notice.line)))
                else:
                    session.problems.append(UserError(text, notice.file or session.path, notice.line))


def format_warning(text: str) -> str:
    """``FILE:LINE: message`` → ``FILE:LINE: warning: message`` (the form editors and CI annotate)."""
    head, sep, rest = text.partition(": ")
    if sep and ":" in head:
        return f"{head}: warning: {rest}"
    return f"warning: {text}"


def print_warnings(warnings: list[str], stream: str = "stderr") -> None:
    import sys
    out = sys.stdout if stream == "stdout" else sys.stderr
    for w in warnings:
        print(format_warning(w), file=out)
