"""The curve-family registry (controller/motion/families.py) is what gesture files, transitions, the
fitter and docs/spectra.md all know: every family is read from a gesture file in each of its forms,
is a transition shape or says why not, is fitted or says why not, and is in the docs' tables."""
from __future__ import annotations

import math
import re
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from controller.errors import UserError
from controller.fit import segments as fitting
from controller.fit.write import gesture_text
from controller.formats import yamlio
from controller.motion import curves, families, transitions
from controller.motion.families import (
    FAMILIES,
    CurveFamily,
    EndpointForm,
    FitSpec,
    PaperForm,
    Param,
    ParamKind,
    PointsForm,
    TransitionForm,
    Unsupported,
)
from controller.motion.gesture import parse_gesture
from controller.motion.sequence import read_transition
from controller.names import CHANNEL_INDEX

ROOT = Path(__file__).resolve().parents[2]
SPECTRA = ROOT / "docs" / "spectra.md"
NAMES = list(FAMILIES)
CHANNEL = "index.mcp"
TIMES = np.linspace(-0.1, 1.3, 141)          # local times, past both ends of a 1.2 s segment
DURATION = 1.2
# a value of each kind, inside what every family accepts
SAMPLE_VALUE = {ParamKind.UNIT: 0.45, ParamKind.POSITIVE: 0.8, ParamKind.NUMBER: 0.2}


@dataclass
class OpenHand:
    """Only what the gesture loader reads from a hand: the open-hand contraction per channel."""

    u0: np.ndarray = field(default_factory=lambda: np.array([3 / 11, 1 / 3, 2 / 5] * 5))


def one_segment(fields: dict[str, float | str | list[list[float]]]) -> curves.Segment:
    """The segment a gesture file with this one segment on index.mcp plays."""
    text = "channels:\n  index.mcp:\n    - " + yamlio_flow(fields) + "\n"
    g = parse_gesture(yamlio.loads(text, "f.yaml"), "f.yaml", OpenHand())
    return g.tracks[CHANNEL].segments[0]


def yamlio_flow(fields: dict[str, float | str | list[list[float]]]) -> str:
    return "{" + ", ".join(f"{k}: {v}" for k, v in fields.items()) + "}"


def same_curve(got: curves.Segment, want: curves.Segment) -> None:
    assert type(got) is type(want)
    assert got.duration == pytest.approx(want.duration, abs=1e-12)
    assert got.many(TIMES) == pytest.approx(want.many(TIMES), abs=1e-12)


def families_with(kind: type) -> list[str]:
    return [n for n, f in FAMILIES.items() if isinstance(f.form, kind)]


# --------------------------------------------------------------------------------------------------
# Gesture files read every family, in each of its forms

@pytest.mark.parametrize("name", families_with(EndpointForm))
def test_a_gesture_file_reads_the_family_by_its_values_with_and_without_its_parameter(name: str) -> None:
    form = FAMILIES[name].form
    assert isinstance(form, EndpointForm)
    fields: dict[str, float | str | list[list[float]]] = {"shape": name, form.start_key: 0.3, "duration": DURATION}
    if form.end_key:
        fields[form.end_key] = 0.7
    b = 0.7 if form.end_key else 0.3
    if form.param is None:
        same_curve(one_segment(fields), form.segment(0.3, b, DURATION))
        return
    default = form.param.default_value(DURATION)
    assert default is not None, "a parameter of the end-point form has a default"
    same_curve(one_segment(fields), form.segment(0.3, b, DURATION, default))
    value = SAMPLE_VALUE[form.param.kind]
    same_curve(one_segment({**fields, form.param.key: value}), form.segment(0.3, b, DURATION, value))


