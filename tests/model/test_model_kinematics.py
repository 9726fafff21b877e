"""u ↔ θ (docs/design.md §2): the paper's eq. (3) with its literal constants, check values, exact inverse."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from floats import THETA_TOL_DEG, U_TOL, assert_close
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.model.hand import default_hand_path, load_hand
from controller.model.kinematics import JointGeometry, Kinematics
from controller.names import CHANNEL_INDEX, CHANNELS

MCP, PIP, DIP = CHANNEL_INDEX["index.mcp"], CHANNEL_INDEX["index.pip"], CHANNEL_INDEX["index.dip"]


@pytest.fixture(scope="module")
def hand():
    return load_hand(default_hand_path())


def paper_eq3(joint: str, chord: float, L: float, s: float) -> float:
    """The paper's eq. (3) verbatim: θ = arccos(k ℓ² − c) with its printed constants (degrees)."""
    if joint == "mcp":
        x = 4 * chord**2 / (3 * s * L) - 2329 / 2160
    elif joint == "pip":
        x = 80 * chord**2 / (3 * L**2) - 61 / 60
    else:
        x = 200 * chord**2 / (3 * L**2) - 5 / 3
    return math.degrees(math.acos(max(-1.0, min(1.0, x))))


def test_eq3_constants_are_the_chord_geometry_at_s_5L_9():
    L = Fraction(1)
    s = Fraction(5, 9) * L
    ab = {"mcp": (s, Fraction(3, 8) * L), "pip": (L / 8, Fraction(3, 20) * L), "dip": (Fraction(3, 20) * L, L / 20)}
    printed_c = {"mcp": Fraction(2329, 2160), "pip": Fraction(61, 60), "dip": Fraction(5, 3)}
    printed_k = {"mcp": 4 / (3 * s * L), "pip": Fraction(80, 3) / L**2, "dip": Fraction(200, 3) / L**2}
    for joint, (a, b) in ab.items():
        assert (a * a + b * b) / (2 * a * b) == printed_c[joint]
        assert 1 / (2 * a * b) == printed_k[joint]


def test_geometry_from_the_default_config_matches_the_paper(hand):
    L = hand.fingers["index"].length_mm
    assert hand.fingers["index"].s_mm == pytest.approx(5 * L / 9)
    expected = {"mcp": (5 * L / 9, 3 * L / 8), "pip": (L / 8, 3 * L / 20), "dip": (3 * L / 20, L / 20)}
    for joint, (a, b) in expected.items():
        spec = hand.joints[f"index.{joint}"]
        assert spec.a_mm == pytest.approx(a, rel=1e-15) and spec.b_mm == pytest.approx(b, rel=1e-15)


@pytest.mark.parametrize("joint", ["mcp", "pip", "dip"])
def test_flexion_branch_reproduces_eq3_literally(hand, joint):
    """For chords between ℓ(0) and ℓ(θ_max), the model's θ(u) equals eq. (3) with its printed constants."""
    idx = CHANNEL_INDEX[f"index.{joint}"]
    spec = hand.joints[f"index.{joint}"]
    geo = hand.kinematics.joints[idx]
    L, s = hand.fingers["index"].length_mm, hand.fingers["index"].s_mm
    ell0, ellmax = geo.chord_open_mm, geo.chord_mm(spec.max_deg)
    for chord in np.linspace(ellmax, ell0, 41):
        u = spec.u0 + (ell0 - chord) / (ell0 - ellmax) * (1 - spec.u0)      # the normalisation, eq. (4)
        uvec = np.array(hand.u0)
        uvec[idx] = u
        got = hand.kinematics.theta_deg(uvec)[idx]
        assert got == pytest.approx(paper_eq3(joint, chord, L, s), abs=2e-6)  # acos near 1 loses digits


