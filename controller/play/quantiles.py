"""Streaming percentiles of a run's tick timings in a fixed amount of memory.

A run of any length keeps, per timed quantity, one fixed histogram (``Histogram``, ~120 KB) instead
of one float per tick, so its memory does not grow with its duration. Resolution of the reported
p50 and p99 (stated in docs/play.md): values below 100 µs fall in bins 0.1 µs wide centred on the
0.1 µs grid, so they come out exactly as rounding the value to 0.1 µs does; above, bins grow
geometrically by 0.1 % and report their geometric centre (within 0.05 % of the true order
statistic). The count, max and mean are exact (the mean from the exact sum). Percentiles are
nearest-rank, as before.
"""
from __future__ import annotations

import math
from array import array

_LINEAR_BINS = 1000            # [0, 100 µs) in 0.1 µs steps, centred: bin i holds [i-0.5, i+0.5) × 0.1 µs
_LINEAR_TOP_US = _LINEAR_BINS / 10.0 - 0.05
_RATIO = 1.001                 # the geometric bins above
_LOG_RATIO = math.log(_RATIO)
_TOP_US = 1e8                  # 100 s: anything above lands in the last bin (max stays exact)
_LOG_BINS = math.ceil(math.log(_TOP_US / _LINEAR_TOP_US) / _LOG_RATIO) + 1


class Histogram:
    """Non-negative durations (s), counted in fixed bins; percentiles in µs (see the module doc)."""

    __slots__ = ("_bins", "count", "max", "total")

    def __init__(self) -> None:
        self._bins = array("q", bytes(8 * (_LINEAR_BINS + _LOG_BINS)))
        self.count = 0
        self.total = 0.0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        us = seconds * 1e6
        if not us > 0.0:      # negative, zero or NaN: the zero bin (callers pass durations ≥ 0)
            us = 0.0
        self.count += 1
        self.total += us
        if us > self.max:
            self.max = us
        if us < _LINEAR_TOP_US:
            self._bins[int(us * 10.0 + 0.5)] += 1
        else:
            i = int(math.log(us / _LINEAR_TOP_US) / _LOG_RATIO)
            self._bins[_LINEAR_BINS + min(i, _LOG_BINS - 1)] += 1

    def _value(self, index: int) -> float:
        if index < _LINEAR_BINS:
            return index / 10.0
        lo = _LINEAR_TOP_US * _RATIO ** (index - _LINEAR_BINS)
        return lo * math.sqrt(_RATIO)

    def quantile(self, q: float) -> float:
        """The nearest-rank ``q``-quantile in µs (bin centre, never above the exact max); 0 if empty."""
        n = self.count
        if n == 0:
            return 0.0
        rank = min(n, max(1, math.ceil(q * n)))
        seen = 0
        for index, c in enumerate(self._bins):
            if c:
                seen += c
                if seen >= rank:
                    return min(self._value(index), self.max)
        return self.max

    def summary(self) -> dict[str, float]:
        """p50, p99, max and mean in µs, rounded to 0.1 (the stats JSON's form)."""
        if self.count == 0:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0, "mean": 0.0}
        return {"p50": round(self.quantile(0.50), 1), "p99": round(self.quantile(0.99), 1),
                "max": round(self.max, 1), "mean": round(self.total / self.count, 1)}
