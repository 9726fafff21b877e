"""The bounded tick statistics (play/quantiles.py): the same figures as exact nearest-rank
percentiles to their stated resolution, in memory that does not grow with the run."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from controller.play.quantiles import Histogram
from controller.play.run_state import TickTimes


def exact(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))] * 1e6


@pytest.mark.parametrize("scale", [20e-6, 3.3e-3, 0.25])
def test_percentiles_match_exact_nearest_rank_within_the_stated_resolution(scale: float) -> None:
    rng = random.Random(7)
    values = [rng.expovariate(1.0) * scale for _ in range(20_000)]
    h = Histogram()
    h.add_many(np.array(values[:7]))
    for v in values[7:10]:
        h.add(v)
    h.add_many(np.array(values[10:]))
    for q in (0.5, 0.99):
        want = exact(values, q)
        # below 100 µs: 0.05 µs (a 0.1 µs bin centred on the grid); above: 0.05 % of the value
        tol = 0.05 + 1e-9 if want < 99.9 else 5e-4 * want + 0.06
        assert abs(h.quantile(q) - want) <= tol, (q, h.quantile(q), want)
    assert h.max == pytest.approx(max(values) * 1e6, rel=1e-12)
    assert h.summary()["mean"] == pytest.approx(round(sum(values) / len(values) * 1e6, 1), abs=0.051)
    assert h.count == len(values)


def test_an_empty_histogram_reports_zeros() -> None:
    assert Histogram().summary() == {"p50": 0.0, "p99": 0.0, "max": 0.0, "mean": 0.0}


def test_tick_times_take_the_same_memory_however_long_the_run() -> None:
    """The old TickTimes kept three floats per tick (4.3 MB over 10 min at 300 Hz); these keep none."""
    import tracemalloc

    times = TickTimes()
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    t = 0.0
    for _ in range(100_000):
        t += 0.0033
        times.started(t, 1e-5)
        times.worked(2e-4)
    times.fold()
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    assert times.ticks == 100_000
    assert grown < 200_000   # the buffer (≤ 96 KiB) and the 200-tick windows; 100k ticks × 24 B would be 2.4 MB
    assert times.work.count == times.lateness.count == 100_000 and times.period.count == 99_999


def test_period_and_error_come_from_consecutive_ticks() -> None:
    times = TickTimes()
    times.started(0.0, 0.0)
    times.fold()                       # a fold between two ticks keeps their period
    for start, late in [(0.01, 0.0002), (0.02, 0.0)]:
        times.started(start, late)
    times.fold()
    assert times.period.count == 2 and times.lateness.count == 3
    assert times.period.summary()["max"] == pytest.approx(10_000.0, abs=0.1)
    assert times.period_error.summary()["max"] == pytest.approx(200.0, abs=0.1)
