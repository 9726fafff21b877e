"""Curve segments: the closed forms of eq. (5)–(7), exact end points, scalar == vectorized, PCHIP."""
from __future__ import annotations

import math

import numpy as np
import pytest
from floats import U_TOL, assert_close
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.motion import curves

unit = st.floats(0.0, 1.0)
duration = st.floats(0.01, 20.0)


def scalar_vs_vector(seg: curves.Segment, n: int = 257) -> float:
    ts = np.concatenate([np.linspace(-0.5, seg.duration + 0.5, n), [0.0, seg.duration]])
    many = seg.many(ts)
    one = np.array([seg.at(float(t)) for t in ts])
    return float(np.max(np.abs(many - one)))


endpoint_segments = st.one_of(
    st.builds(curves.LinearTo, unit, unit, duration),
    st.builds(curves.ExpTo, unit, unit, duration, st.floats(0.001, 100.0)),
    st.builds(curves.LogTo, unit, unit, duration, st.floats(0.001, 100.0)),
    st.builds(curves.PowerTo, unit, unit, duration, st.floats(0.05, 8.0)),
    st.builds(curves.CosineTo, unit, unit, duration, st.floats(0.05, 5.0)),
    st.builds(curves.SineTo, unit, unit, duration, st.floats(0.05, 5.0)),
)
paper_segments = st.one_of(
    st.builds(curves.PaperLinear, unit, st.floats(-2.0, 2.0), duration),
    st.builds(curves.PaperExp, unit, st.floats(0.05, 50.0), duration),
    st.builds(curves.PaperLog, st.floats(-3.0, 3.0), st.floats(0.01, 50.0), duration),
    st.builds(curves.PaperPower, unit, st.floats(-1.0, 1.0), st.floats(0.05, 5.0), duration),
    st.builds(curves.Periodic, st.booleans(), unit, st.floats(-1.0, 1.0), st.floats(0.05, 10.0),
              st.floats(-7.0, 7.0), duration),
)


@settings(max_examples=300, deadline=None)
@given(endpoint_segments | paper_segments)
def test_scalar_and_vectorized_paths_agree(seg: curves.Segment) -> None:
    assert scalar_vs_vector(seg) <= 1e-12


@settings(max_examples=300, deadline=None)
@given(endpoint_segments)
def test_endpoint_forms_start_and_end_exactly_on_the_written_values(seg: curves.EndpointSegment) -> None:
    # exact by construction: w(0) = 0 and w(1) = 1 (x/x of one kernel's value, exp(0), 1**p), not by luck
    assert seg.at(0.0) == seg.a
    if not isinstance(seg, (curves.SineTo, curves.CosineTo)):
        assert seg.at(seg.duration) == seg.b
        assert seg.many(np.array([0.0, seg.duration])).tolist() == [seg.a, seg.b]


@settings(max_examples=200, deadline=None)
@given(endpoint_segments | paper_segments)
def test_values_always_within_unit_range(seg: curves.Segment) -> None:
    v = seg.many(np.linspace(0.0, seg.duration, 101))
    assert np.all((v >= 0.0) & (v <= 1.0))


@settings(max_examples=200, deadline=None)
@given(endpoint_segments.filter(lambda s: not isinstance(s, (curves.SineTo, curves.CosineTo))))
def test_monotone_endpoint_shapes_stay_between_their_ends(seg: curves.EndpointSegment) -> None:
    v = seg.many(np.linspace(0.0, seg.duration, 201))
    lo, hi = min(seg.a, seg.b), max(seg.a, seg.b)
    assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12)
    d = np.diff(v) * (1 if seg.b >= seg.a else -1)
    assert np.all(d >= -1e-12)


def test_paper_linear_is_eq5() -> None:
    seg = curves.PaperLinear(0.3, 0.2, 2.0)
    for t in (0.0, 0.5, 1.7, 2.0):
        assert seg.at(t) == pytest.approx(0.3 + 0.2 * t, abs=1e-15)
    assert curves.PaperLinear(0.8, -0.25, 2.0).at(2.0) == pytest.approx(0.3)


