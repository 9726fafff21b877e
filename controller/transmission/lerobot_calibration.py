"""LeRobot's calibration files, read as handctl calibrations and written back from them.

LeRobot keeps one JSON file per robot, ``{motor name: {id, drive_mode, homing_offset, range_min,
range_max}}`` (``MotorCalibration`` in lerobot/motors/motors_bus.py; written by draccus with an
indent of 4 and no final newline). What its fields mean, from LeRobot's own code (docs/hands.md
"LeRobot"):

* ``range_min``..``range_max``: the servo's Present/Goal Position range (raw ticks). LeRobot clamps
  every goal to it and writes it into the servo's Min/Max Position Limit; handctl's calibrated limits.
* ``drive_mode`` 1: LeRobot's normalised value runs the other way (``RANGE_0_100``: 0 is
  ``range_max``). HopeJr sets it on the servos whose ticks fall as the joint flexes, so that 0 is the
  open hand on every motor; handctl's zero_ticks (the open hand) is that end.
* ``homing_offset``: on Feetech protocol-0 servos (STS) LeRobot writes it into the servo (Present =
  Actual − Homing_Offset), so the ranges are in the frame the servo reports and handctl reads; on
  protocol 1 (HopeJr's SCS0009) LeRobot neither writes nor reads it. handctl keeps it, never writes it.

``load_calibration`` (calibration_file) reads such a file directly; ``handctl import lerobot`` checks
it against a hand config (names, ids, directions) and writes handctl's YAML, keeping ``drive_mode``
and ``homing_offset`` so that ``handctl export lerobot`` gives the same file back.
"""
from __future__ import annotations

import json
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from typing import Any

from controller.errors import UserError
from controller.formats.fields import Fields
from controller.transmission.calibration_types import (
    HOMING_BOUND,
    TICK_BOUND,
    Calibration,
    LeRobotFields,
    ServoCalibration,
)

FIELDS = ("id", "drive_mode", "homing_offset", "range_min", "range_max")
MAX_ID = 253                 # Feetech's widest id range (Dynamixel: 252)
JSON_INDENT = 4              # LeRobot's _save_calibration: draccus.dump(..., indent=4)


@dataclass(frozen=True)
class LeRobotMotor:
    """One motor's entry of a LeRobot calibration."""

    name: str
    id: int
    drive_mode: int
    homing_offset: int
    range_min: int
    range_max: int

    @property
    def open_ticks(self) -> int:
        """The end of the range LeRobot's normalised 0 stands for: the open hand."""
        return self.range_max if self.drive_mode else self.range_min


@dataclass(frozen=True)
class LeRobotCalibration:
    motors: tuple[LeRobotMotor, ...]          # in the file's order
    source: str | None = None
    lines: tuple[int, ...] = ()               # each motor's line in the file

    def by_id(self) -> dict[int, LeRobotMotor]:
        return {m.id: m for m in self.motors}


def is_lerobot(data: object) -> bool:
    """Whether a loaded document is a LeRobot calibration: a mapping of motor names to entries with
    ``id`` and ``range_min`` (handctl's own calibration has ``servos:``)."""
    if not isinstance(data, dict) or not data or "servos" in data or "fingers" in data:
        return False
    return all(isinstance(v, dict) for v in data.values()) and any(
        "range_min" in v and "id" in v for v in data.values())


def parse_lerobot(data: Any, source: str) -> LeRobotCalibration:
    """Check a loaded LeRobot calibration; one ``FILE:LINE`` error for the first thing wrong."""
    top = Fields(data, source, "LeRobot calibration")
    motors: list[LeRobotMotor] = []
    lines: list[int] = []
    seen: dict[int, str] = {}
    for name in top.data:
        if not isinstance(name, str) or not name:
            raise top.error(f"motor name {name!r}: expected a LeRobot motor name such as index_radial_flexor", name)
        entry = top.mapping(name, what=f"LeRobot calibration of motor {name}")
        entry.reject_unknown(FIELDS)
        motor = LeRobotMotor(
            name=name, id=entry.integer("id", lo=0, hi=MAX_ID), drive_mode=entry.integer("drive_mode", lo=0, hi=1),
            homing_offset=entry.integer("homing_offset", lo=-HOMING_BOUND, hi=HOMING_BOUND),
            range_min=entry.integer("range_min", lo=-TICK_BOUND, hi=TICK_BOUND),
            range_max=entry.integer("range_max", lo=-TICK_BOUND, hi=TICK_BOUND))
        if motor.range_min >= motor.range_max:
            raise entry.error(f"motor {name}: range_min ({motor.range_min}) must be below range_max "
                              f"({motor.range_max})", "range_min")
        if motor.id in seen:
            raise entry.error(f"motor {name}: id {motor.id} is {seen[motor.id]}'s too", "id")
        seen[motor.id] = name
        motors.append(motor)
        lines.append(top.line(name) or 0)
    return LeRobotCalibration(tuple(motors), source, tuple(lines))


