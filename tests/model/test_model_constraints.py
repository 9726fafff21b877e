"""Constraint application (docs/design.md §2): feasible, identity on feasible input, deterministic,
idempotent, continuous — over random hands' postures — and the paper's limits on the default hand."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from floats import THETA_TOL_DEG, assert_close, tied_rows
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from controller.errors import UserError
from controller.model.constraints import Constraints, CouplingSpec
from controller.model.hand import default_hand_path, load_hand
from controller.model.pwlinear import PiecewiseLinear
from controller.names import CHANNEL_INDEX, CHANNELS, LONG_FINGERS

N = len(CHANNELS)
CI = CHANNEL_INDEX


@pytest.fixture(scope="module")
def hand():
    return load_hand(default_hand_path())


# ------------------------------------------------------------------------------ random hands
@st.composite
def tables(draw, lo_x: float, hi_x: float, y0_range: tuple[float, float], monotone: int = 0):
    """A piecewise-linear table over roughly [lo_x, hi_x] with |slope| <= 0.85 (strictly monotone if asked)."""
    n = draw(st.integers(2, 4))
    cover = monotone != 0 or draw(st.booleans())
    if cover:
        xs = sorted(draw(st.lists(st.floats(lo_x, hi_x), min_size=n - 2, max_size=n - 2, unique=True)))
        xs = [lo_x - draw(st.floats(0, 10))] + [x for x in xs if lo_x < x < hi_x] + [hi_x + draw(st.floats(0, 10))]
    else:
        xs = sorted(draw(st.lists(st.floats(lo_x - 10, hi_x + 10), min_size=n, max_size=n, unique=True)))
    xs = [x for i, x in enumerate(xs) if i == 0 or x - xs[i - 1] > 1e-3]
    assume(len(xs) >= 2)
    y = draw(st.floats(*y0_range))
    ys = [y]
    for a, b in zip(xs, xs[1:], strict=False):
        slope = monotone * draw(st.floats(0.05, 0.85)) if monotone else draw(st.floats(-0.85, 0.85))
        y += slope * (b - a)
        ys.append(y)
    return PiecewiseLinear(xs, ys)


@st.composite
def random_constraints(draw):
    tmin = [draw(st.floats(-40, 0)) for _ in range(N)]
    tmax = [draw(st.floats(20, 150)) for _ in range(N)]
    specs = []
    pool = draw(st.lists(st.integers(0, N - 1), min_size=2, max_size=N, unique=True))  # small pools: loops
    for k in range(draw(st.integers(0, 8))):
        j = draw(st.sampled_from(pool))
        o = draw(st.sampled_from(pool).filter(lambda x: x != j))
        mode = draw(st.sampled_from(["block", "block", "drag"]))
        span = tmax[j] - tmin[j]
        mono = draw(st.sampled_from([1, -1])) if mode == "drag" else 0
        sides = draw(st.sampled_from(["lo", "hi", "both"]))
        lo = hi = None
        if sides in ("hi", "both"):
            hi = draw(tables(tmin[o], tmax[o], (tmin[j] + 0.5 * span, tmax[j] + 20), mono))
        if sides in ("lo", "both"):
            lo = draw(tables(tmin[o], tmax[o], (tmin[j] - 20, tmin[j] + 0.4 * span), mono))
        specs.append(CouplingSpec(CHANNELS[j], CHANNELS[o], lo, hi, mode, name=f"c{k}"))
    try:
        return Constraints(tmin, tmax, specs)
    except UserError:
        assume(False)


@st.composite
def hands_and_postures(draw, count: int = 6):
    cons = draw(random_constraints())
    rows = []
    for _ in range(count):
        rows.append([draw(st.floats(lo - 30, hi + 30)) for lo, hi in zip(cons.theta_min, cons.theta_max, strict=False)])
    return cons, np.array(rows)


PROPS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@PROPS
@given(hands_and_postures())
def test_output_is_feasible(case):
    cons, postures = case
    out, active = cons.apply(postures)
    assert out.shape == postures.shape and active.shape == (len(postures), len(cons.names))
    for row in out:
        assert cons.violations(row, tol=1e-9) == []


@PROPS
@given(hands_and_postures())
def test_feasible_input_is_returned_exactly(case):
    cons, postures = case
    out, _ = cons.apply(postures)
    for row in list(out) + list(np.clip(postures, cons.theta_min, cons.theta_max)):
        if cons.violations(row, tol=0.0):
            continue                                    # not exactly feasible: nothing to claim
        tick, names = cons.apply_tick(list(row))
        assert tick == list(row) and names == ()
        again, active = cons.apply(row[None, :])
        assert np.array_equal(again[0], row) and not active.any()


@PROPS
@given(hands_and_postures())
def test_deterministic_idempotent_and_paths_agree(case):
    cons, postures = case
    out, active = cons.apply(postures)
    out2, active2 = cons.apply(postures.copy())
    assert np.array_equal(out, out2) and np.array_equal(active, active2)
    again, _ = cons.apply(out)
    assert np.allclose(again, out, rtol=0, atol=1e-11)
    assert_tick_path_agrees(cons, postures, out, active)


def assert_tick_path_agrees(cons: Constraints, postures: np.ndarray, out: np.ndarray, active: np.ndarray) -> None:
    """apply_tick row by row gives apply's postures to rounding (the same arithmetic, but np.interp may
    fuse a multiply-add where Python does not: tests/floats.py) and its active names but at a tie."""
    ticks = [cons.apply_tick(list(row)) for row in postures]
    tick_out = np.array([t for t, _ in ticks])
    assert_close(tick_out, out, THETA_TOL_DEG, "apply_tick vs apply")
    tied = tied_rows(postures, out, cons.theta_min, cons.theta_max)
    tied |= tied_rows(postures, tick_out, cons.theta_min, cons.theta_max)
    for i, (_, names) in enumerate(ticks):
        if not tied[i]:
            assert names == tuple(cons.names[k] for k in np.nonzero(active[i])[0])


@PROPS
@given(hands_and_postures(count=3), st.floats(1e-6, 1.0), st.randoms(use_true_random=False))
def test_continuous_with_the_documented_lipschitz_bound(case, scale, rnd):
    cons, postures = case
    delta = np.array([[rnd.uniform(-scale, scale) for _ in range(N)] for _ in postures])
    a, _ = cons.apply(postures)
    b, _ = cons.apply(postures + delta)
    moved = np.abs(a - b).max(axis=1)
    assert np.all(moved <= cons.lipschitz_bound * np.abs(delta).max(axis=1) + 1e-9)


@PROPS
@given(hands_and_postures())
def test_active_constraints_are_the_ones_that_bind(case):
    cons, postures = case
    out, active = cons.apply(postures)
    want = np.clip(postures, cons.theta_min, cons.theta_max)
    for i, row in enumerate(out):
        names = {cons.names[k] for k in np.nonzero(active[i])[0]}
        for j, ch in enumerate(CHANNELS):
            if postures[i, j] > cons.theta_max[j] and row[j] == cons.theta_max[j]:
                assert f"{ch}<=max" in names
            if postures[i, j] < cons.theta_min[j] and row[j] == cons.theta_min[j]:
                assert f"{ch}>=min" in names
        if not any(s.mode == "drag" for s in cons.couplings):
            for j, ch in enumerate(CHANNELS):
                if row[j] != want[i, j]:               # a coupling moved it: one of its couplings is named
                    assert any(s.joint == ch and s.display_name() in names for s in cons.couplings)


# ------------------------------------------------------------------------------ the default hand
def posture(**fingers: str) -> list[float]:
    """Degrees for letters per long finger: E extended, F flexed, H hook (thumb open)."""
    shapes = {"E": (0.0, 0.0, 0.0), "F": (75.0, 95.0, 95.0 * 2 / 3), "H": (0.0, 100.0, 100.0 * 2 / 3),
              "X": (90.0, 110.0, 110.0 * 2 / 3)}
    theta = [0.0] * N
    for finger, letter in fingers.items():
        for joint, value in zip(("mcp", "pip", "dip"), shapes[letter], strict=False):
            theta[CI[f"{finger}.{joint}"]] = value
    return theta


def test_every_four_finger_letter_combination_is_feasible(hand):
    """Numbers 1-4, 6, 8-10, ASL B/I/U/X/I-love-you ... : all 81 E/F/H shapes, and the full fist."""
    for letters in itertools.product("EFH", repeat=4):
        theta = posture(**dict(zip(LONG_FINGERS, letters, strict=False)))
        assert hand.constraints.violations(theta, tol=0) == [], letters
        assert hand.constraints.apply_tick(theta) == (theta, ())
    fist = posture(index="X", middle="X", ring="X", little="X")
    assert hand.constraints.apply_tick(fist) == (fist, ())


def test_a_full_flexion_beside_a_straight_finger_stays_a_clear_F(hand):
    for letters in ("EXXX", "EEXX", "XXXE", "XEXE", "EXXE"):
        theta = posture(**dict(zip(LONG_FINGERS, letters, strict=False)))
        out, _ = hand.constraints.apply_tick(theta)
        for finger, letter in zip(LONG_FINGERS, letters, strict=False):
            mcp, pip = out[CI[f"{finger}.mcp"]], out[CI[f"{finger}.pip"]]
            if letter == "X":
                assert mcp >= 78 and pip == 110
            else:
                assert mcp == 0 and pip == 0


def test_paper_single_finger_limits(hand):
    k, cons = hand.kinematics, hand.constraints
    u = list(hand.u0)
    u[CI["index.mcp"]] = 1.0                            # drive the mcp tendon fully, pip and middle open
    out, active = cons.apply_tick(k.theta_deg_tick(u))
    assert out[CI["index.mcp"]] == pytest.approx(70.31, abs=0.005)
    assert k.u_from_theta_tick(out)[CI["index.mcp"]] == pytest.approx(8 / 11, abs=2e-5)
    assert active == ("index.mcp<=f(index.pip)",)
    u[CI["index.pip"]] = 2 / 3                          # pip flexed to u 2/3 (76.15°): mcp reaches 17/22
    out, _ = cons.apply_tick(k.theta_deg_tick(u))
    assert out[CI["index.mcp"]] == pytest.approx(73.88, abs=0.005)
    assert k.u_from_theta_tick(out)[CI["index.mcp"]] == pytest.approx(17 / 22, abs=2e-5)
    fist = cons.apply_tick(k.theta_deg_tick([1.0] * N))[0]
    for finger in LONG_FINGERS:
        assert fist[CI[f"{finger}.mcp"]] == pytest.approx(90, abs=1e-9)


def test_the_papers_end_postures_are_just_feasible(hand):
    k, cons = hand.kinematics, hand.constraints
    u = list(hand.u0)
    u[CI["index.mcp"]] = 8 / 11
    assert cons.violations(k.theta_deg_tick(u), tol=0) == []
    u[CI["index.mcp"]], u[CI["index.pip"]] = 17 / 22, 2 / 3
    assert cons.violations(k.theta_deg_tick(u), tol=0) == []


def test_inhibition_and_promotion_between_neighbours(hand):
    cons = hand.constraints
    theta = posture(index="X")
    theta[CI["middle.mcp"]] = -20.0                     # middle hyperextended: index mcp inhibited
    out, active = cons.apply_tick(theta)
    assert out[CI["index.mcp"]] < 80                    # 85 with the middle straight
    assert -20 < out[CI["middle.mcp"]] < -8             # and the flexed index limits the hyperextension
    assert "g(middle.mcp)<=index.mcp<=f(middle.mcp)" in active
    assert "g(index.mcp)<=middle.mcp<=f(index.mcp)" in active
    theta[CI["middle.mcp"]] = 40.0                      # middle flexed: index reaches its full 90
    out, _ = cons.apply_tick(theta)
    assert out[CI["index.mcp"]] == 90.0


def test_static_limits_clamp_and_report(hand):
    cons = hand.constraints
    theta = [0.0] * N
    theta[CI["thumb.ip"]] = 200.0
    theta[CI["ring.dip"]] = -50.0
    out, active = cons.apply_tick(theta)
    assert out[CI["thumb.ip"]] == hand.theta_max_deg[CI["thumb.ip"]]
    assert out[CI["ring.dip"]] == hand.theta_min_deg[CI["ring.dip"]]
    assert active == ("thumb.ip<=max", "ring.dip>=min")
    assert [v[0] for v in cons.violations(theta)] == ["thumb.ip<=max", "ring.dip>=min"]


def test_nan_and_wrong_length_are_refused(hand):
    with pytest.raises(ValueError):
        hand.constraints.apply_tick([float("nan")] + [0.0] * (N - 1))
    with pytest.raises(ValueError):
        hand.constraints.apply(np.full((2, N), np.nan))
    with pytest.raises(ValueError):
        hand.constraints.apply_tick([0.0] * (N - 1))
    with pytest.raises(ValueError):
        hand.constraints.apply(np.zeros((3, N - 1)))


def test_mutual_loop_is_solved_exactly(hand):
    """index flexed against a hyperextended middle, middle pushed by the flexed index: both bind."""
    cons = hand.constraints
    theta = posture(index="X")
    theta[CI["middle.mcp"]] = -20.0
    theta[CI["middle.pip"]] = 0.0
    out, _ = cons.apply_tick(theta)
    idx, mid = out[CI["index.mcp"]], out[CI["middle.mcp"]]
    hi = cons.couplings[[s.display_name() for s in cons.couplings].index("g(middle.mcp)<=index.mcp<=f(middle.mcp)")].hi
    lo = cons.couplings[[s.display_name() for s in cons.couplings].index("g(index.mcp)<=middle.mcp<=f(index.mcp)")].lo
    assert idx == pytest.approx(hi(mid), abs=1e-12)
    assert mid == pytest.approx(max(-20.0, lo(idx)), abs=1e-12)


# ------------------------------------------------------------------------------ drag mode
def _table(points):
    return PiecewiseLinear([p[0] for p in points], [p[1] for p in points])


def test_drag_moves_the_neighbour_instead_of_blocking():
    tmin, tmax = [-20.0] * N, [90.0] * N
    hi = _table([(-20, 60), (0, 80), (20, 90), (90, 100)])
    block = Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", None, hi, "block")])
    drag = Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", None, hi, "drag")])
    theta = [0.0] * N
    theta[CI["index.mcp"]] = 90.0
    out_b, active_b = block.apply_tick(theta)
    assert out_b[CI["index.mcp"]] == 80.0 and out_b[CI["middle.mcp"]] == 0.0
    out_d, active_d = drag.apply_tick(theta)
    assert out_d[CI["index.mcp"]] == 90.0 and out_d[CI["middle.mcp"]] == pytest.approx(20.0)
    assert active_b == active_d == ("index.mcp<=f(middle.mcp)",)
    vec, act = drag.apply(np.array([theta]))
    assert_close(vec[0], out_d, THETA_TOL_DEG, "apply vs apply_tick")
    assert act[0, drag.index_of("index.mcp<=f(middle.mcp)")]
    theta[CI["index.mcp"]] = 50.0                       # feasible: nothing is dragged
    assert drag.apply_tick(theta) == (theta, ())


def test_drag_is_continuous_across_the_bound():
    tmin, tmax = [-20.0] * N, [90.0] * N
    hi = _table([(-20, 60), (0, 80), (20, 90), (90, 100)])
    drag = Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", None, hi, "drag")])
    rows = np.zeros((2001, N))
    rows[:, CI["index.mcp"]] = np.linspace(70, 90, 2001)
    out, _ = drag.apply(rows)
    assert np.abs(np.diff(out[:, CI["middle.mcp"]])).max() <= 0.02 + 1e-9     # index step 0.01 / slope 0.5


def test_default_hand_also_validates_with_global_drag(tmp_path):
    text = default_hand_path().read_text().replace("  mode: block\n  list:", "  mode: drag\n  list:", 1)
    assert "mode: drag" in text
    path = tmp_path / "hand-drag.yaml"
    path.write_text(text)
    hand = load_hand(path)
    theta = posture(index="X")
    out, _active = hand.constraints.apply_tick(theta)
    assert out[CI["index.mcp"]] == 90.0 and out[CI["middle.mcp"]] > 0      # middle dragged along
    assert hand.constraints.violations(out, tol=1e-9) == []


# ------------------------------------------------------------------------------ rejected sets
def test_loop_too_steep_is_rejected_naming_it():
    steep = _table([(-20, 50), (90, 150)])              # slope 0.91 both ways: 0.83 > ... fine; make it 1
    one = _table([(-20, -20), (90, 90)])
    with pytest.raises(UserError, match="loop index.mcp -> middle.mcp -> index.mcp"):
        Constraints([-20.0] * N, [90.0] * N, [CouplingSpec("index.mcp", "middle.mcp", None, one),
                                              CouplingSpec("middle.mcp", "index.mcp", None, one)])
    Constraints([-20.0] * N, [200.0] * N, [CouplingSpec("index.mcp", "middle.mcp", None, steep)])


def test_empty_range_for_some_posture_is_rejected():
    tmin, tmax = [-20.0] * N, [90.0] * N
    lo = _table([(-20, -20), (90, 40)])
    hi = _table([(-20, 30), (90, 90)])                  # both by middle: fine pointwise (lo < hi)
    Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", lo, hi)])
    hi_pip = _table([(-20, 30), (90, 30)])              # by pip: with middle at 90 (lo 40) and any pip: empty
    with pytest.raises(UserError, match="no feasible angle"):
        Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", lo, None),
                                 CouplingSpec("index.mcp", "index.pip", None, hi_pip)])
    with pytest.raises(UserError, match="lo 50 exceeds hi 40"):
        Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", _table([(0, 0), (90, 50)]),
                                              _table([(0, 10), (90, 40)]))])
    with pytest.raises(UserError, match="below index.mcp's static minimum"):
        Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", None, _table([(0, -30), (90, 50)]))])
    with pytest.raises(UserError, match="above index.mcp's static maximum"):
        Constraints(tmin, tmax, [CouplingSpec("index.mcp", "middle.mcp", _table([(0, 0), (90, 95)]), None)])


def test_drag_needs_a_strictly_monotone_table():
    flat = _table([(0, 80), (20, 90)])                  # flat beyond the ends over middle's [-20, 90]
    with pytest.raises(UserError, match="strictly increasing or decreasing"):
        Constraints([-20.0] * N, [90.0] * N, [CouplingSpec("index.mcp", "middle.mcp", None, flat, "drag")])


def test_bad_specs_are_rejected():
    tmin, tmax = [-20.0] * N, [90.0] * N
    t = _table([(0, 80), (20, 90)])
    for spec, fragment in [
        (CouplingSpec("index.mcp", "index.mcp", None, t), "by itself"),
        (CouplingSpec("index.knuckle", "index.pip", None, t), "unknown joint"),
        (CouplingSpec("index.mcp", "index.pip", None, None), "lo: or hi:"),
        (CouplingSpec("index.mcp", "index.pip", None, t, mode="slide"), "mode must be"),
    ]:
        with pytest.raises(UserError, match=fragment):
            Constraints(tmin, tmax, [spec])
    with pytest.raises(UserError, match="duplicate constraint name"):
        Constraints(tmin, tmax, [CouplingSpec("index.mcp", "index.pip", None, t),
                                 CouplingSpec("index.mcp", "index.pip", None, t)])


# ------------------------------------------------------------------------------ deeper search (slow)
@pytest.mark.slow
@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(hands_and_postures(count=4), st.floats(1e-6, 1.0), st.randoms(use_true_random=False))
def test_all_properties_deep(case, scale, rnd):
    """Every property at once over many more random hands (run with -m slow)."""
    cons, postures = case
    out, active = cons.apply(postures)
    assert_tick_path_agrees(cons, postures, out, active)
    for row in out:
        assert cons.violations(row, tol=1e-9) == []
        if not cons.violations(row, tol=0.0):
            assert cons.apply_tick(list(row)) == (list(row), ())
    assert np.allclose(cons.apply(out)[0], out, rtol=0, atol=1e-11)
    delta = np.array([[rnd.uniform(-scale, scale) for _ in range(N)] for _ in postures])
    moved = np.abs(cons.apply(postures + delta)[0] - out).max(axis=1)
    assert np.all(moved <= cons.lipschitz_bound * np.abs(delta).max(axis=1) + 1e-9)
