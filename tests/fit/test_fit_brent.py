"""The fitter's one-parameter search (``controller.fit.brent``): Brent's method on an interval, step
for step what scipy's bounded method does, so the fitted spectra do not depend on which one runs."""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller.fit.brent import minimize_bounded


def _functions(rng: np.random.Generator) -> list[tuple]:
    """Smooth, kinked, flat-stepped and multimodal functions on intervals of every width (0 too)."""
    out = []
    for _ in range(400):
        c = float(rng.uniform(-5.0, 5.0))
        lo = float(rng.uniform(-6.0, 0.0))
        hi = lo + float(rng.choice([0.0, 1e-9, rng.uniform(0.0, 12.0)]))
        xatol = float(rng.choice([1e-4, 1e-5, 1e-2]))
        out += [(lambda x, c=c: (x - c) ** 2, lo, hi, xatol),
                (lambda x, c=c: abs(x - c) + math.sin(3.0 * x), lo, hi, xatol),
                (lambda x, c=c: math.floor(4.0 * x) * 0.1 + (x - c) ** 4, lo, hi, xatol),
                (lambda x, c=c: float(round(abs(x - c) * 2.0)), lo, hi, xatol),   # plateaus: ties
                (lambda x: 1.0, lo, hi, xatol)]
    return out


def test_finds_the_minimum_within_the_tolerance() -> None:
    for c in (-2.0, 0.3, 4.999):
        res = minimize_bounded(lambda x, c=c: (x - c) ** 2, -5.0, 5.0, xatol=1e-6)
        assert abs(res.x - c) <= 1e-5 and res.fun <= 1e-10 and res.nfev < 60
    at_end = minimize_bounded(lambda x: x, 1.0, 3.0, xatol=1e-4)   # the minimum on the boundary
    assert 1.0 <= at_end.x <= 1.0 + 1e-3


def test_refuses_bounds_that_are_not_an_interval() -> None:
    for lo, hi in ((1.0, 0.0), (0.0, math.inf), (math.nan, 1.0)):
        with pytest.raises(ValueError, match="bounds"):
            minimize_bounded(lambda x: x * x, lo, hi)


def test_same_steps_as_scipys_bounded_method() -> None:
    """The same point, value and number of evaluations as ``minimize_scalar(method="bounded")``.

    Exact equality on purpose: both run the same IEEE double operations in the same order (Python
    floats here, numpy float64 scalars there), which give the same bits on every CPU."""
    opt = pytest.importorskip("scipy.optimize", reason="the reference implementation is scipy's")
    rng = np.random.default_rng(5)
    for f, lo, hi, xatol in _functions(rng):
        ref = opt.minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
        got = minimize_bounded(f, lo, hi, xatol=xatol)
        assert (got.x, got.fun, got.nfev) == (float(ref.x), float(ref.fun), int(ref.nfev)), (lo, hi, xatol)