def test_paper_exp_is_eq6_shifted_to_start_at_u0() -> None:
    seg = curves.PaperExp(0.2, 2.0, 1.0)
    assert seg.at(0.0) == 0.2
    for t in (0.25, 0.5, 1.0):
        # eq. (6) ΔL0 + e^{t/τ}, minus the constant 1 so that ΔL0 is the start value.
        assert seg.at(t) == pytest.approx(0.2 + math.exp(t / 2.0) - 1.0, abs=1e-15)


def test_paper_log_is_eq7_base10() -> None:
    seg = curves.PaperLog(0.6, 1.5, 2.0)
    for t in (0.0, 0.3, 2.0):
        assert seg.at(t) == pytest.approx(0.6 * math.log10(t + 1.5), abs=1e-15)


def test_exp_is_slow_then_fast_and_log_fast_then_slow() -> None:
    ts = np.linspace(0.0, 1.0, 101)
    for a, b in ((0.2, 0.9), (0.9, 0.2)):
        rise = np.abs(np.diff(curves.ExpTo(a, b, 1.0, 0.3).many(ts)))
        assert np.all(np.diff(rise) > 0)             # speed grows
        fall = np.abs(np.diff(curves.LogTo(a, b, 1.0, 0.1).many(ts)))
        assert np.all(np.diff(fall) < 0)             # speed shrinks
    # Power: p < 1 fast then slow, p > 1 slow then fast.
    steps = np.diff(curves.PowerTo(0.1, 0.9, 1.0, 0.5).many(ts))
    assert steps[0] > steps[-1]
    steps = np.diff(curves.PowerTo(0.1, 0.9, 1.0, 2.0).many(ts))
    assert steps[0] < steps[-1]


def test_exp_endpoint_form_is_a_scaled_paper_exponential() -> None:
    # (e^{t/τ} − 1)/(e^{D/τ} − 1): the paper's curve, stretched to meet the end points.
    seg = curves.ExpTo(0.2, 0.8, 2.0, 0.5)
    for t in (0.3, 1.0, 1.9):
        want = 0.2 + 0.6 * math.expm1(t / 0.5) / math.expm1(2.0 / 0.5)
        assert seg.at(t) == pytest.approx(want, abs=1e-14)
    # A very steep exponential neither overflows nor loses its ends.
    steep = curves.ExpTo(0.1, 0.9, 10.0, 0.001)
    assert steep.at(0.0) == 0.1 and steep.at(10.0) == 0.9 and steep.at(5.0) == pytest.approx(0.1)


def test_cosine_and_sine_endpoint_forms() -> None:
    back_and_forth = curves.CosineTo(0.3, 0.8, 2.0, 1.0)
    assert back_and_forth.at(0.0) == 0.3
    assert back_and_forth.at(1.0) == pytest.approx(0.8, abs=1e-15)
    assert back_and_forth.at(2.0) == 0.3
    ease = curves.CosineTo(0.3, 0.8, 2.0, 0.5)
    assert ease.at(2.0) == 0.8 and ease.at(1.0) == pytest.approx(0.55)
    quarter = curves.SineTo(0.3, 0.8, 1.0, 0.25)
    assert quarter.at(1.0) == 0.8
    there_and_back = curves.SineTo(0.3, 0.8, 1.0, 0.5)
    assert there_and_back.at(1.0) == 0.3 and there_and_back.at(0.5) == pytest.approx(0.8)


def test_periodic_matches_its_formula_and_range() -> None:
    seg = curves.Periodic(False, 0.5, 0.3, 2.0, math.radians(30.0), 3.0)
    for t in (0.0, 0.4, 2.9):
        assert seg.at(t) == pytest.approx(0.5 + 0.3 * math.sin(math.pi * t + math.pi / 6), abs=1e-15)
    lo, t_lo, hi, t_hi = seg.raw_range()
    assert lo == pytest.approx(0.2) and hi == pytest.approx(0.8)
    assert seg.raw(t_lo) == lo and seg.raw(t_hi) == hi


@settings(max_examples=200, deadline=None)
@given(st.builds(curves.Periodic, st.booleans(), unit, st.floats(-1.0, 1.0), st.floats(0.05, 10.0),
                 st.floats(-7.0, 7.0), duration) | endpoint_segments | paper_segments)