@pytest.mark.parametrize("name", [n for n, f in FAMILIES.items() if f.paper])
def test_a_gesture_file_reads_the_family_in_the_papers_parameters(name: str) -> None:
    paper = FAMILIES[name].paper
    assert isinstance(paper, PaperForm)
    values = [SAMPLE_VALUE[p.kind] for p in paper.params]
    fields = {"shape": name, "duration": DURATION, **{p.key: v for p, v in zip(paper.params, values, strict=True)}}
    same_curve(one_segment(fields), paper.build(*values, DURATION))
    optional = [p for p in paper.params if p.default is not None]
    if optional:        # left out, each takes its default
        short = {k: v for k, v in fields.items() if k not in {p.key for p in optional}}
        defaults = [p.default_value(DURATION) if p.default is not None else v
                    for p, v in zip(paper.params, values, strict=True)]
        same_curve(one_segment(short), paper.build(*defaults, DURATION))
    for key in paper.required:      # without a key the paper form needs (or, without its only own key, no form)
        still_paper = FAMILIES[name].paper_only - {key}
        with pytest.raises(UserError, match=f"{key} is missing" if still_paper else "needs `to:`"):
            one_segment({k: v for k, v in fields.items() if k != key})


@pytest.mark.parametrize("name", families_with(PointsForm))
def test_a_gesture_file_reads_the_family_through_its_points(name: str) -> None:
    form = FAMILIES[name].form
    assert isinstance(form, PointsForm)
    seg = one_segment({"shape": name, form.start_key: 0.3, form.points_key: [[0.5, 0.7], [1.2, 0.4]]})
    same_curve(seg, form.build([0.0, 0.5, 1.2], [0.3, 0.7, 0.4]))


@pytest.mark.parametrize("name", NAMES)
def test_a_key_the_family_does_not_have_is_refused_naming_the_ones_it_has(name: str) -> None:
    form = FAMILIES[name].form
    fields: dict[str, float | str | list[list[float]]] = {"shape": name, "bogus": 1}
    if isinstance(form, PointsForm):
        fields[form.points_key] = [[0.5, 0.7]]
    else:
        fields.update({"duration": 1.0, **({form.end_key: 0.5} if form.end_key else {})})
    with pytest.raises(UserError) as err:
        one_segment(fields)
    assert str(err.value).endswith(f"unknown field 'bogus' in segment of {CHANNEL}; expected one of: "
                                   f"{', '.join(sorted(form.keys | families.BASE_KEYS))}")


def test_an_unknown_shape_lists_every_family_in_the_registrys_order() -> None:
    with pytest.raises(UserError) as err:
        one_segment({"shape": "smoothstep", "to": 0.5, "duration": 1.0})
    assert str(err.value).endswith(f"expected one of: {', '.join(NAMES)}")


@pytest.mark.parametrize("name", NAMES)
def test_scalar_and_vectorized_paths_of_the_built_segment_agree(name: str) -> None:
    family = FAMILIES[name]
    form = family.form
    built: list[curves.Segment] = []
    if isinstance(form, EndpointForm):
        value = None if form.param is None else SAMPLE_VALUE[form.param.kind]
        built.append(form.segment(0.2, 0.8, DURATION, value))
    else:
        built.append(form.build([0.0, 0.4, 1.2], [0.2, 0.9, 0.5]))
    if family.paper:
        built.append(family.paper.build(*(SAMPLE_VALUE[p.kind] for p in family.paper.params), DURATION))
    for seg in built:
        assert [seg.at(float(t)) for t in TIMES] == pytest.approx(seg.many(TIMES).tolist(), abs=1e-12)
        assert seg.shape_name == name


# --------------------------------------------------------------------------------------------------
# Transitions

