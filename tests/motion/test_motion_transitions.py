"""Transitions between postures: smooth time scalings, speed-limited durations, and feasibility at
every instant — also where the feasible set is not convex and a straight line would leave it."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.motion.transitions import (
    SHAPES,
    TimeScaling,
    TooFast,
    TransitionSettings,
    infeasibility,
    plan_transition,
)
from controller.names import CHANNEL_INDEX

SCALINGS = [TimeScaling(s) for s in SHAPES] + [TimeScaling("exp", 8.0), TimeScaling("log", 0.5)]


@pytest.mark.parametrize("scaling", SCALINGS, ids=lambda s: f"{s.shape}-{s.k:g}")
def test_time_scalings_run_from_0_to_1_monotonically_with_the_stated_peak_rate(scaling: TimeScaling) -> None:
    s = np.linspace(0.0, 1.0, 20001)
    w = scaling.w_many(s)
    assert w[0] == pytest.approx(0.0, abs=1e-15) and w[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(w) >= -1e-15)
    numeric_peak = float(np.max(np.diff(w) / np.diff(s)))
    assert numeric_peak == pytest.approx(scaling.peak_rate, rel=2e-3)
    for x in (0.0, 0.13, 0.5, 0.77, 1.0):       # scalar and vectorized paths agree
        assert scaling.w(x) == pytest.approx(float(scaling.w_many(np.array([x]))[0]), abs=1e-15)


def test_minimum_jerk_starts_and_ends_at_rest() -> None:
    mj = TimeScaling("minjerk")
    h = 1e-5
    for end in (0.0, 1.0 - 2 * h):
        velocity = (mj.w(end + h) - mj.w(end)) / h
        assert abs(velocity) < 1e-3


def test_unknown_shape_or_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown transition shape"):
        TimeScaling("bezier")
    with pytest.raises(ValueError):
        TransitionSettings(speed=0.0)
    with pytest.raises(ValueError):
        TransitionSettings(speed=1.5)
    with pytest.raises(ValueError):
        TransitionSettings(duration=-1.0)


def _open(hand) -> np.ndarray:
    return np.zeros(15)


def _fist(hand) -> np.ndarray:
    theta = np.array(hand.theta_max_deg, dtype=float) * 0.8
    out, _ = hand.constraints.apply(theta[None, :])
    return out[0]


def test_duration_comes_from_the_fastest_joint_and_the_speed_fraction(hand) -> None:
    a, b = _open(hand), _fist(hand)
    vmax = np.asarray(hand.max_speed_dps, dtype=float)
    plan = plan_transition(a, b, vmax, hand.constraints, TransitionSettings(speed=0.5))
    expected = 1.875 * float(np.max(np.abs(b - a) / (0.5 * vmax)))
    assert plan.vias == 0 and not plan.projected
    assert plan.duration == pytest.approx(expected)
    half = plan_transition(a, b, vmax, hand.constraints, TransitionSettings(speed=1.0))
    assert half.duration == pytest.approx(expected / 2)
    assert plan.theta_at(0.0) == pytest.approx(list(a)) and plan.theta_at(plan.duration) == pytest.approx(list(b))


def test_a_fixed_duration_is_honoured_unless_it_is_too_fast(hand) -> None:
    a, b = _open(hand), _fist(hand)
    vmax = np.asarray(hand.max_speed_dps, dtype=float)
    plan = plan_transition(a, b, vmax, hand.constraints, TransitionSettings(duration=3.0))
    assert plan.duration == pytest.approx(3.0)
    with pytest.raises(TooFast, match="needs at least"):
        plan_transition(a, b, vmax, hand.constraints, TransitionSettings(duration=0.05))


def test_no_motion_still_takes_the_minimum_duration(hand) -> None:
    a = _open(hand)
    plan = plan_transition(a, a, hand.max_speed_dps, hand.constraints)
    assert plan.duration > 0
    assert plan.theta_many(np.linspace(0, plan.duration, 5)) == pytest.approx(np.zeros((5, 15)))


def test_straight_line_through_a_nonconvex_region_is_replanned_through_vias(nonconvex_hand) -> None:
    hand = nonconvex_hand
    a = np.zeros(15)
    b = np.zeros(15)
    mcp, pip = CHANNEL_INDEX["index.mcp"], CHANNEL_INDEX["index.pip"]
    a[pip] = 30.0
    b[mcp], b[pip] = 90.0, 110.0
    dip = CHANNEL_INDEX["index.dip"]
    a[dip], b[dip] = 20.0, 73.0
    line = a[None, :] + np.linspace(0, 1, 101)[:, None] * (b - a)[None, :]
    assert infeasibility(hand.constraints, line).max() > 10.0     # the straight line leaves the set
    plan = plan_transition(a, b, hand.max_speed_dps, hand.constraints)
    assert plan.vias >= 1
    ts = np.linspace(0.0, plan.duration, 2001)
    path = plan.theta_many(ts)
    assert infeasibility(hand.constraints, path).max() <= 1e-6
    assert path[0] == pytest.approx(a) and path[-1] == pytest.approx(b)
    speed = np.max(np.abs(np.diff(path, axis=0)), axis=0) / np.diff(ts)[0]
    assert np.all(speed <= np.asarray(hand.max_speed_dps) * 0.5 * 1.01)


def _random_feasible(hand, rng: np.random.Generator) -> np.ndarray:
    lo = np.asarray(hand.theta_min_deg, dtype=float)
    hi = np.asarray(hand.theta_max_deg, dtype=float)
    theta = lo + rng.random(15) * (hi - lo)
    return hand.constraints.apply(theta[None, :])[0][0]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), shape=st.sampled_from(SHAPES), speed=st.floats(0.1, 1.0))
def test_any_two_feasible_postures_are_joined_feasibly_within_the_speed_limit(nonconvex_hand, hand, seed, shape,
                                                                              speed) -> None:
    rng = np.random.default_rng(seed)
    for h in (hand, nonconvex_hand):
        a, b = _random_feasible(h, rng), _random_feasible(h, rng)
        plan = plan_transition(a, b, h.max_speed_dps, h.constraints, TransitionSettings(TimeScaling(shape), speed))
        ts = np.linspace(0.0, plan.duration, 801)
        path = plan.theta_many(ts)
        assert infeasibility(h.constraints, path).max() <= 1e-6
        assert path[-1] == pytest.approx(b, abs=1e-9)
        if not plan.projected:
            dt = ts[1] - ts[0]
            speed_seen = np.max(np.abs(np.diff(path, axis=0)), axis=0) / dt
            assert np.all(speed_seen <= speed * np.asarray(h.max_speed_dps) * (1 + 1e-3) + 1e-9)
        for t in (0.0, plan.duration * 0.37, plan.duration):        # scalar path = vectorized path
            assert plan.theta_at(t) == pytest.approx(list(plan.theta_many(np.array([t]))[0]), abs=1e-9)
        assert math.isfinite(plan.duration)