def to_calibration(lr: LeRobotCalibration, expected_ids: Sequence[int] | None = None,
                   hand: str | None = None, falling: Collection[int] | None = None) -> Calibration:
    """handctl's calibration of the same servos: limits = the range, zero = the open end. The open
    end is the one LeRobot's 0 stands for, or with ``falling`` (the ids of the servos whose ticks
    fall as the joint flexes, from a hand config) the one the config says."""
    def zero(m: LeRobotMotor) -> int:
        if falling is None:
            return m.open_ticks
        return m.range_max if m.id in falling else m.range_min

    servos = {m.id: ServoCalibration(zero(m), m.range_min, m.range_max,
                                     lerobot=LeRobotFields(m.drive_mode, m.homing_offset)) for m in lr.motors}
    lines = {m.id: line for m, line in zip(lr.motors, lr.lines, strict=False)}
    if expected_ids is not None:
        missing = [i for i in expected_ids if i not in servos]
        if missing:
            raise UserError(f"no LeRobot motor with id {', '.join(map(str, missing))}; expected an entry for "
                            f"every servo of the hand", lr.source, 1)
        extra = [m for m in lr.motors if m.id not in set(expected_ids)]
        if extra:
            raise UserError(f"motor {extra[0].name}: id {extra[0].id} is not a servo of the hand (servo ids: "
                            f"{', '.join(map(str, expected_ids))})", lr.source, lines.get(extra[0].id))
    return Calibration(servos, "manual", hand, lr.source, lines)


def from_calibration(cal: Calibration, specs: Sequence[Any]) -> LeRobotCalibration:
    """The LeRobot calibration of a hand (``specs``: its ServoSpecs, in order, each with its LeRobot
    name) from a handctl calibration: the range from the limits; drive_mode and homing_offset as an
    imported file gave them, else drive_mode 1 where ticks fall as the joint flexes and offset 0."""
    motors = []
    for spec in specs:
        name = getattr(spec, "lerobot_name", None)
        if not name:
            raise UserError(f"servo {spec.id} ({spec.channel}) has no LeRobot name (`lerobot:` in its servos.list "
                            f"entry); a LeRobot calibration names every motor")
        c = cal.servos[spec.id]
        extra = c.lerobot or LeRobotFields(1 if spec.direction < 0 else 0, 0)
        motors.append(LeRobotMotor(name, spec.id, extra.drive_mode, extra.homing_offset, c.min_ticks, c.max_ticks))
    return LeRobotCalibration(tuple(motors), cal.source)


def format_lerobot(lr: LeRobotCalibration) -> str:
    """The file's text exactly as LeRobot writes it (json, indent 4, no final newline)."""
    doc = {m.name: {"id": m.id, "drive_mode": m.drive_mode, "homing_offset": m.homing_offset,
                    "range_min": m.range_min, "range_max": m.range_max} for m in lr.motors}
    return json.dumps(doc, indent=JSON_INDENT)


def check_against_hand(lr: LeRobotCalibration, specs: Sequence[Any], hand_source: str) -> list[str]:
    """A LeRobot file against a hand config: every motor a servo of the hand by its LeRobot name and
    id (UserError otherwise); returns warnings where its drive_mode says the other way than the config's
    direction (LeRobot's 0 would then be that servo's flexed end)."""
    by_name = {s.lerobot_name: s for s in specs if getattr(s, "lerobot_name", None)}
    if not by_name:
        raise UserError(f"{hand_source} names no LeRobot motors (`lerobot:` in its servos.list entries); "
                        f"expected a hand config such as configs/hopejr-right.yaml")
    warnings = []
    for motor, line in zip(lr.motors, lr.lines, strict=False):
        spec = by_name.get(motor.name)
        if spec is None:
            raise UserError(f"motor {motor.name!r} is not a servo of {hand_source}; its LeRobot names: "
                            f"{', '.join(by_name)}", lr.source, line)
        if spec.id != motor.id:
            raise UserError(f"motor {motor.name}: id {motor.id}, but {hand_source} gives {motor.name} id {spec.id}",
                            lr.source, line)
        if motor.drive_mode != (1 if spec.direction < 0 else 0):
            sense = "fall" if spec.direction < 0 else "rise"
            warnings.append(f"{lr.source}:{line}: motor {motor.name}: drive_mode {motor.drive_mode}, but in "
                            f"{hand_source} servo {spec.id}'s ticks {sense} as it flexes: LeRobot's 0 is its flexed "
                            f"end, not the open hand; check the config's direction or the file")
    missing = [n for n in by_name if n not in {m.name for m in lr.motors}]
    if missing:
        raise UserError(f"no entry for motor(s) {', '.join(missing)} of {hand_source}", lr.source, 1)
    return warnings
