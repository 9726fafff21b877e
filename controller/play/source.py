"""What the realtime loop plays (``Source``), what it hands back to it (``Feedback``), and the
source that plays a gesture or sequence (``MotionSource``)."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from controller.bus.base import ServoState
from controller.model.pose import Pose
from controller.motion.load import Motion


@dataclass
class Feedback:
    """One sync-read, as the source and the rehab runner see it."""

    t: float                                  # loop time of the read (s, motion time)
    theta_deg: list[float]                    # joint angles estimated from present positions (channel order)
    positions: dict[int, int]                 # present ticks per servo id
    load: dict[int, float | None]             # signed fraction of rated torque per servo id
    temperature_c: dict[int, float | None]
    errors: dict[int, tuple[str, ...]]        # alarm names per servo id (empty tuple: none)
    states: dict[int, ServoState] = field(default_factory=dict)
    goals: Mapping[int, int] = field(default_factory=dict)   # ticks written in the tick of this read


class Source(Protocol):
    """What the loop plays. The loop may call ``target`` ahead of a slot's deadline — in the slack
    before it, or while a read's replies are on the wire — and sends every result it gets. A source
    that reacts to feedback sets ``reacts_to_feedback = True``: it is then never sampled inside a
    read's wait (where only the read before last is known), so it always gets the newest read.
    A source whose targets can change after a sample was taken (live commands) may define
    ``has_news() -> bool``: a sample taken ahead is then dropped at its deadline when news came
    since, and the source is sampled again, so a command waits one deadline at most."""

    def target(self, t: float, feedback: Feedback | None) -> Sequence[float] | None:
        """Desired joint angles (deg, channel order, constrained) at loop time ``t``; None when done."""


def checked_target(target: Sequence[float] | None, n_joints: int) -> list[float] | None:
    """A source's result as a list, or ValueError when it is not ``n_joints`` finite angles."""
    if target is None:
        return None
    out = list(target)
    if len(out) != n_joints or not all(math.isfinite(x) for x in out):
        raise ValueError(f"the motion source returned {len(out)} values (expected {n_joints} finite angles)")
    return out


class MotionSource:
    """Adapts a Motion (gesture or sequence) and a Pose to the loop's ``target`` API.

    ``repeat``: how many times to play the motion (None: the motion's own ``repeat``/``loop``;
    0: forever). ``speed`` scales time on top of the motion's own speed.
    """

    def __init__(self, motion: Motion, pose: Pose, repeat: int | None = None, speed: float = 1.0) -> None:
        if not speed > 0:
            raise ValueError("speed must be > 0")
        self.motion = motion
        self.pose = pose
        self.speed = float(speed)
        if repeat is None:
            repeat = 0 if motion.loop else max(1, motion.repeat)
        self.repeat = int(repeat)
        self.duration = float(motion.duration)
        self.total = math.inf if self.repeat == 0 else self.duration * self.repeat
        self._final_sent = False
        self.last_active: tuple[str, ...] = ()

    def target(self, t: float, feedback: Feedback | None) -> list[float] | None:
        tm = max(0.0, t * self.speed)
        if tm >= self.total:
            if self._final_sent:
                return None
            self._final_sent = True
            tm_in = self.duration
        elif self.duration > 0:
            tm_in = tm % self.duration if self.repeat != 1 else tm
        else:
            tm_in = 0.0
        theta, active = self.pose.theta_deg_tick(self.motion.sample(tm_in))
        self.last_active = active
        return list(theta)
