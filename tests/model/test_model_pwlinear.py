"""Piecewise-linear coupling tables: scalar and vectorized evaluation agree (to rounding: np.interp is
compiled code a compiler may fuse into multiply-adds, Python's arithmetic never is); the helpers the
validator relies on (extremes, slopes, monotonicity, inverse) are right."""
from __future__ import annotations

import numpy as np
import pytest
from floats import THETA_TOL_DEG, assert_close
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from controller.model.pwlinear import PiecewiseLinear

finite = st.floats(-500, 500, allow_nan=False)


@st.composite
def tables(draw):
    xs = sorted(draw(st.lists(finite, min_size=2, max_size=6, unique=True)))
    assume(min(b - a for a, b in zip(xs, xs[1:], strict=False)) > 1e-6)
    ys = draw(st.lists(finite, min_size=len(xs), max_size=len(xs)))
    return PiecewiseLinear(xs, ys)


@settings(max_examples=200, deadline=None)
@given(tables(), st.lists(st.floats(-600, 600), min_size=1, max_size=50))
def test_scalar_and_vectorized_agree(table, xs):
    many = table.many(np.array(xs))
    # |y| <= 500 here, like the degrees these tables hold: a fused multiply-add moves the last bit only
    assert_close([table(x) for x in xs], many, THETA_TOL_DEG, "table(x) vs table.many")
    for x in table.xs:                                  # at the knots the table returns the knot value
        assert table(x) == table.ys[table.xs.index(x)]


@settings(max_examples=200, deadline=None)
@given(tables(), finite, finite)
# far from 0 on a short interval the difference quotients round by ~4e-8 (a CI run drew one)
@example(PiecewiseLinear([-600.0, 600.0], [0.0, 695.1724137931036]), 599.0, 599.0011)
def test_extremes_on_an_interval_bound_every_value(table, a, b):
    lo, hi = min(a, b), max(a, b)
    samples = np.linspace(lo, hi, 201)
    values = table.many(samples)
    assert values.min() >= table.min_on(lo, hi) - 1e-9
    assert values.max() <= table.max_on(lo, hi) + 1e-9
    assert table(table.argmin_on(lo, hi)) == table.min_on(lo, hi)
    if hi - lo > 1e-3:
        spacing = np.diff(samples)
        steps = np.abs(np.diff(values)) / spacing
        # a difference quotient over a step h carries the rounding of its ends: about eps·|x|/h
        # relative (the x's) and eps·|y|/h absolute (the values); at |x| ~ 600 and h = 5e-6 that is
        # ~3e-8, which a fixed 1e-9 does not cover
        eps, h = np.finfo(float).eps, float(spacing.min())
        relative = 4.0 * eps * max(abs(lo), abs(hi)) / h
        absolute = 4.0 * eps * (float(np.abs(values).max()) + 1.0) / h
        assert steps.max() <= table.max_abs_slope_on(lo, hi) * (1 + 1e-9 + relative) + 1e-9 + absolute


def test_constant_beyond_the_ends_and_slopes():
    t = PiecewiseLinear([0, 10, 20], [5, 15, 10])
    assert t(-100) == 5 and t(100) == 10
    assert t(5) == 10 and t(15) == 12.5
    assert t.slope_at(-1) == 0 and t.slope_at(5) == 1 and t.slope_at(15) == -0.5 and t.slope_at(20) == 0
    assert list(t.slopes_at(np.array([-1, 5, 15, 20, 30]))) == [0, 1, -0.5, 0, 0]
    assert t.max_abs_slope_on(-50, -1) == 0 and t.max_abs_slope_on(0, 30) == 1
    assert t.direction_on(0, 10) == 1 and t.direction_on(12, 20) == -1 and t.direction_on(0, 20) == 0
    assert t.direction_on(-5, 10) == 0                  # flat before the first point


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(0.05, 5), min_size=1, max_size=5), st.sampled_from([1, -1]), finite)
def test_inverse_of_a_monotone_table(slopes, sign, y0):
    xs = [-40.0 + 25 * i for i in range(len(slopes) + 1)]
    ys = [y0]
    for s in slopes:
        ys.append(ys[-1] + sign * s * 25)
    t = PiecewiseLinear(xs, ys)
    lo, hi = xs[0] + 3, xs[-1] - 3
    inv = t.inverse_on(lo, hi)
    for x in np.linspace(lo, hi, 37):
        assert inv(t(x)) == pytest.approx(x, abs=1e-9)
    below, above = (min(ys) - 100, max(ys) + 100)
    ends = {inv(below), inv(above)}
    assert ends == {lo, hi}                              # beyond the range: the interval's ends


def test_bad_tables_are_refused():
    for xs, ys in [([0], [1]), ([0, 0], [1, 2]), ([1, 0], [1, 2]), ([0, 1], [1]), ([0, float("nan")], [1, 2]),
                   ([0, 1], [1, float("inf")])]:
        with pytest.raises(ValueError):
            PiecewiseLinear(xs, ys)
    with pytest.raises(ValueError):
        PiecewiseLinear([0, 1, 2], [0, 1, 0]).inverse_on(0, 2)
    t = PiecewiseLinear([0, 1], [0, 1])
    with pytest.raises(AttributeError):
        t.xs = (5, 6)                                    # type: ignore[misc]
    assert t == PiecewiseLinear([0, 1], [0, 1]) and hash(t) == hash(PiecewiseLinear([0.0, 1.0], [0.0, 1.0]))
