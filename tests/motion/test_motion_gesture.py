"""Gesture files: every shape in both forms, gesture-level fields, warnings, and every bad input."""
from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.errors import UserError
from controller.formats import yamlio
from controller.motion.gesture import parse_gesture
from controller.names import CHANNEL_INDEX, CHANNELS

OPEN_U0 = [3 / 11, 1 / 3, 2 / 5] * 5


@dataclass
class OpenHand:
    """Only what the gesture loader reads from a hand: the open-hand contraction per channel."""

    u0: np.ndarray = field(default_factory=lambda: np.array(OPEN_U0))


HAND = OpenHand()


def gesture(text: str, source: str = "g.yaml"):
    return parse_gesture(yamlio.loads(textwrap.dedent(text), source), source, HAND)


def error_of(text: str) -> str:
    with pytest.raises(UserError) as err:
        gesture(text)
    return str(err.value)


def test_unmentioned_channels_hold_u0_and_from_defaults_to_the_previous_end() -> None:
    g = gesture("""
        channels:
          index.mcp:
            - {shape: linear, to: 0.9, duration: 1.0}
            - {shape: linear, to: 0.5, duration: 1.0}
        """)
    assert g.duration == 2.0 and g.given == frozenset({"index.mcp"})
    i = CHANNEL_INDEX["index.mcp"]
    assert g.sample(0.0)[i] == pytest.approx(3 / 11)        # starts at the hand's u0
    assert g.sample(1.0)[i] == 0.9 and g.sample(2.0)[i] == 0.5
    assert g.sample(1.5)[i] == pytest.approx(0.7)
    row = g.sample(1.5)
    for c in CHANNELS:
        if c != "index.mcp":
            assert row[CHANNEL_INDEX[c]] == OPEN_U0[CHANNEL_INDEX[c]]
    assert g.warnings == []


def test_fractions_and_the_paper_forms() -> None:
    g = gesture("""
        channels:
          index.mcp: [{shape: linear, u0: "3/11", alpha: 0.25, duration: 2}]
          index.pip: [{shape: exp, u0: "1/3", tau: 2.0, duration: 1}]
          middle.mcp: [{shape: log, alpha: 0.6, beta: 1.5, duration: 2}]
          middle.pip: [{shape: power, u0: 0.2, alpha: 0.3, exponent: 0.5, duration: 2}]
          ring.mcp: [{shape: sine, center: 0.5, amplitude: 0.2, period: 2, phase: 90, duration: 2}]
          ring.pip: [{shape: cosine, center: 0.5, amplitude: 0.2, period: 2, duration: 2}]
        """)
    u = g.sample(1.0)
    assert u[CHANNEL_INDEX["index.mcp"]] == pytest.approx(3 / 11 + 0.25)
    assert u[CHANNEL_INDEX["index.pip"]] == pytest.approx(1 / 3 + math.exp(0.5) - 1)
    assert u[CHANNEL_INDEX["middle.mcp"]] == pytest.approx(0.6 * math.log10(2.5))
    assert u[CHANNEL_INDEX["middle.pip"]] == pytest.approx(0.5)
    assert u[CHANNEL_INDEX["ring.mcp"]] == pytest.approx(0.5 + 0.2 * math.sin(math.pi + math.pi / 2))
    assert u[CHANNEL_INDEX["ring.pip"]] == pytest.approx(0.3)
    assert g.duration == 2.0


def test_every_endpoint_shape_meets_its_ends() -> None:
    g = gesture("""
        channels:
          index.mcp:
            - {shape: exp, from: 0.2, to: 0.8, duration: 1}
            - {shape: log, to: 0.3, duration: 1, beta: 0.2}
            - {shape: power, to: 0.9, duration: 1, exponent: 3}
            - {shape: cosine, to: 0.4, duration: 1}
            - {shape: sine, to: 0.6, duration: 1}
            - {shape: hold, duration: 1}
            - {shape: keyframes, points: [[0.5, 0.1], [1.0, 0.5]]}
            - {shape: keyframes, points: [[0, 0.5], [1.0, 0.7]]}
        """)
    i = CHANNEL_INDEX["index.mcp"]
    ends = [0.2, 0.8, 0.3, 0.9, 0.4, 0.6, 0.6, 0.5, 0.7]
    for k, want in enumerate(ends):
        assert g.sample(float(k))[i] == pytest.approx(want, abs=1e-15), k
    assert g.warnings == []


