"""Fitting spectra to recorded joint angles (`handctl fit`): CSV checks with FILE:LINE, the curve
families and breakpoints recovered, and the round trip — render a shipped gesture, add measurement
noise, uneven times and dropped samples, fit it back: ε < 3 % per channel and the same postures."""
from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.cli import main
from controller.errors import UserError
from controller.fit import segments as fitting
from controller.fit.recording import load_recording, parse_recording
from controller.fit.segments import FAMILIES, channel_theta_of_u, epsilon, fit_channel, fit_recording
from controller.fit.write import gesture_text, render_check
from controller.formats.yamlio import loads
from controller.model.pose import Pose
from controller.model.posture import classify_hand
from controller.motion.gesture import parse_gesture
from controller.motion.load import load_motion
from controller.motion.render import render
from controller.names import CHANNEL_INDEX, CHANNELS

ROOT = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------------------------------
# The recording CSV

GOOD_HEADER = "t,index.mcp.deg,index.pip.deg\n"
GOOD_ROWS = "".join(f"{k * 0.01:.2f},{k * 2.0:.1f},{k * 1.0:.1f}\n" for k in range(6))


def test_a_recording_reads_times_angles_and_knows_what_is_missing() -> None:
    rec = parse_recording("# exported by a glove\n" + GOOD_HEADER + GOOD_ROWS + "\n", "r.csv")
    assert rec.channels == ["index.mcp", "index.pip"]
    assert "thumb.cmc" in rec.missing and "index.dip" in rec.missing
    assert rec.t == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    assert rec.theta_deg["index.mcp"][-1] == 10.0
    assert list(rec.lines) == [3, 4, 5, 6, 7, 8]


def test_render_and_play_csv_columns_are_recognised_and_ignored() -> None:
    text = "t,index.mcp.u,index.mcp.deg,servo4.goal,servo4.present\n" + "".join(
        f"{k * 0.1:.1f},0.3,{k:.1f},2048,\n" for k in range(5))
    rec = parse_recording(text, "play.csv")
    assert rec.channels == ["index.mcp"] and rec.ignored_columns == ["index.mcp.u", "servo4.goal", "servo4.present"]


BAD_CSV = [
    ("", 1, "the recording is empty"),
    ("t,index.mpc.deg\n" + "0,1\n" * 4, 1, "unknown column 'index.mpc.deg' (did you mean index.mcp.deg?)"),
    ("t,wrist.deg\n" + "0,1\n" * 4, 1, "unknown column 'wrist.deg'"),
    ("t,index.mcp.deg,index.mcp.deg\n0,1,1\n", 1, "appears twice"),
    ("time,index.mcp.deg\n0,1\n", 1, "no `t` column"),
    ("t\n0\n1\n2\n3\n", 1, "no joint-angle columns"),
    (GOOD_HEADER + "0,1,2\n0.01,nan,2\n0.02,1,2\n0.03,1,2\n", 3, "column index.mcp.deg is NaN"),
    (GOOD_HEADER + "0,1,2\n0.01,,2\n0.02,1,2\n0.03,1,2\n", 3, "empty cell in column index.mcp.deg"),
    (GOOD_HEADER + "0,1,2\n0.01,1,abc\n0.02,1,2\n0.03,1,2\n", 3, "column index.pip.deg: 'abc' is not a number"),
    (GOOD_HEADER + "0,1,2\n0.01,inf,2\n0.02,1,2\n0.03,1,2\n", 3, "is infinite"),
    (GOOD_HEADER + "0,1,2\n0.01,1\n0.02,1,2\n0.03,1,2\n", 3, "row has 2 cells but the header has 3 columns"),
    (GOOD_HEADER + "0,1,2\n0.02,1,2\n0.01,1,2\n0.03,1,2\n", 4, "time 0.01 s goes back from the previous row's 0.02 s"),
    (GOOD_HEADER + "0,1,2\n0.01,1,2\n0.01,1,2\n0.03,1,2\n", 4, "time 0.01 s repeats"),
    (GOOD_HEADER + "0,1,2\n0.01,1,2\n", 3, "2 sample row(s); at least 4"),
    (GOOD_HEADER + "0,1,2\n0.01,1,2\n0.02,4000,2\n0.03,1,2\n", 4, "is not a joint angle in degrees"),
]


@pytest.mark.parametrize("text, line, message", BAD_CSV, ids=[m for _, _, m in BAD_CSV])
def test_bad_recordings_name_the_csv_line(text: str, line: int, message: str) -> None:
    with pytest.raises(UserError) as err:
        parse_recording(text, "rec.csv")
    assert str(err.value).startswith(f"rec.csv:{line}: "), str(err.value)
    assert message in str(err.value)


