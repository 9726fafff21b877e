"""Clocks for the realtime loop: what it needs of one (``Clock``), wall time for hardware
(``RealClock``) and a virtual time for dry runs and tests (``VirtualClock``); seconds on one
monotonic scale."""
from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """A monotonic time source the loop can wait on."""

    def now(self) -> float:
        """The time, s."""
        ...

    def sleep_until(self, deadline: float) -> None:
        """Return at ``deadline`` (a time from ``now``), as close to it as the clock can."""
        ...

    def pause(self, seconds: float) -> None:
        """Wait about ``seconds`` (not a deadline: retries and polls)."""
        ...


class RealClock:
    """perf_counter time; sleeps to just before a deadline, then spins."""

    def __init__(self, spin_s: float = 0.0002) -> None:
        self.spin_s = spin_s
        self.now = time.perf_counter

    def sleep_until(self, deadline: float) -> None:
        now = time.perf_counter
        remaining = deadline - now()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while now() < deadline:
            pass

    def pause(self, seconds: float) -> None:
        time.sleep(seconds)


class VirtualClock:
    """Time that moves only when the loop waits (dry runs and deterministic tests)."""

    def __init__(self, start: float = 0.0, work_s: float = 0.0) -> None:
        self.t = start
        self.work_s = work_s   # time each now() call pretends has passed (0: instant work)

    def now(self) -> float:
        self.t += self.work_s
        return self.t

    def sleep_until(self, deadline: float) -> None:
        self.t = max(self.t, deadline)

    def pause(self, seconds: float) -> None:
        self.t += seconds
