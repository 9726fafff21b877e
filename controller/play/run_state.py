"""The state of one run of the realtime loop, in the groups the loop reads it by: how the run
stands and is ending (``RunState``), its counters (``RunCounters``), its tick timings
(``TickTimes``) and the feedback on its way from the bus to the source (``FeedbackPipe``). A
new run starts from fresh instances; the stats JSON is computed from them (play/stats.py)."""
from __future__ import annotations

from array import array
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from controller.bus.base import ServoState
from controller.play.phase import Phase
from controller.play.quantiles import Histogram
from controller.play.safety import Stop
from controller.play.source import Feedback


@dataclass
class RunState:
    """Where the run is and how it ends."""

    phase: Phase = Phase.STARTUP
    stop_reason: str = "finished"              # an Ending's value
    fault: Stop | None = None                  # the first fault (it overrides a calm stop reason)
    pending_error: BaseException | None = None  # an exception that escaped a tick, raised after the hand is safe
    dead: bool = False                         # writes fail: no ramp possible, straight to torque off
    blind: bool = False                        # reads fail: ramp on writes alone
    torque_on: bool = False                    # from here on every ending runs the exit action
    scheduled: bool = False                    # the schedule has started
    hold_at_exit: bool = False                 # a fault asked to hold, not to ramp
    leave: bool = False                        # leave the tick loop now (bus dead, a second signal, hold)
    exit_action: str = ""                      # torque_off | hold | torque_off failed: … | none (port vanished)
    stop_slot: int | None = None               # the slot the ramp to rest began at
    stop_t0: float = 0.0                       # its deadline
    stop_deadline_s: float = 0.0               # the ramp's time limit (its duration + 0.5 s)
    t_motion0: float = 0.0                     # the deadline at motion time 0 (after the startup ramp)
    startup_slots: int = 0


@dataclass
class RunCounters:
    """Counts the stats JSON reports (the same names, docs/design.md §4)."""

    bus_errors: int = 0
    bus_retries: int = 0
    failed_ticks: int = 0
    feedback_reads: int = 0
    lost_replies: int = 0         # servo replies a feedback read did not get usable (lost, corrupt, cut)
    retried_reads: int = 0        # feedback reads sent again within their tick
    recovered_replies: int = 0    # lost replies that the retry got
    partial_reads: int = 0        # feedback ticks that used the states of only the servos that answered
    clamped_goals: int = 0
    reboots: int = 0
    retry_cost_s: float = 0.0     # running mean of a retried read's time (does another fit the tick?)


RECENT_TICKS = 200   # the window the status line's rate and jitter are taken over
FOLD_EVERY = 512     # ticks buffered before the loop folds them into the histograms in its slack
FOLD_AT = 4096       # ... and folded at once, slack or not, so the buffer stays bounded (96 KiB)


@dataclass
class TickTimes:
    """The tick timings in bounded memory: per tick its start, how late that was (s) and how long
    its work took go to a short buffer (three array appends on the tick's path), which ``fold``
    turns into fixed histograms (play/quantiles.py) — in the loop's slack every ``FOLD_EVERY``
    ticks, at once at ``FOLD_AT``, and before the stats are read. The count and the first and last
    start are exact; the last ``RECENT_TICKS`` starts and lateness are kept for the status line. A
    run of any length keeps the same amount."""

    ticks: int = 0
    first_start: float = 0.0
    last_start: float = 0.0
    missed: int = 0
    period: Histogram = field(default_factory=Histogram)        # start − previous start
    period_error: Histogram = field(default_factory=Histogram)  # |lateness − previous lateness|
    lateness: Histogram = field(default_factory=Histogram)      # max(0, start − deadline)
    work: Histogram = field(default_factory=Histogram)          # start → end of the tick's work
    recent_starts: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT_TICKS))
    recent_late: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT_TICKS))
    _starts: array[float] = field(default_factory=lambda: array("d"))
    _lates: array[float] = field(default_factory=lambda: array("d"))
    _works: array[float] = field(default_factory=lambda: array("d"))
    _before: tuple[float, float] | None = None     # the last folded tick's start and lateness

    def started(self, start: float, late: float) -> None:
        """A tick started at ``start``, ``late`` s after its deadline."""
        if not self.ticks:
            self.first_start = start
        self.ticks += 1
        self.last_start = start
        self._starts.append(start)
        self._lates.append(late)
        self.recent_starts.append(start)
        self.recent_late.append(late)
        if len(self._starts) >= FOLD_AT:
            self.fold()

    def worked(self, seconds: float) -> None:
        """The work of the tick last started took ``seconds``."""
        self._works.append(seconds)

    @property
    def pending(self) -> int:
        """Ticks buffered, not yet in the histograms."""
        return len(self._starts)

    def fold(self) -> None:
        """Put the buffered ticks into the histograms and empty the buffer."""
        if self._starts:
            starts = np.frombuffer(self._starts, dtype=float).copy()
            lates = np.frombuffer(self._lates, dtype=float).copy()
            if self._before is not None:
                starts_d = np.diff(starts, prepend=self._before[0])
                lates_d = np.diff(lates, prepend=self._before[1])
            else:
                starts_d, lates_d = np.diff(starts), np.diff(lates)
            self.period.add_many(starts_d)
            self.period_error.add_many(np.abs(lates_d))
            self.lateness.add_many(lates)
            self._before = (float(starts[-1]), float(lates[-1]))
            del self._starts[:]
            del self._lates[:]
        if self._works:
            self.work.add_many(np.frombuffer(self._works, dtype=float).copy())
            del self._works[:]

    def recent(self) -> tuple[float, float]:
        """The status line's figures over the last ``RECENT_TICKS`` ticks: rate (Hz), p99 |lateness| (µs)."""
        starts = self.recent_starts
        n = len(starts)
        rate = (n - 1) / (starts[-1] - starts[0]) if n > 1 and starts[-1] > starts[0] else 0.0
        recent = sorted(abs(x) for x in self.recent_late) if n else [0.0]
        return rate, recent[min(len(recent) - 1, int(0.99 * len(recent)))] * 1e6


@dataclass
class FeedbackPipe:
    """Reads on their way to the source: judged by safety at once, turned into Feedback off the
    write-to-write path (``undigested`` → ``fresh``), handed to the source's next sample."""

    last_states: Mapping[int, ServoState] = field(default_factory=dict)   # per servo, its newest state
    last_goals: dict[int, int] = field(default_factory=dict)             # the goals last written
    # judged, not yet Feedback: (states, motion time, the goals of that tick)
    undigested: tuple[Mapping[int, ServoState], float, Mapping[int, int]] | None = None
    fresh: Feedback | None = None     # Feedback not yet handed to the source