def test_check_values(hand):
    k = hand.kinematics
    u = np.array(hand.u0)
    u[MCP], u[PIP] = 8 / 11, 2 / 3
    theta = k.theta_deg(u)
    assert round(theta[MCP], 2) == 70.31
    assert round(theta[PIP], 2) == 76.15
    u[MCP] = 17 / 22
    assert round(k.theta_deg(u)[MCP], 2) == 73.88
    # exact: u = 1 selects θ_max, u = 0 gives 1·θ_min, u0 gives asin(0) = 0 and 0° gives u0 (tan(0) = 0)
    assert np.array_equal(k.theta_deg(np.ones(15)), hand.theta_max_deg)
    assert k.theta_deg_tick([1.0] * 15) == list(hand.theta_max_deg)
    assert np.all(k.u_from_theta(hand.theta_max_deg) <= 1.0)
    assert np.array_equal(k.theta_deg(np.zeros(15)), hand.theta_min_deg)
    assert np.array_equal(k.theta_deg(hand.u0), np.zeros(15))            # the open hand is exactly 0°
    assert np.array_equal(k.u_from_theta(np.zeros(15)), hand.u0)


def test_the_angle_depends_on_ratios_not_on_length():
    small = Kinematics([JointGeometry(5 * 10 / 9, 30 / 8, 3 / 11, -20, 90)] * 15)
    large = Kinematics([JointGeometry(5 * 80 / 9, 240 / 8, 3 / 11, -20, 90)] * 15)
    u = np.linspace(0, 1, 15)
    assert np.allclose(small.theta_deg(u), large.theta_deg(u), rtol=0, atol=1e-12)


def test_the_thumb_uses_its_own_ranges(hand):
    for ch in ("thumb.cmc", "thumb.mcp", "thumb.ip"):
        i = CHANNEL_INDEX[ch]
        u = np.array(hand.u0)
        u[i] = 1.0
        assert hand.kinematics.theta_deg(u)[i] == pytest.approx(hand.joints[ch].max_deg, abs=1e-9)
        u[i] = 0.0
        assert hand.kinematics.theta_deg(u)[i] == hand.joints[ch].min_deg


def test_out_of_range_u_is_clamped_and_nan_refused(hand):
    k = hand.kinematics
    u = np.full(15, 1.5)
    assert np.allclose(k.theta_deg(u), hand.theta_max_deg, atol=1e-9)
    assert k.theta_deg_tick([-1.0] * 15) == list(hand.theta_min_deg)
    bad = list(hand.u0)
    bad[4] = float("nan")
    with pytest.raises(ValueError):
        k.theta_deg(np.array(bad))
    with pytest.raises(ValueError):
        k.theta_deg_tick(bad)
    with pytest.raises(ValueError):
        k.u_from_theta_tick(bad)
    with pytest.raises(ValueError):
        k.theta_deg_tick([0.5] * 14)
    with pytest.raises(ValueError):
        k.theta_deg(np.zeros((3, 14)))


def test_vectorized_accepts_any_leading_shape(hand):
    u = np.random.default_rng(3).uniform(0, 1, size=(4, 5, 15))
    theta = hand.kinematics.theta_deg(u)
    assert theta.shape == u.shape
    assert_close(theta[2, 3], hand.kinematics.theta_deg(u[2, 3]), THETA_TOL_DEG, "one row vs a block")  # SIMD tails
    assert np.allclose(hand.kinematics.u_from_theta(theta), u, rtol=0, atol=1e-12)


# ------------------------------------------------------------------------------ random hands
@st.composite
def joint_geometries(draw):
    L = draw(st.floats(10, 200))
    a = draw(st.floats(0.05, 2.0)) * L
    b = draw(st.floats(0.05, 2.0)) * L
    u0 = draw(st.floats(0.02, 0.98))
    tmin = draw(st.sampled_from([0.0]) | st.floats(-60, -0.01))
    tmax = draw(st.floats(5, 170))
    return JointGeometry(a, b, u0, tmin, tmax)


random_kinematics = st.lists(joint_geometries(), min_size=15, max_size=15).map(Kinematics)


