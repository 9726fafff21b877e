"""``LiveSource``: the realtime loop's target source for live commands.

Commands come from other threads (``set_pose``, ``play``, ``stop``); the loop samples the source
at each deadline. A command is planned in the caller's thread (constraints, transition plan) and
installed under a short lock as the next *segment*; the loop's thread only samples segments:

- ``Hold``: one constrained posture (``set_pose`` without a duration: the loop's slew limit moves
  the hand there at the joints' max speeds);
- ``Glide``: a planned transition (``controller.motion.transitions``) from the posture being
  commanded to the new one, smooth and within the joints' speed limits;
- ``Played``: a gesture or sequence, as ``play`` samples it, after a glide to its first frame.

A segment starts at the first sample after it was installed (its ``t0`` in loop time); when the
last one ends, the source holds its last posture. ``has_news()`` tells the loop to drop a sample
it took ahead of a deadline when a command came since (one deadline of latency at most).

Each command gets the next of the source's own sequence numbers, or the one its caller gives
(``handctl serve`` passes on the number its client gave the command, so that a remote state's
``seq`` is the client's own).
"""
from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from controller.motion.transitions import TooFast, Transition, TransitionSettings, plan_transition
from controller.play.loop import Feedback, MotionSource


class Segment:
    """A piece of the live target: ``sample(local_t)`` → posture, or None when it is over."""

    def sample(self, local_t: float) -> list[float] | None:
        raise NotImplementedError


@dataclass
class Hold(Segment):
    theta: list[float]

    def sample(self, local_t: float) -> list[float] | None:
        return self.theta


@dataclass
class Glide(Segment):
    transition: Transition

    def sample(self, local_t: float) -> list[float] | None:
        if local_t > self.transition.duration:
            return None
        return self.transition.theta_at(local_t)


class Played(Segment):
    """A Motion sampled as ``play`` samples it (speed 1, the motion's own repeat or loop)."""

    def __init__(self, motion: Any, pose: Any) -> None:
        self.name = str(motion.name)
        self.source = MotionSource(motion, pose)

    def sample(self, local_t: float) -> list[float] | None:
        theta = self.source.target(local_t, None)
        return None if theta is None else list(theta)


@dataclass
class _Program:
    """The segments of one command, their sequence number and when (loop time) they began."""

    segments: list[Segment]
    seq: int
    done: threading.Event
    t0: float | None = None
    index: int = 0

    @property
    def playing(self) -> bool:
        """A gesture or sequence (or the glide to it) is still under way."""
        return any(isinstance(s, Played) for s in self.segments) and not self.done.is_set()


