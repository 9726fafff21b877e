"""Streaming percentiles of a run's tick timings in a fixed amount of memory.

A run of any length keeps, per timed quantity, one fixed histogram (``Histogram``, ~120 KB) instead
of one float per tick, so its memory does not grow with its duration. Values are added in batches
(``add_many``, numpy: the tick only appends to a short buffer, play/run_state.py ``TickTimes``).
Resolution of the reported p50 and p99 (stated in docs/play.md): values below 100 µs fall in bins
0.1 µs wide centred on the 0.1 µs grid, so they come out exactly as rounding the value to 0.1 µs
does; above, bins grow geometrically by 0.1 % and report their geometric centre (within 0.05 % of
the true order statistic), never outside the exact min and max. The count, max and mean are exact
(the mean from the full-precision sum). Percentiles are nearest-rank, as before.
"""
from __future__ import annotations

import math

import numpy as np

_LINEAR_BINS = 1000            # [0, 100 µs) in 0.1 µs steps, centred: bin i holds [i-0.5, i+0.5) × 0.1 µs
_LINEAR_TOP_US = _LINEAR_BINS / 10.0 - 0.05
_RATIO = 1.001                 # the geometric bins above
_LOG_RATIO = math.log(_RATIO)
_TOP_US = 1e8                  # 100 s: anything above lands in the last bin (max stays exact)
_LOG_BINS = math.ceil(math.log(_TOP_US / _LINEAR_TOP_US) / _LOG_RATIO) + 1
_BINS = _LINEAR_BINS + _LOG_BINS


class Histogram:
    """Non-negative durations (s), counted in fixed bins; percentiles in µs (see the module doc)."""

    __slots__ = ("_bins", "count", "max", "min", "total")

    def __init__(self) -> None:
        self._bins = np.zeros(_BINS, dtype=np.int64)
        self.count = 0
        self.total = 0.0
        self.max = 0.0
        self.min = math.inf

    def add(self, seconds: float) -> None:
        """One value (``add_many`` for many)."""
        self.add_many(np.array([seconds], dtype=float))

    def add_many(self, seconds: np.ndarray) -> None:
        """Durations in seconds (negative or NaN count as 0: callers pass durations ≥ 0)."""
        if seconds.size == 0:
            return
        us = np.nan_to_num(seconds * 1e6, nan=0.0, posinf=_TOP_US * 10, neginf=0.0)
        np.maximum(us, 0.0, out=us)
        self.count += int(us.size)
        self.total += float(us.sum())
        self.max = max(self.max, float(us.max()))
        self.min = min(self.min, float(us.min()))
        linear = us < _LINEAR_TOP_US
        index = np.empty(us.size, dtype=np.int64)
        index[linear] = (us[linear] * 10.0 + 0.5).astype(np.int64)
        high = ~linear
        if high.any():
            steps = (np.log(us[high] / _LINEAR_TOP_US) / _LOG_RATIO).astype(np.int64)
            index[high] = _LINEAR_BINS + np.minimum(steps, _LOG_BINS - 1)
        np.add.at(self._bins, index, 1)

    def _value(self, index: int) -> float:
        if index < _LINEAR_BINS:
            return index / 10.0
        lo = _LINEAR_TOP_US * _RATIO ** (index - _LINEAR_BINS)
        return lo * math.sqrt(_RATIO)

    def quantile(self, q: float) -> float:
        """The nearest-rank ``q``-quantile in µs (bin centre, within the exact min and max); 0 if empty."""
        n = self.count
        if n == 0:
            return 0.0
        rank = min(n, max(1, math.ceil(q * n)))
        index = int(np.searchsorted(np.cumsum(self._bins), rank))
        return min(max(self._value(index), self.min), self.max)

    def summary(self) -> dict[str, float]:
        """p50, p99, max and mean in µs, rounded to 0.1 (the stats JSON's form)."""
        if self.count == 0:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0, "mean": 0.0}
        return {"p50": round(self.quantile(0.50), 1), "p99": round(self.quantile(0.99), 1),
                "max": round(self.max, 1), "mean": round(self.total / self.count, 1)}
