"""The state of one run of the realtime loop, in the groups the loop reads it by: how the run
stands and is ending (``RunState``), its counters (``RunCounters``), its tick timings
(``TickTimes``) and the feedback on its way from the bus to the source (``FeedbackPipe``). A
new run starts from fresh instances; the stats JSON is computed from them (play/stats.py)."""
from __future__ import annotations

from array import array
from collections.abc import Mapping
from dataclasses import dataclass, field

from controller.bus.base import ServoState
from controller.play.phase import Phase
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


@dataclass
class TickTimes:
    """Per tick: when it started, how late that was, how long its work took (s); late ticks."""

    starts: array[float] = field(default_factory=lambda: array("d"))
    lateness: array[float] = field(default_factory=lambda: array("d"))
    work: array[float] = field(default_factory=lambda: array("d"))
    missed: int = 0


@dataclass
class FeedbackPipe:
    """Reads on their way to the source: judged by safety at once, turned into Feedback off the
    write-to-write path (``undigested`` → ``fresh``), handed to the source's next sample."""

    last_states: Mapping[int, ServoState] = field(default_factory=dict)   # per servo, its newest state
    last_goals: dict[int, int] = field(default_factory=dict)             # the goals last written
    # judged, not yet Feedback: (states, motion time, the goals of that tick)
    undigested: tuple[Mapping[int, ServoState], float, Mapping[int, int]] | None = None
    fresh: Feedback | None = None     # Feedback not yet handed to the source