def test_raw_range_finds_the_true_extremes(seg: curves.Segment) -> None:
    lo, _, hi, _ = seg.raw_range()
    dense = seg.raw_many(np.linspace(0.0, seg.duration, 20001))
    eps = 1e-12 * max(1.0, abs(lo), abs(hi))    # math vs numpy differ by ulps
    assert lo <= dense.min() + eps and hi >= dense.max() - eps
    lo_v, t_lo, hi_v, t_hi = seg.raw_range()
    assert seg.raw(t_lo) == lo_v and seg.raw(t_hi) == hi_v     # and they are attained, so they are tight
    assert 0.0 <= t_lo <= seg.duration and 0.0 <= t_hi <= seg.duration


# ---------------------------------------------------------------------------------------- keyframes

knots = st.lists(st.tuples(st.floats(0.01, 3.0), unit), min_size=1, max_size=12).map(
    lambda pts: ([0.0, *list(np.cumsum([p[0] for p in pts]))], [0.5] + [p[1] for p in pts]))


@settings(max_examples=300, deadline=None)
@given(knots)
def test_keyframes_pass_through_knots_without_overshoot(data: tuple[list[float], list[float]]) -> None:
    xs, ys = data
    seg = curves.Keyframes(xs, ys)
    for x, y in zip(xs, ys, strict=False):
        assert seg.at(x) == pytest.approx(y, abs=1e-12)
    for i in range(len(xs) - 1):
        t = np.linspace(xs[i], xs[i + 1], 51)
        v = seg.raw_many(t)
        lo, hi = min(ys[i], ys[i + 1]), max(ys[i], ys[i + 1])
        assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12), (i, v.min(), v.max(), lo, hi)
        # Monotone on every interval.
        d = np.diff(v) * (1 if ys[i + 1] >= ys[i] else -1)
        assert np.all(d >= -1e-12)
    assert scalar_vs_vector(seg) <= 1e-12


def test_keyframes_are_smooth_at_interior_knots() -> None:
    seg = curves.Keyframes([0.0, 1.0, 2.5, 3.0], [0.1, 0.5, 0.9, 0.95])
    for x in (1.0, 2.5):
        h = 1e-6
        left = (seg.raw(x) - seg.raw(x - h)) / h
        right = (seg.raw(x + h) - seg.raw(x)) / h
        assert left == pytest.approx(right, rel=1e-3, abs=1e-5)


def test_keyframes_reproduce_straight_lines_and_flat_runs() -> None:
    line = curves.Keyframes([0.0, 1.0, 3.0], [0.1, 0.3, 0.7])
    for t in (0.5, 2.0, 2.9):
        assert line.at(t) == pytest.approx(0.1 + 0.2 * t, abs=1e-14)
    flat = curves.Keyframes([0.0, 1.0, 2.0, 3.0], [0.2, 0.8, 0.8, 0.1])
    assert flat.many(np.linspace(1.0, 2.0, 11)) == pytest.approx(np.full(11, 0.8), abs=1e-15)


def test_pchip_slopes_match_the_textbook_rule() -> None:
    # Interior slope: weighted harmonic mean of the secants; zero at a turning point.
    xs, ys = [0.0, 1.0, 3.0, 4.0], [0.0, 0.5, 1.0, 0.2]
    m = curves.pchip_slopes(xs, ys)
    d0, d1 = 0.5, 0.25
    w1, w2 = 2 * 2.0 + 1.0, 2.0 + 2 * 1.0
    assert m[1] == pytest.approx((w1 + w2) / (w1 / d0 + w2 / d1))
    assert m[2] == 0.0


def test_track_lays_segments_end_to_end_and_holds_its_ends() -> None:
    track = curves.Track([curves.LinearTo(0.2, 0.6, 1.0), curves.Hold(0.6, 0.5), curves.LinearTo(0.6, 0.1, 2.0)])
    assert track.end == 3.5
    assert track.at(-1.0) == 0.2 and track.at(0.5) == pytest.approx(0.4)
    assert track.at(1.2) == 0.6 and track.at(2.5) == pytest.approx(0.35)
    assert track.at(3.5) == 0.1 and track.at(99.0) == 0.1
    ts = np.linspace(-1.0, 5.0, 601)
    assert np.max(np.abs(track.many(ts) - np.array([track.at(float(t)) for t in ts]))) <= 1e-12


