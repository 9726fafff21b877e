"""The curve families of a spectrum, each defined once (docs/spectra.md "Shapes", "Adding a curve family").

One :class:`CurveFamily` per shape a gesture file can name: how a file writes it (by its values, and
perhaps in the paper's own parameters, every key with its kind and default), the segment of
``controller.motion.curves`` it builds (scalar and vectorized paths), whether ``handctl fit`` fits it and
how, whether a transition can be timed by it, and its line in the docs. Gesture parsing
(``controller.motion.gesture``), transitions (``controller.motion.transitions``), the fitter
(``controller.fit``) and the shape tables of docs/spectra.md all read :data:`FAMILIES`, so a new family
is one entry here plus its formula in ``curves``.

:data:`FAMILIES` lists the families simplest first: the fitter tries them in that order, and a tie in
its model selection goes to the earlier one.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from fractions import Fraction

import numpy as np

from controller.motion import curves
from controller.motion.curves import Segment

BASE_KEYS = frozenset({"shape", "duration", "start"})     # keys every segment may have


class ParamKind(Enum):
    """What values a parameter takes (and how the reader checks it)."""

    UNIT = "unit"            # a contraction in [0, 1]
    POSITIVE = "positive"    # > 0
    NUMBER = "number"        # any finite number


@dataclass(frozen=True)
class Param:
    """One key of a written form besides ``shape``, ``duration`` and ``start``."""

    key: str
    kind: ParamKind = ParamKind.NUMBER
    default: float | None = None   # None: the key is required
    per_duration: bool = False     # the default is this fraction of the segment's duration
    unit: str = ""                 # for the docs: "s", "degrees"
    refusal: str | None = None     # a POSITIVE key's error for a value <= 0 ({value:g}, {duration:g})

    def default_value(self, duration: float) -> float | None:
        """The value a segment of ``duration`` s takes when the file leaves the key out."""
        if self.default is None:
            return None
        return duration * self.default if self.per_duration else self.default

    @property
    def default_doc(self) -> str:
        """The default as the docs write it: ``duration/3``, ``0.5``."""
        if self.default is None:
            return ""
        if not self.per_duration:
            return f"{self.default:g}"
        frac = Fraction(self.default).limit_denominator(1000)
        return "duration" if frac == 1 else f"duration/{frac.denominator}" if frac.numerator == 1 \
            else f"{frac.numerator}/{frac.denominator} of the duration"


@dataclass(frozen=True)
class EndpointForm:
    """By its values: ``u = (1 − w(s; q))·a + w(s; q)·b`` from ``a`` (``start_key``) to ``b`` (``end_key``),
    ``s = t/duration``, with an optional shape parameter ``param`` (the fitter's q, or duration/q)."""

    w: Callable[[np.ndarray, float], np.ndarray]   # w(s; q), vectorized
    build: Callable[..., Segment]                  # (a, b, duration[, the parameter as written]) → segment
    param: Param | None = None
    per_duration: bool = False      # the file writes duration/q (τ, β), not q itself
    start_key: str = "from"         # the start value a; default: where the previous segment ended
    end_key: str | None = "to"      # the end value b; None: the segment stays at a (b = a)

    @property
    def keys(self) -> frozenset[str]:
        """The keys of this form besides ``BASE_KEYS``."""
        own = {self.start_key} | ({self.end_key} if self.end_key else set())
        return frozenset(own | ({self.param.key} if self.param else set()))

    @property
    def value_keys(self) -> tuple[str, ...]:
        """The keys that say a segment is written in this form."""
        return (self.start_key, self.end_key) if self.end_key else (self.start_key,)

    def segment(self, a: float, b: float, duration: float, value: float | None = None) -> Segment:
        """The segment; ``value`` is the shape parameter as the file writes it (needed iff ``param``)."""
        if self.param is None:
            return self.build(a, b, duration)
        if value is None:
            raise ValueError(f"this shape needs its {self.param.key}")
        return self.build(a, b, duration, value)

    def file_value(self, q: float, duration: float) -> float:
        """The shape parameter as the file writes it, from the fitter's q."""
        return duration / q if self.per_duration else q

    def file_parameter(self, q: float, duration: float) -> tuple[str, float] | None:
        """``(key, value)`` of the shape parameter in the file, or None if the form has none."""
        return None if self.param is None else (self.param.key, self.file_value(q, duration))


@dataclass(frozen=True)
class PointsForm:
    """Through knots ``points: [[t, u], ...]`` (t since the segment started): its duration is the last
    knot's time; a first knot after t = 0 starts the segment at ``start_key`` (default the previous end)."""

    build: Callable[[list[float], list[float]], Segment]   # (times, values) → segment
    start_key: str = "from"
    points_key: str = "points"

    @property
    def keys(self) -> frozenset[str]:
        return frozenset({self.start_key, self.points_key})


@dataclass(frozen=True)
class PaperForm:
    """In the paper's own parameters: ``build(*values in the order of params, duration)``."""

    params: tuple[Param, ...]
    build: Callable[..., Segment]
    doc: str                        # the curve, for the docs

    @property
    def keys(self) -> frozenset[str]:
        return frozenset(p.key for p in self.params)

    @property
    def required(self) -> tuple[str, ...]:
        """The keys without a default, sorted."""
        return tuple(sorted(p.key for p in self.params if p.default is None))


@dataclass(frozen=True)
class FitSpec:
    """How ``handctl fit`` fits a family's end-point form: a, b (unless it holds) and, with
    ``q_bounds``, the shape parameter q, searched in log space (controller/fit/segments.py)."""

    n_params: int                             # free parameters of one segment (for model selection)
    dw: Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray]]   # (∂w/∂s, ∂w/∂q)
    q_bounds: tuple[float, float] | None = None    # natural-unit bounds of q; None: no shape parameter
    grid: tuple[float, ...] = ()              # starting points of a search over q with many minima
    end_weight: Callable[[float], float] | None = None    # w(1; q) where it is not 1 (0 for a hold)
    d_end_weight: Callable[[float], float] | None = None  # ∂w(1)/∂q where w(1) depends on q


