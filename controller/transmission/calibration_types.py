"""The calibration's types: per servo its limits (``ServoCalibration``), a hand's set of them
(``Calibration``) and what a LeRobot file adds (``LeRobotFields``), with the bounds their values
keep. Below both readers (calibration_file.py: handctl's YAML; lerobot_calibration.py: LeRobot's
JSON), so that neither needs the other's module for them."""
from __future__ import annotations

from dataclasses import dataclass, field

from controller.formats.bounds import SERVO_TICKS

TICK_BOUND = int(SERVO_TICKS.hi)    # the widest Goal Position of any servo handctl drives
HOMING_BOUND = 1_044_479     # the widest Homing Offset of any servo (a Dynamixel X: ±255 turns)


@dataclass(frozen=True)
class LeRobotFields:
    """What a LeRobot calibration keeps for a servo beyond its limits (docs/hands.md "LeRobot")."""

    drive_mode: int      # 1: LeRobot's normalised value runs from range_max down to range_min
    homing_offset: int   # LeRobot's Homing_Offset, which it writes into the servo: ticks are in that frame


@dataclass(frozen=True)
class ServoCalibration:
    zero_ticks: int   # present position with the hand open (every joint the tendon crosses at 0°)
    min_ticks: int    # lowest tick the controller may ever command
    max_ticks: int    # highest tick the controller may ever command
    ratio_rad_per_deg: float | None = None   # linear servos: measured motor rad per joint degree
    min_rad: float | None = None             # linear servos: the measured lower limit, motor radians, exact
    lerobot: LeRobotFields | None = None     # read from (or for) a LeRobot calibration

    def check(self) -> str | None:
        """Why this entry is unusable, or None."""
        if self.min_ticks >= self.max_ticks:
            return f"min_ticks ({self.min_ticks}) must be below max_ticks ({self.max_ticks})"
        if not self.min_ticks <= self.zero_ticks <= self.max_ticks:
            return f"zero_ticks ({self.zero_ticks}) must lie within min_ticks..max_ticks ({self.min_ticks}..{self.max_ticks})"
        return None


@dataclass
class Calibration:
    servos: dict[int, ServoCalibration]
    method: str = "nominal"
    hand: str | None = None
    source: str | None = None
    lines: dict[int, int] = field(default_factory=dict)  # servo id -> line in the file, for messages