def _any_segment(rng: np.random.Generator, kind: int) -> curves.Segment:
    """A segment of each kind, with values that leave [0, 1] now and then (the clamp must act)."""
    d = float(rng.choice([0.1, 0.5, 1.0, 1.3, 1.0 / 3.0]))
    a, b = float(rng.uniform(-0.2, 1.2)), float(rng.uniform(-0.2, 1.2))
    makers = [
        lambda: curves.Hold(float(rng.choice([0.0, 0.5, 1.2, -0.1])), d),
        lambda: curves.LinearTo(a, b, d),
        lambda: curves.ExpTo(a, b, d, float(rng.uniform(0.05, 3.0))),
        lambda: curves.LogTo(a, b, d, float(rng.uniform(0.05, 3.0))),
        lambda: curves.PowerTo(a, b, d, float(rng.uniform(0.2, 3.0))),
        lambda: curves.CosineTo(a, b, d, float(rng.choice([0.5, 1.0, 0.3]))),
        lambda: curves.SineTo(a, b, d, float(rng.choice([0.25, 0.5, 0.3]))),
        lambda: curves.PaperLinear(a, float(rng.uniform(-1.0, 1.0)), d),
        lambda: curves.Periodic(bool(rng.integers(2)), 0.5, 0.7, float(rng.uniform(0.1, 2.0)), 0.3, d),
    ]
    if kind == len(makers):
        xs = [0.0, *np.cumsum(rng.uniform(0.05, 0.5, int(rng.integers(1, 5)))).tolist()]
        return curves.Keyframes(xs, rng.uniform(-0.2, 1.2, len(xs)).tolist())
    return makers[kind]()


def test_sorted_track_path_matches_the_unsorted_one_and_the_tick_path() -> None:
    """``Track.many`` on sorted times (segments written in place, the row clamped once, keyframe
    intervals as slices) gives what the general path and ``at`` give, at every segment boundary,
    keyframe knot and the ends, with the clamp to [0, 1] and the exact ends of cosine and sine."""
    rng = np.random.default_rng(11)
    for _ in range(60):
        segs = [_any_segment(rng, int(rng.integers(10))) for _ in range(int(rng.integers(1, 7)))]
        track = curves.Track(segs)
        knots = [start + x for start, seg in zip(track.starts, segs, strict=True)
                 if isinstance(seg, curves.Keyframes) for x in seg.xs]
        edges = np.array([*track.starts, track.end, *knots])
        ts = np.sort(np.concatenate([np.linspace(-0.3, track.end + 0.3, 701), edges,
                                     np.nextafter(edges, -1.0), np.nextafter(edges, 10.0)]))
        fast = track.many(ts, ascending=True)
        general = track.many(ts[::-1].copy())[::-1]
        scalar = np.array([track.at(float(t)) for t in ts])
        assert_close(fast, general, U_TOL, "sorted vs general path")
        assert_close(fast, scalar, 1e-12, "sorted path vs at()")
        assert fast.min() >= 0.0 and fast.max() <= 1.0


def test_the_in_place_shape_steps_are_w_many_and_hermite() -> None:
    """The sorted-slice path's ``_w_in_place`` of every end-point shape and ``_hermite_into`` compute
    what ``w_many`` and ``_hermite`` do (the same steps, in place), the ends included."""
    s = np.concatenate([np.linspace(0.0, 1.0, 1001), [1e-300, 0.5 - 1e-16]])
    shapes = [curves.LinearTo(0.2, 0.9, 2.0), curves.ExpTo(0.2, 0.9, 2.0, 0.4), curves.LogTo(0.9, 0.1, 2.0, 0.3),
              curves.PowerTo(0.1, 0.8, 2.0, 0.6), curves.CosineTo(0.2, 0.7, 2.0, 1.5),
              curves.SineTo(0.3, 0.6, 2.0, 0.75)]
    for seg in shapes:
        mine = s.copy()
        seg._w_in_place(mine)
        assert_close(mine, seg.w_many(s.copy()), U_TOL, f"{seg.shape}: w in place")
        out = np.empty(s.shape)
        seg._raw_into(s * seg.duration, out)
        assert_close(out, seg.raw_many(s * seg.duration), U_TOL, f"{seg.shape}: the formula into a row")
    out = np.empty(s.shape)
    curves._hermite_into(s.copy(), 0.7, 0.2, 0.9, 1.5, -0.4, out)
    assert_close(out, curves._hermite(s, 0.7, 0.2, 0.9, 1.5, -0.4), U_TOL, "hermite into")