@pytest.mark.parametrize("text, message", [(t, m) for t, _, m in BAD_CSV[1:3] + BAD_CSV[6:8] + BAD_CSV[11:12]])
def test_fit_command_reports_a_bad_csv_in_one_line_with_exit_1(tmp_path, capsys, text, message) -> None:
    path = tmp_path / "rec.csv"
    path.write_text(text)
    assert main(["fit", str(path), "--out", str(tmp_path / "g.yaml")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"{path}:") and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "g.yaml").exists()


def test_missing_file_and_bad_flags(tmp_path, capsys) -> None:
    assert main(["fit", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "g.yaml")]) == 1
    assert "cannot read file" in capsys.readouterr().err
    good = tmp_path / "r.csv"
    good.write_text(GOOD_HEADER + GOOD_ROWS)
    for flags, message in ((["--tolerance", "0"], "--tolerance must be above 0"),
                           (["--max-eps", "lots"], "--max-eps must be a fraction"),
                           (["--max-eps", "150%"], "at most 100%")):
        assert main(["fit", str(good), "--out", str(tmp_path / "g.yaml"), *flags]) == 1
        assert message in capsys.readouterr().err


def test_missing_scipy_is_a_clear_message(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "scipy.optimize", None)
    with pytest.raises(UserError, match=r"fitting needs scipy, the optional \[fit\] extra: .* install -e '.*\[fit\]'"):
        fitting._optimize()


# --------------------------------------------------------------------------------------------------
# The measure and the families

def test_epsilon_is_eq9_with_the_documented_floor() -> None:
    measured = np.array([0.5, 0.4, 0.0])
    fitted = np.array([0.51, 0.38, 0.01])
    # |Δ| / |y_p| for the first two; the last (u = 0, maximal hyperextension) divides by the 0.05 floor
    assert epsilon(measured, fitted) == pytest.approx((0.01 / 0.5 + 0.02 / 0.4 + 0.01 / 0.05) / 3)


@pytest.fixture(scope="module")
def index_mcp(hand):
    i = CHANNEL_INDEX["index.mcp"]
    return channel_theta_of_u(hand.kinematics, i, np.asarray(hand.u0))


@settings(max_examples=30, deadline=None)
@given(family=st.sampled_from(["linear", "power", "exp", "log", "cosine"]), a=st.floats(0.3, 0.95),
       b=st.floats(0.3, 0.95), q=st.floats(0.0, 1.0), duration=st.floats(0.5, 3.0), seed=st.integers(0, 1000))
def test_one_segment_of_any_family_is_fitted_by_one_segment(index_mcp, family, a, b, q, duration, seed) -> None:
    fam = FAMILIES[family]
    lo, hi = (np.log(v) for v in fam.q_bounds) if fam.has_shape else (0.0, 0.0)
    qv = float(np.exp(lo + q * (min(hi, np.log(3.0)) - lo))) if fam.has_shape else 0.0
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, duration, 150))
    w = fam.w((t - t[0]) / (t[-1] - t[0]), qv)
    y = (1 - w) * a + w * b
    theta = index_mcp(y)
    fit = fit_channel(t, y, theta, index_mcp, 0.2)
    assert len(fit.segments) == 1
    assert fit.max_deg < 0.6 and fit.eps < 0.005


def test_breakpoints_and_families_are_found(index_mcp) -> None:
    t = np.arange(0.0, 3.0, 0.01)
    truth = np.where(t < 1.0, 3 / 11 + (8 / 11 - 3 / 11) * np.log1p(5 * t) / np.log1p(5),
                     np.where(t < 2.0, 8 / 11 + (17 / 22 - 8 / 11) * np.clip(t - 1.0, 0, 1) ** 0.5, 17 / 22))
    fit = fit_channel(t, truth, index_mcp(truth), index_mcp, 0.1)
    assert [s.family for s in fit.segments] == ["log", "power", "hold"]
    assert [s.start for s in fit.segments] == pytest.approx([0.0, 1.0, 2.0], abs=0.011)
    assert fit.max_deg < 0.3


def test_noise_below_the_tolerance_raises_the_tolerance_and_says_so(hand, index_mcp) -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 2.0, 0.01)
    theta = 40.0 + rng.normal(0.0, 2.0, t.size)
    full = np.zeros((t.size, 15))
    full[:, CHANNEL_INDEX["index.mcp"]] = theta
    u = hand.kinematics.u_from_theta(full)[:, CHANNEL_INDEX["index.mcp"]]
    fit = fit_channel(t, u, theta, index_mcp, 0.2)
    assert len(fit.segments) == 1 and fit.segments[0].family == "hold"      # the noise is not over-fitted
    assert fit.tolerance > 2.0 and any("noise alone gives" in n for n in fit.notes)