def test_speed_repeat_loop_duration_and_final() -> None:
    g = gesture("""
        name: quick
        description: test
        speed: 2.0
        repeat: 3
        duration: 4
        final: {index: F, thumb: E}
        channels:
          index.mcp: [{shape: linear, to: 0.9, duration: 2}]
        """)
    assert g.name == "quick" and g.description == "test"
    assert g.duration == 2.0 and g.repeat == 3 and not g.loop
    assert g.final == {"index": "F", "thumb": "E"} and g.final_line == 7
    assert g.sample(1.0)[CHANNEL_INDEX["index.mcp"]] == 0.9       # 2 s of curve in 1 s
    assert any("each repeat jumps back" in w for w in g.warnings)
    looped = gesture("loop: true\nchannels: {index.mcp: [{shape: hold, duration: 1}]}\n")
    assert looped.loop and looped.repeat == 1 and looped.warnings == []
    assert gesture("duration: 2\n").given == frozenset()
    assert gesture("channels: {index.mcp: [{shape: hold, duration: 1}]}\n", "dir/three.yaml").name == "three"


def test_explicit_start_times_that_follow_on_are_accepted() -> None:
    g = gesture("""
        channels:
          index.mcp:
            - {shape: linear, to: 0.5, duration: 1.5, start: 0}
            - {shape: hold, duration: 1, start: 1.5}
        """)
    assert g.duration == 2.5


def test_shapes_that_leave_the_range_are_clamped_with_a_warning() -> None:
    g = gesture("""
        channels:
          index.mcp:
            - {shape: sine, center: 0.5, amplitude: 0.8, period: 2, duration: 2}
          index.pip:
            - {shape: exp, u0: 0.5, tau: 0.5, duration: 2}
          middle.mcp:
            - {shape: log, alpha: 0.5, beta: 0.5, duration: 1}
        """)
    text = "\n".join(g.warnings)
    assert "g.yaml:4: index.mcp sine segment leaves [0, 1] (reaches -0.3 at 1.5 s and 1.3 at 0.5 s" in text
    assert "g.yaml:6: index.pip exp segment leaves [0, 1]" in text
    assert "g.yaml:8: middle.mcp log segment leaves [0, 1]" in text
    u = g.sample_many(np.linspace(0, 2, 201))
    assert u.min() >= 0.0 and u.max() <= 1.0
    assert g.sample(0.5)[CHANNEL_INDEX["index.mcp"]] == 1.0 and g.sample(1.5)[CHANNEL_INDEX["index.mcp"]] == 0.0
    assert g.sample(2.0)[CHANNEL_INDEX["index.pip"]] == 1.0


def test_a_jump_between_segments_is_reported() -> None:
    g = gesture("""
        channels:
          index.mcp:
            - {shape: linear, to: 0.5, duration: 1}
            - {shape: linear, from: 0.8, to: 0.5, duration: 1}
        """)
    assert g.warnings == ["g.yaml:5: index.mcp jumps from 0.5 to 0.8 at 1 s (this segment does not start where "
                          "the previous one ended)"]