@pytest.mark.parametrize("name", NAMES)
def test_every_family_is_a_transition_shape_or_says_why_not(name: str) -> None:
    role = FAMILIES[name].transition
    if isinstance(role, Unsupported):
        assert role.why
        assert name not in transitions.SHAPES
        with pytest.raises(ValueError, match="unknown transition shape"):
            transitions.TimeScaling(name)
        return
    assert isinstance(role, TransitionForm) and name in transitions.SHAPES
    scaling = transitions.TimeScaling(name, 2.5)
    s = np.linspace(0.0, 1.0, 4001)
    w = scaling.w_many(s)
    assert scaling.w(0.0) == pytest.approx(0.0, abs=1e-12) and scaling.w(1.0) == pytest.approx(1.0, abs=1e-12)
    assert [scaling.w(float(x)) for x in s[::97]] == pytest.approx(w[::97].tolist(), abs=1e-12)
    assert np.all(np.diff(w) >= -1e-12)
    assert scaling.peak_rate == pytest.approx(float(np.max(np.diff(w))) * 4000, rel=2e-3)
    # a sequence file names it; k only where the scaling takes one
    settings = read_transition(yamlio.loads(f"{{shape: {name}, k: 2.5}}" if role.curved else f"{{shape: {name}}}",
                                            "s.yaml"), "s.yaml", transitions.TransitionSettings(), 1)
    assert settings.scaling.shape == name
    if not role.curved:
        with pytest.raises(UserError, match="k \\(curvature\\) applies to"):
            read_transition(yamlio.loads(f"{{shape: {name}, k: 2}}", "s.yaml"), "s.yaml",
                            transitions.TransitionSettings(), 1)


def test_every_transition_shape_but_minimum_jerk_is_a_curve_family() -> None:
    assert transitions.SHAPES[0] == transitions.DEFAULT_SHAPE == "minjerk"
    assert set(transitions.SHAPES[1:]) <= set(FAMILIES)


# --------------------------------------------------------------------------------------------------
# The fitter

@pytest.mark.parametrize("name", NAMES)
def test_every_family_is_fitted_or_says_why_not(name: str) -> None:
    role = FAMILIES[name].fit
    if isinstance(role, Unsupported):
        assert role.why and name not in fitting.FAMILIES
        return
    assert isinstance(role, FitSpec) and name in fitting.ORDER
    fam = fitting.FAMILIES[name]
    assert isinstance(FAMILIES[name].form, EndpointForm), "the fitter fits the end-point form"
    s = np.linspace(0.05, 0.95, 19)
    q = math.sqrt(fam.q_bounds[0] * min(fam.q_bounds[1], 3.0)) if fam.q_bounds else 0.0
    dws, dwq = fam.dw(s, q)
    h = 1e-6
    assert dws == pytest.approx((fam.w(s + h, q) - fam.w(s - h, q)) / (2 * h), abs=1e-5)
    if fam.has_shape:
        assert dwq == pytest.approx((fam.w(s, q + h) - fam.w(s, q - h)) / (2 * h), abs=1e-5)
        assert fam.d_end_weight(q) == pytest.approx((fam.end_weight(q + h) - fam.end_weight(q - h)) / (2 * h),
                                                    abs=1e-5)
    assert fam.end_weight(q) == pytest.approx(float(fam.w(np.array([1.0]), q)[0]), abs=1e-12)


@pytest.mark.parametrize("name", list(fitting.FAMILIES))
def test_a_fitted_segment_written_as_a_gesture_reads_back_as_the_same_curve(name: str) -> None:
    fam = fitting.FAMILIES[name]
    q = math.sqrt(fam.q_bounds[0] * min(fam.q_bounds[1], 3.0)) if fam.q_bounds else 0.0
    first = fitting.FittedSegment(name, 0.0, 0.8, 0.35, 0.75, q)
    second = fitting.FittedSegment(name, 0.8, 1.2, first.end_value, 0.5, q)
    fit = fitting.RecordingFit("r.csv", 0.0, 2.0, 3, 0.5, {
        CHANNEL: fitting.ChannelFit([first, second], 0.0, 0.0, 0.0, 0.5, 0.0)}, {}, [], {})
    text = gesture_text(fit, "roundtrip", "", "hand.yaml")
    g = parse_gesture(yamlio.loads(text, "w.yaml"), "w.yaml", OpenHand())
    t = np.linspace(0.0, 2.0, 201)
    written = g.sample_many(t)[:, CHANNEL_INDEX[CHANNEL]]
    assert written == pytest.approx(np.clip(fitting.evaluate_segments([first, second], t), 0.0, 1.0), abs=1e-5)
    assert g.warnings == []