# --------------------------------------------------------------------------------------------------
# Round trip

def _recording(hand, name: str, seed: int, noise_deg: float = 0.3, jitter_s: float = 0.001, drop: float = 0.1,
               channels: list[str] | None = None) -> tuple[str, np.ndarray, np.ndarray, object]:
    """Render a shipped gesture at 100 Hz, then make it look measured: angle noise, timestamp jitter
    (uneven sample times), dropped samples. Returns the CSV text, the recorded times, the clean angles
    at those samples, and the gesture."""
    motion = load_motion(ROOT / "gestures" / f"{name}.yaml", hand)
    r = render(motion, Pose(hand, motion.given), rate=100.0)
    rng = np.random.default_rng(seed)
    keep = rng.random(r.t.size) > drop
    keep[0] = keep[-1] = True
    t = r.t[keep] + np.clip(rng.normal(0.0, jitter_s, keep.sum()), -3 * jitter_s, 3 * jitter_s)
    order = np.argsort(t)
    t, clean = t[order], r.theta[keep][order]
    measured = clean + rng.normal(0.0, noise_deg, clean.shape)
    cols = channels or list(CHANNELS)
    out = io.StringIO()
    out.write(",".join(["t"] + [f"{c}.deg" for c in cols]) + "\n")
    for k in range(t.size):
        out.write(",".join([f"{t[k]:.5f}"] + [f"{measured[k, CHANNEL_INDEX[c]]:.3f}" for c in cols]) + "\n")
    return out.getvalue(), t, clean, motion


def _check_round_trip(hand, name: str, seed: int) -> dict[str, float]:
    text, t, clean, motion = _recording(hand, name, seed)
    rec = parse_recording(text, f"{name}.csv")
    fit = fit_recording(rec, hand)
    for channel, cf in fit.channels.items():
        assert cf.eps < 0.03, (name, channel, cf.eps)                  # the paper's bound, per channel
        families = [s.family for s in cf.segments]
        assert ("hold", "hold") not in zip(families, families[1:], strict=False), (name, channel, families)
    gesture = parse_gesture(loads(gesture_text(fit, "fitted", "", "hand"), "fitted.yaml"), "fitted.yaml", hand)
    pose = Pose(hand, gesture.given)
    theta, _ = pose.theta_deg_many(gesture.sample_many(t - fit.t0))
    err = np.abs(theta - clean)
    # At a fast onset a sample's timestamp jitter alone (up to 3 ms) moves the truth by speed × 3 ms.
    r = render(motion, Pose(hand, motion.given), rate=1000.0)
    speed = np.interp(t, r.t, np.max(np.abs(np.gradient(r.theta, r.t, axis=0)), axis=1))
    assert np.all(err <= 2.5 + 0.003 * speed[:, None]), (name, float(err.max()))
    assert float(np.quantile(err, 0.99)) < 1.0
    want = Pose(hand, motion.given).theta_deg_tick(motion.sample(motion.duration))[0]
    got = pose.theta_deg_tick(gesture.sample(gesture.duration))[0]
    assert classify_hand(got, hand.theta_max_deg) == classify_hand(want, hand.theta_max_deg)
    assert np.max(np.abs(np.array(got) - np.array(want))) < 1.0
    return {c: cf.eps for c, cf in fit.channels.items()}


@pytest.mark.parametrize("name", ["paper_fig4", "six", "paper_fig5b", "five"])
def test_round_trip_of_shipped_gestures_with_noise_jitter_and_dropped_samples(hand, name) -> None:
    _check_round_trip(hand, name, seed=11)


def _default_hand_gestures() -> list[str]:
    """Every shipped gesture the default hand can form: those with abduction channels (asl/v, asl/w)
    need a hand that has them and are round-tripped on ORCA in tests/hands."""
    import yaml

    from controller.model.hand import load_hand

    channels = set(load_hand(ROOT / "configs" / "hand.yaml").channels)
    names = sorted(p.stem for p in (ROOT / "gestures").glob("*.yaml")) + sorted(
        f"asl/{p.stem}" for p in (ROOT / "gestures" / "asl").glob("*.yaml"))
    return [n for n in names
            if set(yaml.safe_load((ROOT / "gestures" / f"{n}.yaml").read_text()).get("channels", {})) <= channels]


