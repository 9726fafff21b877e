"""LeRobot's normalised motor values as a unit of handctl: a motor name and a value ↔ servo ticks.

LeRobot addresses a motor by name (``index_radial_flexor``, the hand config's ``lerobot:`` alias of
a servo) and moves it by a normalised value that its ``MotorsBus`` turns into ticks
(``_unnormalize`` in lerobot/motors/motors_bus.py), by the motor's norm mode:

* ``RANGE_0_100``: ``v`` flipped to ``100 − v`` when ``drive_mode`` is 1, clamped to 0..100, then
  ``int(v / 100 · (range_max − range_min) + range_min)`` (truncated, as LeRobot's ``int()``);
* ``RANGE_M100_100``: the same over −100..100 (``−v`` when ``drive_mode`` is 1);
* ``DEGREES``: ``int(v · (resolution − 1) / 360 + mid)``, mid the middle of the range, neither
  flipped nor clamped (LeRobot's own reading; handctl's calibrated clamp still applies).

``_normalize`` is the other way (ticks clamped to the range first). ``tools/lerobot_units_check.py``
checks these against LeRobot's own code. The range and ``drive_mode`` come from the calibration
(a LeRobot file's, or handctl's with the config's direction), so ``pose --units lerobot`` writes the
ticks LeRobot would write. In Python::

    units = LeRobotUnits.for_mapping(setup.mapping)
    units.goals({"index_radial_flexor": 50})     # {5: 550}
    units.values(hand.state().present)           # {"thumb_cmc": 20.0, ...}
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from controller.config.servos import NormMode
from controller.errors import UserError

if TYPE_CHECKING:
    from controller.transmission.mapping import TendonMapping

# LeRobot's model resolution (its MODEL_RESOLUTION tables) where it is not the servo's ticks a turn
# in the hand config: the SCS0009's 1024 positions span 300°, not a turn
LEROBOT_RESOLUTION = {"SCS0009": 1024}


@dataclass(frozen=True)
class MotorUnit:
    """One motor's LeRobot unit: its servo, norm mode, range and drive mode."""

    name: str
    servo_id: int
    norm: NormMode
    drive_mode: int
    range_min: int
    range_max: int
    resolution: int

    def ticks(self, value: float) -> int:
        """The Goal_Position LeRobot's bus writes for ``value`` (its ``_unnormalize``)."""
        lo, hi = self.range_min, self.range_max
        if self.norm is NormMode.RANGE_0_100:
            v = 100.0 - value if self.drive_mode else value
            return int((min(100.0, max(0.0, v)) / 100.0) * (hi - lo) + lo)
        if self.norm is NormMode.RANGE_M100_100:
            v = -value if self.drive_mode else value
            return int(((min(100.0, max(-100.0, v)) + 100.0) / 200.0) * (hi - lo) + lo)
        return int((value * (self.resolution - 1) / 360.0) + (lo + hi) / 2.0)

    def value(self, ticks: float) -> float:
        """The normalised value LeRobot reads for ``ticks`` (its ``_normalize``)."""
        lo, hi = self.range_min, self.range_max
        if self.norm is NormMode.DEGREES:
            return (ticks - (lo + hi) / 2.0) * 360.0 / (self.resolution - 1)
        bounded = min(hi, max(lo, ticks))
        if self.norm is NormMode.RANGE_0_100:
            norm = (bounded - lo) / (hi - lo) * 100.0
            return 100.0 - norm if self.drive_mode else norm
        norm = (bounded - lo) / (hi - lo) * 200.0 - 100.0
        return -norm if self.drive_mode else norm


class LeRobotUnits:
    """The LeRobot units of a hand's named servos, from its mapping (specs and calibration)."""

    def __init__(self, motors: Mapping[str, MotorUnit]) -> None:
        self.motors = dict(motors)

    @classmethod
    def for_mapping(cls, mapping: TendonMapping) -> LeRobotUnits:
        motors = {}
        for spec in mapping.specs:
            if spec.lerobot_name is None:
                continue
            cal = mapping.calibration.servos[spec.id]
            drive = cal.lerobot.drive_mode if cal.lerobot is not None else (1 if spec.direction < 0 else 0)
            motors[spec.lerobot_name] = MotorUnit(spec.lerobot_name, spec.id, spec.lerobot_norm, drive, cal.min_ticks,
                                                  cal.max_ticks, LEROBOT_RESOLUTION.get(spec.model, spec.ticks_per_rev))
        return cls(motors)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.motors)

    def motor(self, name: str) -> MotorUnit:
        unit = self.motors.get(name)
        if unit is None:
            known = ", ".join(self.motors) or "none (no servo has a `lerobot:` name)"
            raise UserError(f"unknown LeRobot motor {name!r} for this hand; its motors: {known}")
        return unit

    def goals(self, values: Mapping[str, float]) -> dict[int, int]:
        """Servo id → ticks for ``{motor name: normalised value}`` (finite numbers; UserError otherwise)."""
        out = {}
        for name, value in values.items():
            unit = self.motor(name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise UserError(f"{name}={value!r}: expected a finite LeRobot value ({unit.norm.value})")
            out[unit.servo_id] = unit.ticks(float(value))
        return out

    def values(self, positions: Mapping[int, float]) -> dict[str, float]:
        """Motor name → LeRobot's normalised value for present ticks by servo id (named servos only)."""
        return {name: unit.value(positions[unit.servo_id]) for name, unit in self.motors.items()
                if unit.servo_id in positions}