@dataclass(frozen=True)
class TransitionForm:
    """The family as a transition's time scaling (``transition: {shape: ...}`` of a sequence)."""

    w: Callable[[float, float], float]                  # (s, k) → w, s already in [0, 1]
    w_many: Callable[[np.ndarray, float], np.ndarray]
    peak_rate: Callable[[float], float]                 # k → max dw/ds over [0, 1]
    curved: bool = False                                # takes the curvature k


@dataclass(frozen=True)
class Unsupported:
    """A role a family does not play, and why (every family says so rather than being left out)."""

    why: str


@dataclass(frozen=True)
class CurveFamily:
    """One shape of a spectrum's segments, everything about it in one place."""

    name: str
    doc: str                                   # the curve by its values, for the docs
    form: EndpointForm | PointsForm            # how a file writes it by its values
    paper: PaperForm | None                    # in the paper's parameters (None: no such form)
    fit: FitSpec | Unsupported                 # how handctl fit fits it, or why it does not
    transition: TransitionForm | Unsupported   # as a transition's time scaling, or why not

    @property
    def paper_only(self) -> frozenset[str]:
        """Keys only the paper form has: they tell the two forms apart."""
        return self.paper.keys - self.form.keys if self.paper else frozenset()


def _periodic(cosine: bool) -> Callable[..., Segment]:
    def build(center: float, amplitude: float, period: float, phase_deg: float, duration: float) -> Segment:
        return curves.Periodic(cosine, center, amplitude, period, math.radians(phase_deg), duration)

    return build


def _hold(a: float, b: float, duration: float) -> Segment:
    return curves.Hold(a, duration)


def _zero(q: float) -> float:
    return 0.0


_U0 = Param("u0", ParamKind.UNIT)
_ALPHA = Param("alpha")
_PERIODIC = (Param("center", ParamKind.UNIT), Param("amplitude"), Param("period", ParamKind.POSITIVE),
             Param("phase", default=0.0, unit="degrees"))
_NOT_A_MOVE = "it does not move from rest to rest between two postures"