BAD = [
    ("channels: {index.mpc: [{shape: hold, duration: 1}]}", "g.yaml:1: unknown channel 'index.mpc' (did you mean index.mcp?)"),
    ("channels: {wrist.knuckle: [{shape: hold, duration: 1}]}", "g.yaml:1: unknown channel 'wrist.knuckle'"),
    ("channels: {wrist.flex: [{shape: hold, duration: 1}]}",
     "g.yaml:1: channel wrist.flex: this hand has no such joint"),
    ("channels:\n  index.mcp:\n    - {shape: sin, to: 1, duration: 1}", "g.yaml:3: unknown curve shape 'sin' (did you mean sine?)"),
    ("channels:\n  index.mcp:\n    - {to: 1, duration: 1}", "g.yaml:3: missing required field 'shape'"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: 1, duration: 0}", "g.yaml:3: duration must be > 0 s, got 0"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: 1, duration: -2}", "g.yaml:3: duration must be > 0 s, got -2"),
    ("channels:\n  index.mcp:\n    - {shape: hold, duration: 1e9}", "g.yaml:3: duration 1e+09 s is longer than 1e+06 s"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: .nan, duration: 1}", "g.yaml:3: to must be a finite number"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: .inf, duration: 1}", "g.yaml:3: to must be a finite number"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: 1.2, duration: 1}", "g.yaml:3: to must be a contraction in [0, 1], got 1.2"),
    ("channels:\n  index.mcp:\n    - {shape: linear, from: -0.1, to: 1, duration: 1}", "g.yaml:3: from must be a contraction in [0, 1]"),
    ("channels:\n  index.mcp:\n    - {shape: hold, value: 2, duration: 1}", "g.yaml:3: value must be a contraction in [0, 1]"),
    ("channels:\n  index.mcp:\n    - {shape: log, alpha: 0.5, beta: -0.5, duration: 1}",
     "g.yaml:3: log argument t + beta must stay > 0 over the segment (t from 0 to 1 s), but at t = 0 it is beta = -0.5"),
    ("channels:\n  index.mcp:\n    - {shape: log, alpha: 0.5, beta: 0, duration: 1}", "g.yaml:3: log argument t + beta must stay > 0"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: 1, alpha: 2, duration: 1}", "g.yaml:3: linear segment mixes the end-point form"),
    ("channels:\n  index.mcp:\n    - {shape: linear, duration: 1}", "g.yaml:3: linear segment needs `to:`"),
    ("channels:\n  index.mcp:\n    - {shape: linear, u0: 0.2, duration: 1}", "g.yaml:3: linear segment in the paper's form needs alpha, u0; alpha is missing"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: 1, duration: 1, tau: 3}", "g.yaml:3: unknown field 'tau' in segment of index.mcp"),
    ("channels:\n  index.mcp:\n    - {shape: exp, to: 1, duration: 1, tau: 0}", "g.yaml:3: tau must be > 0, got 0"),
    ("channels:\n  index.mcp:\n    - {shape: power, to: 1, duration: 1, exponent: -1}", "g.yaml:3: exponent must be > 0"),
    ("channels:\n  index.mcp:\n    - {shape: sine, center: 0.5, amplitude: 0.1, period: 0, duration: 1}", "g.yaml:3: period must be > 0"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: 1, duration: 1}\n    - {shape: hold, duration: 1, start: 1.5}",
     "g.yaml:4: segment starts at 1.5 s but the previous one ends at 1 s: a gap of 0.5 s"),
    ("channels:\n  index.mcp:\n    - {shape: linear, to: 1, duration: 1}\n    - {shape: hold, duration: 1, start: 0.5}",
     "g.yaml:4: segment starts at 0.5 s, inside the previous one (which ends at 1 s): an overlap of 0.5 s"),
    ("channels:\n  index.mcp:\n    - {shape: keyframes, points: [[0, 0.2], [1, 1.5]]}", "g.yaml:3: keyframe 2: contraction must be in [0, 1], got 1.5"),
    ("channels:\n  index.mcp:\n    - shape: keyframes\n      points:\n        - [0, 0.2]\n        - [1, 0.5]\n        - [0.5, 0.6]",
     "g.yaml:7: keyframe 3: times must increase, but 0.5 s comes after 1 s"),
    ("channels:\n  index.mcp:\n    - {shape: keyframes, points: [[0, 0.2], [1]]}", "g.yaml:3: keyframe 2 must be a pair [t, u]"),
    ("channels:\n  index.mcp:\n    - {shape: keyframes, points: [[0, 0.2]]}", "g.yaml:3: keyframes need a point after t = 0"),
    ("channels:\n  index.mcp:\n    - {shape: keyframes, points: [[0, 0.2], [1, 0.3]], duration: 2}", "g.yaml:3: duration 2 s does not match"),
    ("channels:\n  index.mcp: {shape: hold, duration: 1}", "g.yaml:2: channel index.mcp must be a list of segments"),
    ("channels:\n  index.mcp: []", "g.yaml:2: channel index.mcp has no segments"),
    ("channels:\n  index.mcp:\n    - 0.5", "g.yaml:3: segment 1 of index.mcp must be a mapping"),
    ("speed: 0\nchannels: {index.mcp: [{shape: hold, duration: 1}]}", "g.yaml:1: speed must be > 0"),
    ("repeat: 0\nchannels: {index.mcp: [{shape: hold, duration: 1}]}", "g.yaml:1: repeat must be >= 1"),
    ("repeat: 2\nloop: true\nchannels: {index.mcp: [{shape: hold, duration: 1}]}", "g.yaml:1: give either repeat: N or loop: true"),
    ("duration: 0.5\nchannels: {index.mcp: [{shape: hold, duration: 1}]}", "g.yaml:1: duration 0.5 s is shorter than channel index.mcp"),
    ("final: {index: X}\nchannels: {index.mcp: [{shape: hold, duration: 1}]}", "g.yaml:1: final posture of index must be one of E (extended)"),
    ("final: {pinky: F}\nchannels: {index.mcp: [{shape: hold, duration: 1}]}", "g.yaml:1: final: unknown finger 'pinky'"),
    ("name: x\n", "g.yaml:1: a gesture needs channels:"),
    ("chanels: {}\n", "g.yaml:1: unknown field 'chanels' in gesture"),
    ("- 1\n- 2\n", "g.yaml:1: expected a gesture (key: value pairs), got LineList"),
    ("channels: {index.mcp: [{shape: hold, duration: 1}]\n", "g.yaml:2: malformed YAML"),
]


