"""Brent's minimization of a function of one variable on an interval, in plain floats.

The fitter minimizes a segment's squared error over one shape parameter some 10^5 times per long
recording, a dozen evaluations each; the evaluations take a few microseconds, so the search's own
steps matter. This is Brent's method (R. P. Brent, *Algorithms for Minimization without
Derivatives*, 1973, ch. 5; the ``fmin`` of Forsythe, Malcolm & Moler, 1977): golden-section steps,
parabolic steps through the three best points when they are trustworthy, never an evaluation
closer than ``tol`` to another one or to an end. Its steps, tolerances and tie rules are those of
``scipy.optimize.minimize_scalar(method="bounded")``, so it returns the same point, the same value
and the same number of evaluations (the fit's segments do not move), with Python floats throughout
instead of numpy scalars (about 10x less time per step).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))   # the golden-section fraction, (3 − √5)/2
SQRT_EPS = math.sqrt(2.2e-16)           # relative spacing of the evaluations (√ of double precision)


@dataclass(frozen=True)
class Minimum:
    x: float          # where the smallest value was found
    fun: float        # that value
    nfev: int         # evaluations made


def minimize_bounded(f: Callable[[float], float], lo: float, hi: float, xatol: float = 1e-5,
                     max_evaluations: int = 500) -> Minimum:
    """The minimum of ``f`` on ``[lo, hi]`` to within about ``xatol`` in x (``lo <= hi``, both finite)."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"bounds must be finite with lo <= hi, got [{lo!r}, {hi!r}]")
    a, b = lo, hi
    # x: the best point so far, w: the second best, v: the one w replaced (Brent's names)
    x = w = v = a + GOLDEN * (b - a)
    fx = fw = fv = f(x)
    evaluations = 1
    d = e = 0.0                  # the last step and the one before it
    m = 0.5 * (a + b)
    tol = SQRT_EPS * abs(x) + xatol / 3.0
    tol2 = 2.0 * tol
    while abs(x - m) > tol2 - 0.5 * (b - a):
        golden = True
        if abs(e) > tol:         # try a parabola through x, w, v
            golden = False
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r, e = e, d
            if abs(p) < abs(0.5 * q * r) and p > q * (a - x) and p < q * (b - x):
                d = (p + 0.0) / q
                u = x + d
                if u - a < tol2 or b - u < tol2:     # too near an end: a minimal step towards the middle
                    d = tol if m - x >= 0.0 else -tol
            else:
                golden = True
        if golden:
            e = (a - x) if x >= m else (b - x)
            d = GOLDEN * e
        step = abs(d) if abs(d) > tol else tol       # never closer than tol to x
        u = x + step if d >= 0.0 else x - step
        fu = f(u)
        evaluations += 1
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv = w, fw
            w, fw = x, fx
            x, fx = u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv = w, fw
                w, fw = u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu
        m = 0.5 * (a + b)
        tol = SQRT_EPS * abs(x) + xatol / 3.0
        tol2 = 2.0 * tol
        if evaluations >= max_evaluations:
            break
    return Minimum(x, fx, evaluations)