@settings(max_examples=60, deadline=None)
@given(random_kinematics, st.lists(st.floats(0, 1), min_size=15, max_size=15))
def test_inverse_is_exact_on_random_hands(kin, u):
    theta = kin.theta_deg(np.array(u))
    back = kin.u_from_theta(theta)
    for i, g in enumerate(kin.joints):
        if g.theta_min_deg == 0 and u[i] < g.u0:
            assert theta[i] == 0 and back[i] == g.u0          # no extension range: [0, u0] all map to 0°
        else:
            assert back[i] == pytest.approx(u[i], abs=1e-9)
    again = kin.theta_deg(back)
    assert np.allclose(again, theta, rtol=0, atol=1e-7)
    assert np.all(theta >= [g.theta_min_deg for g in kin.joints])
    assert np.all(theta <= [g.theta_max_deg + 1e-9 for g in kin.joints])


@settings(max_examples=60, deadline=None)
@given(random_kinematics, st.lists(st.floats(0, 1), min_size=15, max_size=15))
def test_tick_path_equals_vectorized(kin, u):
    vec = kin.theta_deg(np.array(u))
    tick = kin.theta_deg_tick(u)
    assert_close(tick, vec, THETA_TOL_DEG, "θ tick vs vectorized")      # numpy's SIMD asin vs libm
    theta = list(vec)
    assert_close(kin.u_from_theta_tick(theta), kin.u_from_theta(vec), U_TOL, "u tick vs vectorized")  # tan


@settings(max_examples=40, deadline=None)
@given(joint_geometries())
def test_monotone_and_continuous_at_u0(g):
    kin = Kinematics([g] * 15)
    u = np.unique(np.concatenate([np.linspace(0, 1, 2001), [g.u0]]))
    theta = kin.theta_deg(np.repeat(u[:, None], 15, axis=1))[:, 0]
    steps = np.diff(theta)
    if g.theta_min_deg < 0:
        assert np.all(steps > 0)                                      # strictly increasing
    else:
        assert np.all(steps[u[1:] > g.u0] > 0) and np.all(steps >= 0)
    # No jump where the branches meet. The extension branch is linear; the chord barely shortens for
    # small flexion (dℓ/dθ = 0 at θ = 0), so the flexion branch leaves u0 like a square root:
    # θ ≈ 2 sqrt(d ℓ(0) / (2ab)) rad for a chord shortening d = (u - u0) ℓ-range / (1 - u0).
    rate = g.shortening_max_mm / (1 - g.u0)
    for eps in (1e-3, 1e-6, 1e-9, 1e-12):
        up, down = g.u0 + eps, g.u0 - eps
        flex = kin.theta_deg(np.full(15, up))[0]
        ext = kin.theta_deg(np.full(15, down))[0]
        root = math.sqrt((up - g.u0) * rate * g.chord_open_mm / (2 * g.a_mm * g.b_mm))
        assert 0 < flex <= math.degrees(math.pi * root)                  # asin x <= πx/2 on [0, 1]
        if eps <= 1e-6:
            assert flex <= 1.001 * math.degrees(2 * root)                # asin x ≈ x for small x
        assert abs(ext) <= abs(g.theta_min_deg) / g.u0 * (g.u0 - down) * (1 + 1e-6)
    assert kin.theta_deg(np.full(15, g.u0))[0] == 0.0


@pytest.mark.parametrize("kwargs, fragment", [
    ({"a_mm": 0.0}, "attachment"),
    ({"u0": 1.0}, "u0"),
    ({"theta_min_deg": 1.0}, "theta_min"),
    ({"theta_max_deg": 180.0}, "180"),
    ({"theta_min_deg": -1e-9}, "theta_min"),
    ({"theta_max_deg": 1e-3}, "theta_max"),
])
def test_joint_geometry_rejects_impossible_values(kwargs, fragment):
    base = dict(a_mm=10.0, b_mm=5.0, u0=0.3, theta_min_deg=-10.0, theta_max_deg=90.0)
    base.update(kwargs)
    with pytest.raises(ValueError, match=fragment):
        JointGeometry(**base)


