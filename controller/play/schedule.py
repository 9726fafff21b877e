"""The loop's schedule: absolute deadlines ``t0 + k·period`` (python-can's drift-free periodic
sender), skipping slots that are more than a period overdue instead of running them in a burst."""
from __future__ import annotations

from collections.abc import Callable

from controller.play.clock import Clock


class Scheduler:
    """Absolute deadlines ``t0 + k·period``; skips slots that are more than a period overdue."""

    def __init__(self, period_s: float, clock: Clock) -> None:
        self.period = period_s
        self.clock = clock
        self.t0 = 0.0
        self.slot = 0
        self.skipped = 0

    def start(self) -> float:
        self.t0 = self.clock.now()
        self.slot = 0
        return self.t0

    def deadline(self, slot: int) -> float:
        return self.t0 + slot * self.period

    def next(self, idle: Callable[[float], None] | None = None, keep_next: bool = False) -> tuple[int, float]:
        """Wait for the next slot (running ``idle(deadline)`` in the slack); returns (slot, deadline).

        ``keep_next``: the tick just run started on time and was already waiting on the bus for its
        own read when the next deadline passed. That slot then runs (late) even if it is more than a
        period overdue — on a half-duplex bus its write could not have gone out before the replies
        anyway — and the next call skips whatever is lost beyond it (that tick is late, so it never
        keeps its own next). One extra slot at most, so never a burst."""
        nxt = self.slot + 1
        due = self.t0 + nxt * self.period
        now = self.clock.now()
        if now < due:
            if idle is not None:
                idle(due)
            self.clock.sleep_until(due)
        elif not keep_next:
            current = int((now - self.t0) / self.period)
            if current > nxt:
                self.skipped += current - nxt
                nxt = current
                due = self.t0 + nxt * self.period
        self.slot = nxt
        return nxt, due