class LiveSource:
    """Latest command wins; see the module docstring. Thread-safe: commands from any thread."""

    def __init__(self, hand: Any, start: Sequence[float]) -> None:
        self.hand = hand
        self.constraints = hand.constraints
        self.max_speed_dps = [float(v) for v in hand.max_speed_dps]
        # the tick path's generated code now, not at the 64th tick of the run (as MotionSource)
        for part in (getattr(hand, "kinematics", None), self.constraints):
            prepare = getattr(part, "prepare_tick", None)
            if prepare is not None:
                prepare()
        self._lock = threading.Lock()
        first = self.constrain(start)
        self._program = _Program([Hold(first)], 0, threading.Event())
        self._program.done.set()
        self._last: list[float] = first         # the posture last sampled (what the loop is being asked for)
        self._desired: list[float] | None = list(first)   # what set_pose/set_u merged into (None: use _last)
        self._news = False
        self._seq = 0
        self.applied_seq = 0                    # seq of the program the loop samples now
        self.applied_t: float | None = None     # loop time it began
        # per sample: loop time, posture, and the seq and start time of the program it came from
        self._emitted: deque[tuple[float, list[float], int, float | None]] = deque(maxlen=8)
        self.on_applied: Callable[[int, float], None] | None = None

    # -- what the loop calls (its own thread) --------------------------------------------------
    def has_news(self) -> bool:
        return self._news

    def target(self, t: float, feedback: Feedback | None) -> list[float] | None:
        with self._lock:
            program = self._program
            self._news = False
        if program.t0 is None:
            program.t0 = t
            self.applied_seq, self.applied_t = program.seq, t
            if self.on_applied is not None:
                self.on_applied(program.seq, t)
        theta = None
        while program.index < len(program.segments):
            theta = program.segments[program.index].sample(t - program.t0)
            if theta is not None:
                break
            program.index += 1      # that segment is over: the next starts where it ended
            program.t0 = t
        if theta is None:
            theta = self._last
            program.done.set()
        self._last = theta
        self._emitted.append((t, theta, self.applied_seq, self.applied_t))
        return theta

    def commanded_at(self, t: float) -> list[float]:
        """The posture sampled for loop time ``t`` (the latest one before it if none was)."""
        return self.sampled_at(t)[0]

    def sampled_at(self, t: float) -> tuple[list[float], int, float | None]:
        """What the sample for loop time ``t`` was (the latest one before it if none was): its
        posture, and the seq and start time of its program. A state built from the read of the tick
        that sent it thus carries the seq of what that tick wrote — not of a later slot's sample
        already taken ahead."""
        best = (self._last, self.applied_seq, self.applied_t)
        for ts, theta, seq, t0 in reversed(self._emitted):
            if ts <= t + 1e-9:
                return theta, seq, t0
            best = (theta, seq, t0)
        return best

    # -- commands (the callers' threads) --------------------------------------------------------
    def constrain(self, theta: Sequence[float]) -> list[float]:
        return list(self.constraints.apply_tick(list(theta))[0])

    def merged(self, values: dict[int, float]) -> list[float]:
        """The desired posture with ``values`` (index → deg) put in; the other channels keep theirs."""
        with self._lock:
            base = list(self._desired if self._desired is not None else self._last)
        for i, x in values.items():
            base[i] = x
        return base

    def current(self) -> list[float]:
        return list(self._last)

    def set_pose(self, desired: list[float], duration: float | None, seq: int | None = None) -> int:
        """Go to ``desired`` (deg, every channel), constrained: now (slew-limited) or along a glide."""
        goal = self.constrain(desired)
        if duration is None:
            segments: list[Segment] = [Hold(goal)]
        else:
            segments = [Glide(self.glide(self.current(), goal, duration)), Hold(goal)]
        return self._install(segments, desired, seq).seq

    def play(self, motion: Any, pose: Any, seq: int | None = None) -> tuple[int, threading.Event]:
        first, _ = pose.theta_deg_tick(motion.sample(0.0))
        program = self._install([Glide(self.glide(self.current(), list(first), None)), Played(motion, pose)], None,
                                seq)
        return program.seq, program.done

    def stop(self, seq: int | None = None) -> int:
        """Hold the posture being commanded now (ends a glide or a motion where it is)."""
        return self._install([Hold(self.current())], None, seq).seq

    @property
    def playing(self) -> bool:
        return self._program.playing

    def glide(self, start: Sequence[float], end: Sequence[float], duration: float | None) -> Transition:
        """A smooth transition within the joints' speed limits; a too-short ``duration`` is stretched
        to the shortest the speed limits allow."""
        if duration is not None:
            try:
                return plan_transition(start, end, self.max_speed_dps, self.constraints,
                                       TransitionSettings(duration=duration))
            except TooFast:
                return plan_transition(start, end, self.max_speed_dps, self.constraints,
                                       TransitionSettings(speed=1.0))
        return plan_transition(start, end, self.max_speed_dps, self.constraints)

    def _install(self, segments: list[Segment], desired: list[float] | None, seq: int | None = None) -> _Program:
        with self._lock:
            self._seq += 1
            old = self._program
            program = self._program = _Program(segments, self._seq if seq is None else seq, threading.Event())
            self._desired = list(desired) if desired is not None else None
            self._news = True
        old.done.set()      # a motion someone waits for ends when another command replaces it
        return program