@pytest.mark.slow
@pytest.mark.parametrize("name", _default_hand_gestures())
def test_round_trip_of_every_shipped_gesture(hand, name) -> None:
    _check_round_trip(hand, name, seed=5)


def test_fit_command_writes_a_gesture_that_validates_and_says_what_was_missing(tmp_path, capsys, hand) -> None:
    long_fingers = [c for c in CHANNELS if not c.startswith("thumb") and not c.endswith(".dip")]
    text, _, _, _ = _recording(hand, "three", seed=2, channels=long_fingers)
    rec_path = tmp_path / "three.csv"
    rec_path.write_text(text)
    out = tmp_path / "three_fit.yaml"
    assert main(["fit", str(rec_path), "--out", str(out), "--max-eps", "3%"]) == 0
    report = capsys.readouterr().out
    assert f"fitted 8 channel(s) of {rec_path}" in report
    assert "thumb: not in the recording; holds the open hand (u0)" in report
    assert "index.dip: not in the recording; follows the dip rule" in report
    written = out.read_text()
    assert "# thumb: not in the recording; holds the open hand (u0)" in written
    assert "# index.mcp: " in written and "ε " in written and "rendered back: max" in written
    gesture = load_motion(out, hand)
    assert gesture.given == frozenset(long_fingers)                   # the thumb and dips are not written
    assert gesture.final == {"thumb": "E", "index": "E", "middle": "E", "ring": "E", "little": "F"}
    assert main(["validate", str(out)]) == 0
    assert main(["render", str(out), "--out", str(tmp_path / "again.csv")]) == 0


def test_a_looser_tolerance_means_fewer_segments_and_max_eps_is_enforced(tmp_path, capsys, hand) -> None:
    text, _, _, _ = _recording(hand, "paper_fig4", seed=4, channels=["index.mcp", "index.pip"])
    path = tmp_path / "fig4.csv"
    path.write_text(text)
    rec = load_recording(path)
    tight, loose = fit_recording(rec, hand, 0.3), fit_recording(rec, hand, 3.0)
    count = lambda f: sum(len(c.segments) for c in f.channels.values())  # noqa: E731
    assert count(loose) < count(tight)
    assert main(["fit", str(path), "--out", str(tmp_path / "g.yaml"), "--tolerance", "3", "--max-eps", "0.01%"]) == 1
    err = capsys.readouterr().err
    assert "above --max-eps 0.01%" in err and (tmp_path / "g.yaml").exists()


def test_render_check_compares_the_written_file_with_the_recording(hand) -> None:
    text, _, _, _ = _recording(hand, "asl/y", seed=8, noise_deg=0.0, jitter_s=0.0, drop=0.0)
    rec = parse_recording(text, "y.csv")
    fit = fit_recording(rec, hand)
    check = render_check(gesture_text(fit, "y", "", "hand"), "y.yaml", fit, rec, hand)
    assert max(check.max_abs_deg.values()) < 0.5
    assert check.final == {"thumb": "E", "index": "F", "middle": "F", "ring": "F", "little": "E"}


def test_the_analytic_jacobian_of_the_continuous_curve_matches_finite_differences() -> None:
    from controller.fit.segments import _Layout

    families = [FAMILIES[n] for n in ("hold", "exp", "cosine", "log", "power", "linear", "cosine", "hold")]
    layout = _Layout(families, 0.0, 8.0)
    b_at, q_at, t_at = layout.index()
    rng = np.random.default_rng(0)
    x = np.zeros(t_at[-1] + 1)
    x[0] = 0.3
    for i in range(len(families)):
        if b_at[i] is not None:
            x[b_at[i]] = rng.uniform(0.2, 0.9)
        if q_at[i] is not None:
            x[q_at[i]] = np.log(rng.uniform(0.6, 3.0))
    for k, ti in enumerate(t_at):
        x[ti] = k + 1 + rng.uniform(-0.2, 0.2)
    t = np.sort(rng.uniform(0.0, 8.0, 400))
    u, jac = layout.model(x, t, jacobian=True)
    numeric = np.empty_like(jac)
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = 1e-6
        numeric[:, j] = (layout.model(x + e, t)[0] - layout.model(x - e, t)[0]) / 2e-6
    assert jac == pytest.approx(numeric, abs=1e-6)
    assert u == pytest.approx(evaluate(layout, x, t))


def evaluate(layout, x, t):  # type: ignore[no-untyped-def]
    from controller.fit.segments import evaluate_segments

    return evaluate_segments(layout.segments(x), t - layout.t0)