def test_chord_formula_and_shortening(hand):
    geo = hand.kinematics.joints[MCP]
    for theta in (0.0, 30.0, 90.0):
        a, b = geo.a_mm, geo.b_mm
        assert geo.chord_mm(theta) == pytest.approx(math.sqrt(a * a + b * b + 2 * a * b * math.cos(math.radians(theta))))
    assert geo.shortening_max_mm == pytest.approx(geo.chord_open_mm - geo.chord_mm(geo.theta_max_deg), rel=1e-12)
    assert len(CHANNELS) == len(hand.kinematics.joints)


@st.composite
def random_hand_texts(draw):
    """A whole hand config with random L, s, bone and attachment ratios, u0 and limits."""
    from controller.names import FINGERS, joints_of

    pos = st.floats(0.2, 10)
    lines = ["fingers:"]
    for finger in FINGERS:
        L = draw(st.floats(20, 120))
        lines += [f"  {finger}:", f"    length_mm: {L!r}", f"    s_mm: {draw(st.floats(0.1, 2.0)) * L!r}",
                  f"    bone_ratio: [{draw(pos)!r}, {draw(pos)!r}, {draw(pos)!r}]", "    attach_ratio:"]
        for joint in joints_of(finger):
            lines.append(f"      {joint}: [{draw(pos)!r}, {draw(pos)!r}]")
        lines.append("    joints:")
        for joint in joints_of(finger):
            tmin = draw(st.sampled_from([0.0]) | st.floats(-60, -0.01))
            lines.append(f"      {joint}: {{u0: {draw(st.floats(0.05, 0.95))!r}, min_deg: {tmin!r}, "
                         f"max_deg: {draw(st.floats(10, 170))!r}, max_speed_dps: 100}}")
    return "\n".join(lines) + "\n"


@settings(max_examples=40, deadline=None)
@given(random_hand_texts(), st.lists(st.floats(0, 1), min_size=15, max_size=15))
def test_inverse_is_exact_on_random_loaded_hands(text, u):
    from controller.model.hand import loads_hand

    hand = loads_hand(text, "random-hand.yaml")
    kin = hand.kinematics
    theta = kin.theta_deg(np.array(u))
    back = kin.u_from_theta(theta)
    for i, ch in enumerate(CHANNELS):
        spec = hand.joints[ch]
        if spec.min_deg == 0 and u[i] < spec.u0:
            assert back[i] == spec.u0
        else:
            assert back[i] == pytest.approx(u[i], abs=1e-9)
        assert spec.min_deg <= theta[i] <= spec.max_deg
    assert_close(kin.theta_deg_tick(u), theta, THETA_TOL_DEG, "θ tick vs vectorized")
    # the mcp's tendon runs from the palm ligament (a = s) to the first bone (b = Mm)
    finger = hand.fingers["index"]
    mcp = hand.joints["index.mcp"]
    p, q = finger.attach_ratio[0]
    assert mcp.a_mm == finger.s_mm and mcp.b_mm == pytest.approx(finger.bones_mm[0] * p / (p + q))
    assert sum(finger.bones_mm) == pytest.approx(finger.length_mm)


def test_one_joint_theta_is_the_rows_path() -> None:
    """``theta_deg_of_one`` (the fitter's small-array path) gives ``theta_deg_rows``' angles for every
    joint of the default hand, at the ends, at u0, beyond [0, 1] and at -0.0."""
    hand = load_hand(default_hand_path())
    rng = np.random.default_rng(4)
    u = np.concatenate([rng.uniform(-0.3, 1.3, 200), [0.0, -0.0, 1.0, 1.0 - 1e-16, 0.5]])
    for joint in hand.kinematics.joints:
        one = Kinematics([joint])
        u_all = np.concatenate([u, [joint.u0, np.nextafter(joint.u0, 0.0)]])
        fast = one.theta_deg_of_one()(u_all)
        assert_close(fast, one.theta_deg_rows(u_all[None, :])[0], THETA_TOL_DEG, "one joint vs rows")
        assert fast.min() >= joint.theta_min_deg and fast.max() <= joint.theta_max_deg
    with pytest.raises(ValueError, match="one joint"):
        hand.kinematics.theta_deg_of_one()


