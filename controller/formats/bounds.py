"""The stated range of every kind of number a user gives handctl: durations, times, rates, limits.

One table (docs/play.md, "Bounds", lists it with who checks what): each kind of number read from a
file, a flag or the API has a ``Bound`` here, generous for any robot hand but finite, so that no
value can make a run last for ever, a rate overflow a period or a limit stop limiting. ``check``
gives the value as a float or raises ``ValueError`` with one line naming what was given and what is
expected (the API's documented exception); file readers add ``FILE:LINE``, commands exit 1.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

HOUR = 3600.0


def finite(value: object) -> float | None:
    """A real number (an int, a float or a numpy scalar; not a bool, not a string) as a finite
    float; None for anything else: NaN, an infinity, an integer too large for a float (``10**400``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        x = float(value)
    except (OverflowError, ValueError):
        return None
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class Bound:
    """The range one kind of number must lie in: ``lo..hi`` (``lo`` itself refused when ``lo_open``)."""

    what: str            # what the number is, in messages ("a hold")
    unit: str            # "s", "Hz", "deg", "ticks", "" (a factor)
    lo: float
    hi: float
    lo_open: bool = False

    def contains(self, x: float) -> bool:
        return (self.lo < x if self.lo_open else self.lo <= x) and x <= self.hi

    def expected(self) -> str:
        """``0 < x <= 3600 s``: what the messages say is expected."""
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.lo:g} {'<' if self.lo_open else '<='} {self.what} <= {self.hi:g}{unit}"

    def check(self, value: object, name: str | None = None) -> float:
        """``value`` as a float within the bound; ValueError naming ``name`` (default: what it is) otherwise."""
        label = name or self.what
        x = finite(value)
        if x is None:
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"{label}: {_shown(value)} is not a number (expected {self.expected()})")
            raise ValueError(f"{label}: {_shown(value)} is not a finite number (expected {self.expected()})")
        if not self.contains(x):
            raise ValueError(f"{label}: {x:g} is out of range (expected {self.expected()})")
        return x


def _shown(value: object) -> str:
    """A value for a message: a huge integer by its size (not its 400 digits), anything else by a
    repr cut to 40 characters."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# --- durations and times (seconds)
HOLD_S = Bound("hold", "s", 0.0, 24 * HOUR)                       # pose --hold
RUN_S = Bound("run length", "s", 0.0, 24 * HOUR, lo_open=True)    # view --for
TRANSITION_S = Bound("duration", "s", 0.0, HOUR, lo_open=True)    # the live API's set_pose(duration=)
CLIP_S = Bound("clip length", "s", 0.0, 24 * HOUR)                # last t − first t: landmark clips, recordings
TIME_S = Bound("time", "s", -1e10, 1e10)                          # any t in a clip or a recording (epoch seconds fit)
# --- rates and factors
RATE_HZ = Bound("rate", "Hz", 0.0, 2000.0, lo_open=True)          # the realtime loop
FPS = Bound("frame rate", "fps", 1.0, 120.0)                      # view --fps
SPEED = Bound("speed", "", 0.01, 100.0)                           # view --speed: playback time scale
# --- angles, ticks, servo travel
JOINT_DEG = Bound("joint angle", "deg", -360.0, 360.0)            # pose, set_pose, recordings, ORCA ROMs
SERVO_TICKS = Bound("servo position", "ticks", -1_048_575, 1_048_575)   # Dynamixel X extended position: ±256 turns
TRAVEL_TURNS = Bound("servo travel", "turns", 0.0, 16.0, lo_open=True)  # between a servo's calibrated limits
RATIO_RAD_PER_DEG = Bound("ratio", "rad/deg", 0.0, 1.0, lo_open=True)   # a 1:1 servo: motor rad per joint degree
PORT = Bound("port", "", 1, 65535)
# --- counts and indices given on the command line
REPEATS = Bound("repeat count", "", 0, 1_000_000)                 # play --loop N (0: until stopped)
FEEDBACK_EVERY = Bound("feedback interval", "ticks", 1, 1000)     # play, serve --feedback-every K
CPU_INDEX = Bound("CPU index", "", 0, 4095)                       # play, serve --cpu (Linux's CPU numbers)
CAMERA_INDEX = Bound("camera index", "", 0, 63)                   # capture, teleop --camera N (/dev/videoN)

# Every bound above, for the docs' table and its test.
ALL: tuple[Bound, ...] = (HOLD_S, RUN_S, TRANSITION_S, CLIP_S, TIME_S, RATE_HZ, FPS, SPEED, JOINT_DEG, SERVO_TICKS,
                          TRAVEL_TURNS, RATIO_RAD_PER_DEG, PORT, REPEATS, FEEDBACK_EVERY, CPU_INDEX, CAMERA_INDEX)