def test_the_fitter_tries_the_families_simplest_first() -> None:
    sizes = [fitting.FAMILIES[n].n_params for n in fitting.ORDER]
    assert sizes == sorted(sizes)
    assert set(fitting.PLACE_ORDER) <= set(fitting.ORDER) and set(fitting.UNSHAPED) <= set(fitting.PLACE_ORDER)


# --------------------------------------------------------------------------------------------------
# docs/spectra.md

def generated_block(text: str, call: str) -> str:
    match = re.search(rf"<!-- families: {re.escape(call)} -->\n(.*?)\n<!-- /families -->", text, re.S)
    assert match, f"docs/spectra.md has no <!-- families: {call} --> block"
    return match.group(1)


@pytest.mark.parametrize(("call", "table"), [("endpoint_table()", families.endpoint_table),
                                             ("paper_table()", families.paper_table)])
def test_the_docs_tables_are_written_from_the_registry(call: str, table) -> None:  # type: ignore[no-untyped-def]
    expected = table()
    assert generated_block(SPECTRA.read_text(encoding="utf-8"), call) == expected, \
        f"docs/spectra.md: replace the {call} table with:\n{expected}"


@pytest.mark.parametrize("name", NAMES)
def test_every_family_is_documented(name: str) -> None:
    text = SPECTRA.read_text(encoding="utf-8")
    assert f"| `{name}` | " in generated_block(text, "endpoint_table()")
    family = FAMILIES[name]
    if family.paper:
        assert f"| `{name}` | " in generated_block(text, "paper_table()")
    assert family.doc in text


# --------------------------------------------------------------------------------------------------
# A new family is one entry

def _w_smooth(s: np.ndarray, q: float) -> np.ndarray:
    return s * s * (3.0 - 2.0 * s)


class SmoothTo(curves.EndpointSegment):
    """A smoothstep from a to b: only for this test."""

    __slots__ = ()
    shape = "smoothstep"

    def raw(self, t: float) -> float:
        s = t / self.duration
        w = s * s * (3.0 - 2.0 * s)
        return (1.0 - w) * self.a + w * self.b

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return _w_smooth(s, 0.0)


def test_a_new_family_is_one_entry_gesture_files_and_the_docs_tables_read(monkeypatch: pytest.MonkeyPatch) -> None:
    entry = CurveFamily("smoothstep", "a + (b − a)·s²(3 − 2s)", EndpointForm(_w_smooth, SmoothTo), None,
                        Unsupported("only a test"), Unsupported("only a test"))
    monkeypatch.setitem(FAMILIES, "smoothstep", entry)
    seg = one_segment({"shape": "smoothstep", "from": 0.2, "to": 0.6, "duration": 2.0})
    assert isinstance(seg, SmoothTo) and seg.at(1.0) == pytest.approx(0.4)
    assert "| `smoothstep` | — | a + (b − a)·s²(3 − 2s) | — | — |" in families.endpoint_table()


def test_param_defaults_read_as_the_docs_write_them() -> None:
    assert Param("tau", ParamKind.POSITIVE, 1.0 / 3.0, per_duration=True).default_doc == "duration/3"
    assert Param("cycles", ParamKind.POSITIVE, 0.25).default_doc == "0.25"
    assert Param("tau", ParamKind.POSITIVE, 1.0 / 3.0, per_duration=True).default_value(1.2) == \
        pytest.approx(0.4, abs=1e-15)
    text = textwrap.dedent("""\
        channels:
          index.mcp: [{shape: exp, to: 0.9, duration: 1.2}]
        """)
    g = parse_gesture(yamlio.loads(text, "d.yaml"), "d.yaml", OpenHand())
    seg = g.tracks[CHANNEL].segments[0]
    assert isinstance(seg, curves.ExpTo) and seg.k == pytest.approx(3.0, abs=1e-12)   # tau = duration/3