def test_the_rows_into_paths_skip_only_steps_that_change_nothing(hand):
    """The render's ``theta_rows_into``/``u_rows_into`` skip the input clamp and the steps for the range's
    ends and the extension branch on a block whose per-joint extremes need none; the values are the tick
    path's on every kind of block (work arrays left full of NaN by a 'previous block'), the ends exact."""
    k = hand.kinematics
    n = len(CHANNELS)
    u0 = np.array([j.u0 for j in k.joints])[:, None]
    tmin = np.array([j.theta_min_deg for j in k.joints])[:, None]
    tmax = np.array([j.theta_max_deg for j in k.joints])[:, None]
    rng = np.random.default_rng(5)
    blocks = {
        "flexion only": u0 + (1.0 - u0) * rng.uniform(0.0, 0.999, (n, 64)),
        "with u = 1 and u0": np.concatenate([u0 + (1.0 - u0) * rng.uniform(0, 1, (n, 30)), np.ones((n, 1)), u0], axis=1),
        "with extension, -0.0 and 0": np.concatenate([rng.uniform(0.0, 1.0, (n, 60)), np.full((n, 1), -0.0),
                                                      np.zeros((n, 1))], axis=1),
        "outside [0, 1]": rng.uniform(-0.5, 1.5, (n, 64)),
    }
    for what, u in blocks.items():
        out = np.full(u.shape, np.nan)
        k.theta_rows_into(u, out, np.full((2, *u.shape), np.nan), np.ones(u.shape, dtype=bool))
        tick = np.array([k.theta_deg_tick(col.tolist()) for col in u.T]).T
        assert_close(out, tick, THETA_TOL_DEG, f"u → θ, {what}")
        ends = np.clip(u, 0.0, 1.0)
        assert np.all(out[ends >= 1.0] == np.broadcast_to(tmax, u.shape)[ends >= 1.0]), f"{what}: u = 1 is θ_max"
        assert np.all(out[ends <= 0.0] == np.broadcast_to(tmin, u.shape)[ends <= 0.0]), f"{what}: u = 0 is θ_min"
        back = np.full(u.shape, np.nan)
        k.u_rows_into(out, back, np.full((3, *u.shape), np.nan), np.zeros(u.shape, dtype=bool))
        tick_back = np.array([k.u_from_theta_tick(col.tolist()) for col in out.T]).T
        assert_close(back, tick_back, U_TOL, f"θ → u, {what}")
        assert np.all(back[out >= tmax] == 1.0) and np.all(back[out <= tmin] == 0.0), f"{what}: the ends exact"
    theta = np.concatenate([rng.uniform(-40.0, 130.0, (n, 50)), tmax, tmin, np.full((n, 1), -0.0)], axis=1)
    back = np.empty(theta.shape)
    k.u_rows_into(theta, back, np.full((3, *theta.shape), np.nan), np.zeros(theta.shape, dtype=bool))
    assert_close(back, np.array([k.u_from_theta_tick(col.tolist()) for col in theta.T]).T, U_TOL, "θ → u, any angles")


def test_the_rows_into_paths_refuse_nan(hand):
    k = hand.kinematics
    rows = np.full((len(CHANNELS), 5), 0.5)
    rows[2, 3] = np.nan
    with pytest.raises(ValueError, match="u contains NaN"):
        k.theta_rows_into(rows, np.empty(rows.shape), np.empty((2, *rows.shape)), np.empty(rows.shape, dtype=bool))
    with pytest.raises(ValueError, match="theta contains NaN"):
        k.u_rows_into(rows, np.empty(rows.shape), np.empty((3, *rows.shape)), np.empty(rows.shape, dtype=bool))