@pytest.mark.parametrize("text,expected", BAD, ids=[b[1].split(": ", 1)[1][:40] for b in BAD])
def test_bad_input_names_file_line_and_problem(text: str, expected: str) -> None:
    assert error_of(text).startswith(expected)


# ------------------------------------------------------------------------ random gestures, both paths

segment = st.one_of(
    st.builds(lambda to, d: {"shape": "linear", "to": to, "duration": d}, st.floats(0, 1), st.floats(0.05, 3)),
    st.builds(lambda to, d, tau: {"shape": "exp", "to": to, "duration": d, "tau": tau},
              st.floats(0, 1), st.floats(0.05, 3), st.floats(0.01, 5)),
    st.builds(lambda to, d, b: {"shape": "log", "to": to, "duration": d, "beta": b},
              st.floats(0, 1), st.floats(0.05, 3), st.floats(0.01, 5)),
    st.builds(lambda to, d, p: {"shape": "power", "to": to, "duration": d, "exponent": p},
              st.floats(0, 1), st.floats(0.05, 3), st.floats(0.1, 5)),
    st.builds(lambda to, d, n: {"shape": "cosine", "to": to, "duration": d, "cycles": n},
              st.floats(0, 1), st.floats(0.05, 3), st.floats(0.1, 3)),
    st.builds(lambda c, a, p, d: {"shape": "sine", "center": c, "amplitude": a, "period": p, "duration": d},
              st.floats(0, 1), st.floats(-1, 1), st.floats(0.1, 3), st.floats(0.05, 3)),
    st.builds(lambda u0, al, d: {"shape": "linear", "u0": u0, "alpha": al, "duration": d},
              st.floats(0, 1), st.floats(-1, 1), st.floats(0.05, 3)),
    st.builds(lambda d: {"shape": "hold", "duration": d}, st.floats(0.05, 3)),
    st.builds(lambda ys: {"shape": "keyframes", "points": [[0.3 * (i + 1), y] for i, y in enumerate(ys)]},
              st.lists(st.floats(0, 1), min_size=1, max_size=6)),
)
spectra = st.dictionaries(st.sampled_from(CHANNELS), st.lists(segment, min_size=1, max_size=5), min_size=1)


@settings(max_examples=150, deadline=None)
@given(spectra, st.floats(0.25, 4.0))
def test_sample_many_equals_sample_row_by_row(channels: dict, speed: float) -> None:
    import yaml
    text = yaml.safe_dump({"speed": speed, "channels": channels})
    g = gesture(text)
    ts = np.concatenate([np.linspace(-0.1, g.duration + 0.1, 97), [0.0, g.duration]])
    many = g.sample_many(ts)
    rows = np.array([g.sample(float(t)) for t in ts])
    assert many.shape == (len(ts), 15)
    assert np.max(np.abs(many - rows)) <= 1e-12
    assert many.min() >= 0.0 and many.max() <= 1.0
    order = np.argsort(ts, kind="stable")           # sorted times take the slice path
    assert np.max(np.abs(g.sample_many(ts[order]) - rows[order])) <= 1e-12


def test_sample_rows_writes_every_row_of_its_out() -> None:
    """``sample_rows`` into a caller's buffer: the written channels' rows from their tracks, every other
    row the hand's open-hand u (the buffer's old contents never show)."""
    g = parse_gesture(yamlio.loads("channels:\n  index.pip: [{shape: linear, to: 0.9, duration: 2}]\n", "g.yaml"),
                      "g.yaml", HAND)
    ts = np.linspace(-0.5, 2.5, 41)
    out = np.full((len(CHANNELS), ts.size), np.nan)
    g.sample_rows(ts, out=out)
    pip = CHANNEL_INDEX["index.pip"]
    assert not np.isnan(out).any()
    for i in range(len(CHANNELS)):
        if i != pip:
            assert np.all(out[i] == OPEN_U0[i]), CHANNELS[i]
    assert out[pip, 0] == OPEN_U0[pip] and out[pip, -1] == 0.9
