"""The state of one run of the realtime loop, in the groups the loop reads it by: how the run
stands and is ending (``RunState``), its counters (``RunCounters``), its tick timings
(``TickTimes``) and the feedback on its way from the bus to the source (``FeedbackPipe``). A
new run starts from fresh instances; the stats JSON is computed from them (play/stats.py)."""
from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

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


@dataclass
class TickTimes:
    """The tick timings in bounded memory: per tick its start, how late that was (s) and how long
    its work took, folded into fixed histograms (play/quantiles.py) as they come; the first and
    last start and the count exact; the last ``RECENT_TICKS`` starts and lateness for the status
    line. A run of any length keeps the same amount."""

    ticks: int = 0
    first_start: float = 0.0
    last_start: float = 0.0
    last_late: float = 0.0
    missed: int = 0
    period: Histogram = field(default_factory=Histogram)        # start − previous start
    period_error: Histogram = field(default_factory=Histogram)  # |lateness − previous lateness|
    lateness: Histogram = field(default_factory=Histogram)      # max(0, start − deadline)
    work: Histogram = field(default_factory=Histogram)          # start → end of the tick's work
    recent_starts: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT_TICKS))
    recent_late: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT_TICKS))

    def started(self, start: float, late: float) -> None:
        """A tick started at ``start``, ``late`` s after its deadline."""
        if self.ticks:
            self.period.add(start - self.last_start)
            self.period_error.add(abs(late - self.last_late))
        else:
            self.first_start = start
        self.ticks += 1
        self.last_start = start
        self.last_late = late
        self.lateness.add(late)
        self.recent_starts.append(start)
        self.recent_late.append(late)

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
