"""How busy the machine was during a benchmark: load average and the CPU time the hypervisor took.

On a shared VM the host can run other guests on "our" CPUs; Linux counts that time as *steal* in
/proc/stat. Timing results from a run with a few percent of steal are not comparable with a quiet
run, so the timing benchmarks print it next to their numbers.
"""
from __future__ import annotations

import os
from dataclasses import dataclass


def _cpu_ticks() -> tuple[int, int] | None:
    """(all ticks, steal ticks) summed over CPUs since boot, or None where /proc/stat is missing."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
    except OSError:
        return None
    values = [int(x) for x in fields[1:]]
    steal = values[7] if len(values) > 7 else 0
    return sum(values[:8]), steal


@dataclass
class StealMeter:
    """Share of CPU time stolen by the hypervisor between ``start()`` and ``share()``."""

    _start: tuple[int, int] | None = None

    def start(self) -> StealMeter:
        self._start = _cpu_ticks()
        return self

    def share(self) -> float | None:
        now = _cpu_ticks()
        if self._start is None or now is None or now[0] <= self._start[0]:
            return None
        return (now[1] - self._start[1]) / (now[0] - self._start[0])


def describe(meter: StealMeter | None = None) -> str:
    """'load average 0.31, CPU steal 0.4 %' (steal only when a meter was started)."""
    text = f"load average {os.getloadavg()[0]:.2f}"
    share = meter.share() if meter is not None else None
    if share is not None:
        text += f", CPU steal {100 * share:.1f} %"
    return text
