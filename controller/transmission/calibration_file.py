"""Calibration files: per servo, the ticks at the open hand (zero) and the hard min/max ticks.

Kept apart from the hand config (ORCA's split): the config says how the hand is built, the
calibration what one physical hand measured. Written atomically (``controller.formats.safe_write``:
temp file in the same directory, fsync, rename, fsync of the directory; the file's mode kept) so a
crash or a full disk never leaves a half file that the loop would trust.

Format (YAML)::

    format: 1
    method: auto            # optional: auto | manual | nominal
    servos:
      4: {zero_ticks: 700, min_ticks: 443, max_ticks: 1786}
      7: {zero_ticks: 1210, min_ticks: 812, max_ticks: 2400, ratio_rad_per_deg: 0.0195}

``ratio_rad_per_deg`` and ``min_rad`` (optional) are a linear (1:1, ORCA-style) servo's motor radians
per joint degree and its lower limit in motor radians, kept exactly as measured; without them the
ratio is (max − min) over the joint's range and the limit is min_ticks. ``lerobot: {drive_mode,
homing_offset}`` (optional) keeps what a LeRobot calibration says beyond the limits, so that
``handctl export lerobot`` gives its file back (``controller.transmission.lerobot_calibration``).

A LeRobot calibration (``{motor: {id, drive_mode, homing_offset, range_min, range_max}}``, JSON) is
read wherever a calibration is: ``load_calibration`` tells the two apart by their content.

Limits are bounded (``controller.formats.bounds``, docs/play.md "Bounds") so that a bad file cannot
turn the clamp to them into no clamp at all: every tick within ±1,048,575 (the widest Goal Position
of any servo handctl drives, a Dynamixel X in extended position mode), a ratio within 0..1 rad per
degree, and — once the servo's ticks per turn are known (``travel_problem``, checked when the
mapping is built) — min_ticks..max_ticks at most 16 turns apart.
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence

from controller.errors import UserError
from controller.formats import safe_write, yamlio
from controller.formats.bounds import RATIO_RAD_PER_DEG, TRAVEL_TURNS
from controller.formats.fields import Fields
from controller.formats.safe_write import Overwrite
from controller.transmission import lerobot_calibration
from controller.transmission.calibration_types import (
    HOMING_BOUND,
    TICK_BOUND,
    Calibration,
    LeRobotFields,
    ServoCalibration,
)

__all__ = ["FORMAT_VERSION", "HOMING_BOUND", "TICK_BOUND", "Calibration", "LeRobotFields", "ServoCalibration",
           "format_calibration", "linear_entry", "load_calibration", "parse_calibration", "save_calibration",
           "ticks_within", "travel_problem"]

FORMAT_VERSION = 1
_TOP_FIELDS = ("format", "method", "hand", "servos")
_SERVO_FIELDS = ("zero_ticks", "min_ticks", "max_ticks")
_OPTIONAL_FIELDS = ("ratio_rad_per_deg", "min_rad", "lerobot")
_LEROBOT_FIELDS = ("drive_mode", "homing_offset")


def travel_problem(cal: ServoCalibration, ticks_per_rev: float) -> str | None:
    """Why ``cal``'s limits cannot bound a servo of ``ticks_per_rev`` ticks a turn (more than
    ``bounds.TRAVEL_TURNS`` apart: no tendon or joint needs that, and a clamp that wide clamps
    nothing), or None."""
    turns = (cal.max_ticks - cal.min_ticks) / ticks_per_rev
    if TRAVEL_TURNS.contains(turns):
        return None
    return (f"min_ticks..max_ticks ({cal.min_ticks}..{cal.max_ticks}) are {turns:.3g} turns apart; expected at "
            f"most {TRAVEL_TURNS.hi:g} turns ({TRAVEL_TURNS.hi * ticks_per_rev:g} ticks) between a servo's limits")


def ticks_within(lo_rad: float, hi_rad: float, scale: float) -> tuple[int, int]:
    """Whole ticks inside limits given in motor radians (a limit on a whole tick stays itself)."""
    a, b = lo_rad / scale, hi_rad / scale
    lo = round(a) if abs(a - round(a)) < 1e-6 else math.ceil(a)
    hi = round(b) if abs(b - round(b)) < 1e-6 else math.floor(b)
    return lo, hi


def linear_entry(lo_rad: float, hi_rad: float, ratio: float, rom: tuple[float, float], inverted: bool,
                 scale: float) -> ServoCalibration:
    """A 1:1 servo's entry from its limits (motor rad) and ratio (motor rad per joint degree): whole
    ticks within the limits, zero_ticks where the joint is at 0° (ORCA's arithmetic, truncated), and
    the radians kept exactly."""
    lo_t, hi_t = ticks_within(lo_rad, hi_rad, scale)
    d = ((rom[1] - 0.0) if inverted else (0.0 - rom[0])) * ratio
    zero = min(max(int((lo_rad + d) / scale), lo_t), hi_t)
    return ServoCalibration(zero, lo_t, hi_t, ratio, lo_rad)


def parse_calibration(data: object, source: str, expected_ids: Sequence[int] | None = None) -> Calibration:
    top = Fields(data, source, "calibration file")
    top.reject_unknown(_TOP_FIELDS)
    version = top.integer("format", default=FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise top.error(f"calibration format {version} is not supported; expected format: {FORMAT_VERSION}", "format")
    method = top.string("method", default="nominal", choices=("auto", "manual", "nominal"))
    hand = top.string("hand", default=None)
    servos_f = top.mapping("servos", what="servos of the calibration")
    servos: dict[int, ServoCalibration] = {}
    lines: dict[int, int] = {}
    for key in servos_f.data:
        if isinstance(key, bool) or not isinstance(key, int):
            raise servos_f.error(f"servo key {key!r} must be an integer servo id", key)
        entry = servos_f.mapping(key, what=f"calibration of servo {key}")
        entry.reject_unknown(_SERVO_FIELDS + _OPTIONAL_FIELDS)
        values = {name: entry.integer(name, lo=-TICK_BOUND, hi=TICK_BOUND) for name in _SERVO_FIELDS}
        ratio = entry.number("ratio_rad_per_deg", default=None, lo=0.0, lo_open=True, hi=RATIO_RAD_PER_DEG.hi)
        min_rad = entry.number("min_rad", default=None, lo=-1e4, hi=1e4)
        cal = ServoCalibration(**values, ratio_rad_per_deg=ratio, min_rad=min_rad, lerobot=_lerobot_fields(entry, key))
        problem = cal.check()
        if problem:
            raise servos_f.error(f"servo {key}: {problem}", key)
        servos[key] = cal
        lines[key] = servos_f.line(key) or 0
    if expected_ids is not None:
        missing = [i for i in expected_ids if i not in servos]
        if missing:
            raise top.error(f"no calibration for servo(s) {', '.join(map(str, missing))}; "
                            f"expected an entry for every servo of the hand", "servos")
        extra = [i for i in servos if i not in set(expected_ids)]
        if extra:
            raise servos_f.error(f"servo {extra[0]} is not a servo of the hand (servo ids: "
                                 f"{', '.join(map(str, expected_ids))})", extra[0])
    return Calibration(servos, method, hand, source, lines)


def _lerobot_fields(entry: Fields, key: int) -> LeRobotFields | None:
    if not entry.has("lerobot"):
        return None
    sub = entry.mapping("lerobot", what=f"LeRobot fields of servo {key}")
    sub.reject_unknown(_LEROBOT_FIELDS)
    return LeRobotFields(sub.integer("drive_mode", lo=0, hi=1),
                         sub.integer("homing_offset", default=0, lo=-HOMING_BOUND, hi=HOMING_BOUND))


def load_calibration(path: str | os.PathLike[str], expected_ids: Sequence[int] | None = None) -> Calibration:
    """A calibration file: handctl's YAML, or a LeRobot calibration (JSON), told apart by content."""
    name = os.fspath(path)
    data = yamlio.load_file(name)
    if lerobot_calibration.is_lerobot(data):
        return lerobot_calibration.to_calibration(lerobot_calibration.parse_lerobot(data, name), expected_ids)
    return parse_calibration(data, name, expected_ids)


def format_calibration(cal: Calibration, comments: Mapping[int, str] | None = None, header: str = "") -> str:
    """The YAML text of a calibration (stable order, a comment per servo, e.g. its channel)."""
    out = [f"# {line}" if line else "#" for line in header.splitlines()]
    out.append(f"format: {FORMAT_VERSION}")
    out.append(f"method: {cal.method}")
    if cal.hand:
        out.append(f"hand: {cal.hand}")
    out.append("servos:")
    for sid in sorted(cal.servos):
        c = cal.servos[sid]
        note = f"   # {comments[sid]}" if comments and sid in comments else ""
        ratio = "" if c.ratio_rad_per_deg is None else f", ratio_rad_per_deg: {c.ratio_rad_per_deg!r}"
        if c.min_rad is not None:
            ratio += f", min_rad: {c.min_rad!r}"
        if c.lerobot is not None:
            ratio += (f", lerobot: {{drive_mode: {c.lerobot.drive_mode}, "
                      f"homing_offset: {c.lerobot.homing_offset}}}")
        out.append(f"  {sid}: {{zero_ticks: {c.zero_ticks}, min_ticks: {c.min_ticks}, max_ticks: {c.max_ticks}"
                   f"{ratio}}}{note}")
    return "\n".join(out) + "\n"


def save_calibration(cal: Calibration, path: str | os.PathLike[str], comments: Mapping[int, str] | None = None,
                     header: str = "") -> None:
    """Replace the file at ``path`` atomically, keeping its mode (a link there is refused)."""
    for sid, entry in cal.servos.items():
        problem = entry.check()
        if problem:
            raise UserError(f"refusing to save calibration: servo {sid}: {problem}", os.fspath(path))
    safe_write.write_text(path, format_calibration(cal, comments, header), Overwrite.REPLACE)