FAMILIES: dict[str, CurveFamily] = {f.name: f for f in (
    CurveFamily(
        "hold", "constant",
        EndpointForm(curves.w_hold, _hold, start_key="value", end_key=None),
        None,
        FitSpec(1, curves.dw_hold, end_weight=_zero),
        Unsupported("it stays where it is"),
    ),
    CurveFamily(
        "linear", "a + (b − a)·s (eq. 5)",
        EndpointForm(curves.w_linear, curves.LinearTo),
        PaperForm((_U0, _ALPHA), curves.PaperLinear, "u0 + α t (eq. 5)"),
        FitSpec(2, curves.dw_linear),
        TransitionForm(curves.ease_linear, curves.ease_linear_many, curves.peak_linear),
    ),
    CurveFamily(
        "power", "a + (b − a)·s^p; p < 1 fast then slow, p > 1 slow then fast",
        EndpointForm(curves.w_power, curves.PowerTo, Param("exponent", ParamKind.POSITIVE, 0.5)),
        PaperForm((_U0, _ALPHA, Param("exponent", ParamKind.POSITIVE)), curves.PaperPower, "u0 + α t^p"),
        FitSpec(3, curves.dw_power, (0.05, 20.0)),
        Unsupported("s^p starts (p < 1) or ends (p > 1) at full speed, and a move must end at rest"),
    ),
    CurveFamily(
        "exp", "slow then fast: a + (b − a)·(e^{t/τ} − 1)/(e^{D/τ} − 1) (eq. 6)",
        EndpointForm(curves.w_exp, curves.ExpTo, Param("tau", ParamKind.POSITIVE, 1.0 / 3.0, per_duration=True,
                                                       unit="s"), per_duration=True),
        PaperForm((_U0, Param("tau", ParamKind.POSITIVE)), curves.PaperExp, "u0 + (e^{t/τ} − 1) (eq. 6, see below)"),
        FitSpec(3, curves.dw_exp, (0.05, 40.0)),
        TransitionForm(curves.ease_exp, curves.ease_exp_many, curves.peak_exp, curved=True),
    ),
    CurveFamily(
        "log", "fast then slow: a + (b − a)·ln(1 + t/β)/ln(1 + D/β) (eq. 7)",
        EndpointForm(curves.w_log, curves.LogTo, Param("beta", ParamKind.POSITIVE, 1.0 / 10.0, per_duration=True,
                                                       unit="s"), per_duration=True),
        PaperForm((_ALPHA, Param("beta", ParamKind.POSITIVE, refusal=(
            "log argument t + beta must stay > 0 over the segment (t from 0 to {duration:g} s), but at t = 0 "
            "it is beta = {value:g}"))), curves.PaperLog,
            "α·lg(t + β), base-10 (eq. 7); β > 0 keeps t + β > 0 over the segment"),
        FitSpec(3, curves.dw_log, (0.05, 1.0e4)),
        TransitionForm(curves.ease_log, curves.ease_log_many, curves.peak_log, curved=True),
    ),
    CurveFamily(
        "cosine", "a + (b − a)·(1 − cos 2πns)/2: 0.5 = smooth ease, 1 = there and back",
        EndpointForm(curves.w_cosine, curves.CosineTo, Param("cycles", ParamKind.POSITIVE, 0.5)),
        PaperForm(_PERIODIC, _periodic(True), "center + amplitude·cos(2πt/period + phase)"),
        FitSpec(3, curves.dw_cosine, (0.25, 40.0),
                grid=(0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 13.0, 16.0, 20.0,
                      25.0, 32.0, 40.0),
                end_weight=curves.end_cosine, d_end_weight=curves.d_end_cosine),
        TransitionForm(curves.ease_cosine, curves.ease_cosine_many, curves.peak_cosine),
    ),
    CurveFamily(
        "sine", "a + (b − a)·sin 2πns: 0.25 = quarter sine, 0.5 = there and back",
        EndpointForm(curves.w_sine, curves.SineTo, Param("cycles", ParamKind.POSITIVE, 0.25)),
        PaperForm(_PERIODIC, _periodic(False), "center + amplitude·sin(2πt/period + phase)"),
        Unsupported("its quarter sine is the fast-then-slow ease that power and log fit already, and its "
                    "longer swings go past its start value; cosine cycles fit back-and-forth motion"),
        Unsupported(_NOT_A_MOVE),
    ),
    CurveFamily(
        "keyframes", "monotone cubic through the points (below)",
        PointsForm(curves.Keyframes),
        None,
        Unsupported("knots fit anything; the fitter's answer is the fewest closed-form segments"),
        Unsupported("a transition's path is planned, not drawn through points"),
    ),
)}


# --------------------------------------------------------------------------------------------------
# The shape tables of docs/spectra.md, written from FAMILIES (tests/motion/test_motion_families.py
# checks that the page holds them as written here).

def _param_doc(p: Param, paper: bool) -> str:
    text = f"`{p.key}`"
    if paper:
        extra = ", ".join(x for x in (p.unit, p.default_doc) if x)
        return text + (" > 0" if p.kind is ParamKind.POSITIVE else "") + (f" ({extra})" if extra else "")
    return text + (f" {p.unit}" if p.unit else "") + (f" ({p.default_doc})" if p.default is not None else "")


def _form_doc(form: EndpointForm | PointsForm) -> str:
    if isinstance(form, PointsForm):
        return f"`{form.points_key}: [[t, u], ...]`"
    if form.end_key is None:
        return f"`{form.start_key}` (the previous end)"
    return _param_doc(form.param, paper=False) if form.param else "—"


def _yes(role: FitSpec | TransitionForm | Unsupported) -> str:
    return "—" if isinstance(role, Unsupported) else "yes"


def endpoint_table() -> str:
    """The table of every family by its values, with what fits and times transitions."""
    rows = ["| shape | optional parameter (default) | curve from a to b, s = t/duration | `fit` | transition |",
            "|---|---|---|---|---|"]
    rows += [f"| `{f.name}` | {_form_doc(f.form)} | {f.doc} | {_yes(f.fit)} | {_yes(f.transition)} |"
             for f in FAMILIES.values()]
    return "\n".join(rows)


def paper_table() -> str:
    """The table of the families that have a form in the paper's parameters."""
    rows = ["| shape | fields | curve |", "|---|---|---|"]
    rows += [f"| `{f.name}` | {', '.join(_param_doc(p, paper=True) for p in f.paper.params)} | {f.paper.doc} |"
             for f in FAMILIES.values() if f.paper]
    return "\n".join(rows)
