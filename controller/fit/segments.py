"""Fit a multi-curve spectrum to measured joint angles (the paper's §4 experiment).

One channel at a time: the measured angles θ_i at times t_i become contractions u_i through the exact
inverse kinematics; the samples are cut into the fewest segments each of which one of the paper's
curve families fits within tolerance; then the whole piecewise curve — start value, end values, shape
parameters and breakpoint times — is refined jointly as one continuous curve by robust least squares.
Curves live in u (that is what a spectrum is), but every error is judged in joint angle, exactly
(through the kinematics, not a linearization): near the open hand the paper's chord geometry makes θ
grow like sqrt(u − u0), so a u error too small to notice there can be several degrees.

Families: every curve family that ``controller.motion.families`` gives a ``FitSpec``, in its end-point
form ``u = (1 − w(s; q))·a + w(s; q)·b``, ``s = (t − t_start)/duration``, tried simplest first (the
registry's order); the registry also says how each is written back to the gesture file.

A segment passes when its mean |angle error| is within the angle tolerance and no run of
``PEAK_WINDOW`` samples misses by more than ``PEAK_FACTOR`` × the tolerance on average (noise averages
out over a run; a missed corner or a short flick does not). Among the families that pass, the simplest
adequate one wins (BIC). The tolerance is on the angle, not on ε: u's sensitivity to the angle varies by
an order of magnitude over a joint's range (steep on the extension side of the open hand, θ growing
like sqrt(u − u0) just past it), so a tolerance on u would over-fit some stretches and miss others,
while the angle is what the joints do. ε is computed and reported for every channel.

Error measure: the paper's eq. (9), ``ε = mean |y_p − y_f| / |y_p|``, computed on u. u is 0 only at a
joint's maximal hyperextension, where eq. (9) is undefined, so the denominator is floored at
``EPS_FLOOR_U`` (0.05): ``|y_p − y_f| / max(|y_p|, 0.05)``. For every realistic posture u is far above
the floor (the open hand is 3/11, 1/3, 2/5), so this is eq. (9) itself.

Noise: estimated from the data — the scatter of each angle sample about the line through its two
neighbours (robust median), which works with uneven sample times and gaps. A tolerance below what the
noise allows cannot be met by any smooth curve, so the working tolerance is
``max(tolerance, 1.5 × the mean error noise alone gives)``, and the result says when it was raised.
"""
from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from controller.extras import missing_extra
from controller.fit.brent import minimize_bounded
from controller.motion.families import FAMILIES as CURVE_FAMILIES
from controller.motion.families import CurveFamily, EndpointForm, FitSpec

if TYPE_CHECKING:
    from controller.fit.recording import Recording
    from controller.model.hand import HandModel
    from controller.model.kinematics import Kinematics
    from controller.model.linear import MixedKinematics

EPS_FLOOR_U = 0.05                    # denominator floor of eq. (9) on u (see module docstring)
DEFAULT_TOLERANCE_DEG = 0.5           # mean joint-angle error per segment
NOISE_MARGIN = 1.5                    # working tolerance ≥ this × the error pure noise would give
PEAK_FACTOR = 2.0                     # a PEAK_WINDOW-sample run may miss by this × the angle tolerance
PEAK_WINDOW = 5
MIN_SEGMENT_S = 0.02                  # shortest segment the fit writes (s)
MAX_REFINE_ROUNDS = 3
FIRST_PROBE = 12                      # samples: the first segment length the search tries
PLACE_CANDIDATES = 16                 # breakpoint positions tried per window
SLOPE_STEP_U = 1e-3                   # finite-difference step for dθ/du (LS weights only)
RESOLUTION_DEG = 0.01                 # angle differences below this do not tell two curves apart
MEMO_FITS = 100_000                   # fits and answers a channel's search remembers (~30 MB at most)
DENSE_REFINE_PARAMS = 64              # above this many parameters the joint refinement goes sparse (LSMR)

ThetaOfU = Callable[[np.ndarray], np.ndarray]


def _optimize() -> Any:
    """scipy.optimize, imported lazily: fitting is the only part of handctl that needs scipy."""
    try:
        import scipy.optimize as opt
    except ImportError:
        raise missing_extra("fitting", "scipy", "fit") from None
    return opt


# --------------------------------------------------------------------------------------------------
# Curve families

@dataclass(frozen=True)
class Family:
    """A curve family as fitted: its end-point form and how the fitter treats it (``FitSpec``), both
    from ``controller.motion.families``; ``q`` is its shape parameter (k, p or n), searched in log space.
    Its properties are worked out once (the searches read them ~10^6 times a fit)."""

    curve: CurveFamily
    form: EndpointForm
    spec: FitSpec

    @functools.cached_property
    def name(self) -> str:
        return self.curve.name

    @functools.cached_property
    def n_params(self) -> int:
        return self.spec.n_params

    @functools.cached_property
    def q_bounds(self) -> tuple[float, float] | None:
        return self.spec.q_bounds

    @functools.cached_property
    def grid(self) -> tuple[float, ...]:
        return self.spec.grid

    @functools.cached_property
    def w(self) -> Callable[[np.ndarray, float], np.ndarray]:
        return self.form.w

    @functools.cached_property
    def dw(self) -> Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray]]:
        return self.spec.dw

    @functools.cached_property
    def has_shape(self) -> bool:
        return self.spec.q_bounds is not None

    @functools.cached_property
    def holds(self) -> bool:
        """The segment has no end value of its own (a hold: b = a, nothing to fit but a)."""
        return self.form.end_key is None

    @functools.cached_property
    def log_q_bounds(self) -> tuple[float, float]:
        """ln of q's bounds, the space q is searched in (a family with a shape parameter)."""
        if self.q_bounds is None:
            raise ValueError(f"the {self.name} family has no shape parameter")
        return math.log(self.q_bounds[0]), math.log(self.q_bounds[1])

    def start_grid(self, samples: int) -> list[float]:
        """The grid values a search over ``samples`` samples starts from: at least 8 samples a cycle
        (at most 0.5 cycles on fewer than 8 samples); the search then stays between these."""
        return [v for v in self.grid if v <= max(0.5, samples / 8.0)]

    def end_weight(self, q: float) -> float:
        """w(1): the end value is (1 − w(1))·a + w(1)·b."""
        return 1.0 if self.spec.end_weight is None else self.spec.end_weight(q)

    def d_end_weight(self, q: float) -> float:
        """∂w(1)/∂q (nonzero only for a family whose end depends on its parameter)."""
        return 0.0 if self.spec.d_end_weight is None else self.spec.d_end_weight(q)

    def file_parameter(self, q: float, duration: float) -> tuple[str, float] | None:
        """The shape parameter as the gesture file writes it."""
        return self.form.file_parameter(q, duration)


def _fitted(curve: CurveFamily) -> Family | None:
    if not isinstance(curve.fit, FitSpec):
        return None
    if not isinstance(curve.form, EndpointForm):
        raise TypeError(f"the {curve.name} family has a FitSpec but no end-point form to fit")
    return Family(curve, curve.form, curve.fit)


FAMILIES: dict[str, Family] = {f.name: f for f in map(_fitted, CURVE_FAMILIES.values()) if f is not None}
ORDER: tuple[str, ...] = tuple(FAMILIES)                                  # simplest first
# For breakpoint placement: the families without a multimodal search over q (the cheap ones).
PLACE_ORDER: tuple[str, ...] = tuple(name for name, f in FAMILIES.items() if not f.grid)
UNSHAPED: tuple[str, ...] = tuple(name for name, f in FAMILIES.items() if not f.has_shape)   # closed form
# The families whose w(s; q) is monotone in s for every q in their bounds (those without a multimodal
# search over q: a periodic family turns); tests/fit/test_fit_roundtrip.py checks it for each.
MONOTONE: frozenset[str] = frozenset(name for name, f in FAMILIES.items() if not f.grid)
# A periodic family is monotone too while its cycles stay at or below this: (1 − cos 2πns)/2 rises over
# s ∈ [0, 1] up to n = 1/2. On a few samples its search never goes further (``Family.start_grid``), so
# the same bound rules it out (tests/fit/test_fit_busy.py checks both).
MONOTONE_CYCLES: dict[str, float] = {"cosine": 0.5}


# --------------------------------------------------------------------------------------------------
# Error measures

# The reductions the searches run ~10^6 times on a few samples each, as the ufuncs' own reduce:
# what ndarray.sum / np.max compute (the same pairwise sum, the same NaN rule) without their wrappers.
_sum = np.add.reduce
_largest = np.maximum.reduce


def relative_weights(y: np.ndarray) -> np.ndarray:
    """1 / max(|y|, floor): eq. (9)'s per-sample weight."""
    return 1.0 / np.maximum(np.abs(y), EPS_FLOOR_U)


def epsilon(measured: np.ndarray, fitted: np.ndarray) -> float:
    """Paper eq. (9) on u, with the documented floor: mean |y_p − y_f| / max(|y_p|, 0.05)."""
    measured = np.asarray(measured, dtype=float)
    if measured.size == 0:
        return 0.0
    return float(np.mean(np.abs(measured - np.asarray(fitted, dtype=float)) * relative_weights(measured)))


def local_peak(residuals: np.ndarray) -> float:
    """Max |moving mean| of ``residuals`` over PEAK_WINDOW samples (all of them if fewer)."""
    r = np.asarray(residuals, dtype=float)
    if r.size == 0:
        return 0.0
    if r.size < PEAK_WINDOW:
        return abs(float(_sum(r)) / r.shape[0])
    csum = np.concatenate(([0.0], np.cumsum(r)))
    means = (csum[PEAK_WINDOW:] - csum[:-PEAK_WINDOW]) / PEAK_WINDOW
    return float(_largest(np.abs(means)))


def monotone_miss(theta: np.ndarray) -> float:
    """A lower bound of the mean |angle error| of any monotone curve through the samples.

    A non-decreasing curve g meets samples θ_i > θ_j (i < j) with |θ_i − g_i| + |θ_j − g_j| ≥ θ_i − θ_j,
    so its mean error is at least the largest drop over the count; a non-increasing one, the largest
    rise. A curve of a monotone family in u is monotone in θ too (θ(u) increases with u)."""
    n = theta.shape[0]
    if n < 2:
        return 0.0
    drop = float(_largest(np.maximum.accumulate(theta) - theta))
    rise = float(_largest(theta - np.minimum.accumulate(theta)))
    return min(drop, rise) / n


def passes(fit: SegmentFit, tolerance_deg: float) -> bool:
    """Mean angle error within the tolerance, and no PEAK_WINDOW-sample run beyond PEAK_FACTOR × it."""
    return fit.deg_mean <= tolerance_deg and fit.deg_peak <= PEAK_FACTOR * tolerance_deg


# --------------------------------------------------------------------------------------------------
# One segment, both ends free: the building block of the segmentation search

class Samples:
    """A stretch of one channel: normalized time ``s``, u, θ, and the sums of its squared LS weights
    (``g2``, deg² per u²) that every shape tried on it shares; ``yy`` is u², if the caller has it."""

    __slots__ = ("moments", "s", "theta", "y")

    def __init__(self, s: np.ndarray, y: np.ndarray, theta: np.ndarray, g2: np.ndarray,
                 yy: np.ndarray | None = None) -> None:
        self.s, self.y, self.theta = s, y, theta
        self.moments = _Moments(y, g2, y * y if yy is None else yy)


@dataclass(frozen=True, slots=True)
class SegmentFit:
    family: str
    a: float
    b: float
    q: float                 # shape parameter (natural units); 0 for hold/linear
    sse_deg: float           # sum of squared angle errors (deg²)
    deg_mean: float          # mean |angle error| (deg)
    deg_peak: float          # largest PEAK_WINDOW-sample mean angle error (deg); inf if not computed


class _Moments:
    """The weighted sums of one segment's samples that every shape tried on it shares."""

    __slots__ = ("g2", "s_g", "s_gy", "s_gyy", "y")

    def __init__(self, y: np.ndarray, g2: np.ndarray, yy: np.ndarray) -> None:
        self.y, self.g2 = y, g2
        self.s_g = float(_sum(g2))
        self.s_gy = float(np.dot(g2, y))
        self.s_gyy = float(np.dot(g2, yy))

    def solve(self, w: np.ndarray) -> tuple[float, float, float]:
        """Weighted least squares for ``y ≈ (1 − w)a + w b`` (a, b kept in [0, 1]) → (a, b, weighted SSE).

        Three dot products per shape: the normal equations and the SSE are sums of moments."""
        gw = self.g2 * w
        s_w = float(_sum(gw))
        s_ww = float(gw.dot(w))
        s_wy = float(gw.dot(self.y))
        s_g, s_gy = self.s_g, self.s_gy
        spp = s_g - 2.0 * s_w + s_ww
        spw = s_w - s_ww
        spy = s_gy - s_wy
        det = spp * s_ww - spw * spw
        scale = spp * s_ww
        # min/max written as comparisons (this runs some 10^5 times a fit): the same values, NaN and -0.0 alike
        if abs(det) <= 1e-12 * (scale if not scale < 1e-300 else 1e-300):
            a = b = s_gy / s_g
        else:
            a = (spy * s_ww - s_wy * spw) / det
            b = (s_wy * spp - spy * spw) / det
        a = 0.0 if a < 0.0 else a
        a = 1.0 if a > 1.0 else a
        b = 0.0 if b < 0.0 else b
        b = 1.0 if b > 1.0 else b
        sse = self.s_gyy - 2.0 * (a * spy + b * s_wy) + a * a * spp + 2.0 * a * b * spw + b * b * s_ww
        return a, b, (0.0 if sse < 0.0 else sse)


def _judge(name: str, a: float, b: float, q: float, w: np.ndarray, x: Samples, theta_of_u: ThetaOfU,
           peak_within: float) -> SegmentFit:
    model = (1.0 - w) * a + w * b
    dtheta = x.theta - theta_of_u(model)
    n = dtheta.shape[0]                    # means as sum / n: what ndarray.mean computes, without its wrapper
    mean = float(_sum(np.abs(dtheta))) / n
    # A fit whose mean already misses fails ``passes`` whatever its peak: most of the searches' fits.
    peak = local_peak(dtheta) if mean <= peak_within else math.inf
    return SegmentFit(name, a, b, q, float(dtheta.dot(dtheta)), mean, peak)


def fit_segment(family: Family, x: Samples, theta_of_u: ThetaOfU, peak_within: float = math.inf) -> SegmentFit:
    """Best curve of ``family`` through the samples ``x``.

    Least squares in u weighted by each sample's degrees per unit u (so angle noise weighs the same
    everywhere; the shape parameter by a bounded 1-D search, the two end values in closed form for
    each shape), then judged exactly in angle through ``theta_of_u``. The local peak error is computed
    only when the mean error is at most ``peak_within`` (else it is inf): ``passes`` with a tolerance
    of at most ``peak_within`` gives the same answer either way.
    """
    moments = x.moments
    if family.holds:
        a = min(max(moments.s_gy / moments.s_g, 0.0), 1.0)
        return _judge(family.name, a, a, 0.0, family.w(x.s, 0.0), x, theta_of_u, peak_within)
    if not family.has_shape:
        w = family.w(x.s, 0.0)
        a, b, _ = moments.solve(w)
        return _judge(family.name, a, b, 0.0, w, x, theta_of_u, peak_within)
    w_of, s, solve, exp = family.w, x.s, moments.solve, math.exp
    tried: dict[float, tuple[np.ndarray, tuple[float, float, float]]] = {}   # log q → its w and solution

    def cost(logq: float) -> float:
        w = w_of(s, exp(logq))
        tried[logq] = w, (ab := solve(w))
        return ab[2]

    lo, hi = family.log_q_bounds
    if family.grid:                           # multimodal (periodic): grid first, ≥ 8 samples a cycle
        xs = [math.log(v) for v in family.start_grid(x.s.shape[0])]
        costs = [cost(v) for v in xs]
        i = int(np.argmin(costs))
        lo, hi = xs[max(i - 1, 0)], xs[min(i + 1, len(xs) - 1)]
        best_x, best_cost = xs[i], costs[i]
    else:
        best_x, best_cost = lo, math.inf
    if hi > lo:
        res = minimize_bounded(cost, lo, hi, xatol=1e-4)
        if res.fun <= best_cost:
            best_x = res.x
    q = math.exp(best_x)
    known = tried.get(best_x)             # the search evaluated it (unless NaN costs left the start unevaluated)
    if known is None:
        w = family.w(x.s, q)
        known = w, moments.solve(w)
    w, (a, b, _) = known
    return _judge(family.name, a, b, q, w, x, theta_of_u, peak_within)


@functools.lru_cache(maxsize=4096)
def _monotone_here(name: str, samples: int) -> bool:
    """Whether every curve the family's search can return on ``samples`` samples is monotone."""
    if name in MONOTONE:
        return True
    cycles = MONOTONE_CYCLES.get(name)
    return cycles is not None and max(FAMILIES[name].start_grid(samples), default=math.inf) <= cycles


def best_fit(x: Samples, theta_of_u: ThetaOfU, tol: float, first_passing: bool = False,
             order: tuple[str, ...] = ORDER, fit_of: Callable[[str], SegmentFit] | None = None) -> SegmentFit:
    """The family that fits best by BIC among those within ``tol`` degrees (else the smallest error).

    With ``first_passing`` it returns the first family (simplest first) within ``tol``: enough to know
    whether a segment is feasible, at a fraction of the cost. ``fit_of(name)``, if given, is
    ``fit_segment`` of that family on ``x`` (remembered by the caller).
    """
    if fit_of is None:
        fit_of = lambda name: fit_segment(FAMILIES[name], x, theta_of_u, tol)  # noqa: E731
    fits: list[SegmentFit] = []
    # A monotone family cannot pass where the samples turn by more than the tolerance allows
    # (``monotone_miss``); asked only whether some family passes, those are not tried.
    hopeless = first_passing and monotone_miss(x.theta) > tol
    for name in order:
        if FAMILIES[name].has_shape and x.y.shape[0] < 4:
            continue                         # three parameters need more than three samples
        if hopeless and _monotone_here(name, x.y.shape[0]):
            continue
        f = fit_of(name)
        if first_passing and passes(f, tol):
            return f
        fits.append(f)
    if not fits:                              # every family skipped as hopeless: one (failing) fit
        fits.append(fit_of(order[0]))
    passing = [f for f in fits if passes(f, tol)]
    if not passing:
        return min(fits, key=lambda f: f.sse_deg)
    n = x.y.shape[0]

    def bic(f: SegmentFit) -> float:
        # Errors below the resolution of a recording are ties, which the simpler family wins.
        return n * math.log(max(f.sse_deg / n, RESOLUTION_DEG ** 2)) + FAMILIES[f.family].n_params * math.log(n)

    return min(passing, key=bic)


# --------------------------------------------------------------------------------------------------
# A whole channel

@dataclass(frozen=True)
class FittedSegment:
    """One segment of the fitted curve, in spectrum time (0 = the recording's first sample)."""

    family: str
    start: float             # s
    duration: float          # s
    a: float                 # start value (u)
    b: float                 # the end-point form's `to`
    q: float                 # shape parameter, natural units (k, p or n); 0 if none

    @property
    def end_value(self) -> float:
        w1 = FAMILIES[self.family].end_weight(self.q)
        return (1.0 - w1) * self.a + w1 * self.b

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        s = np.clip((t - self.start) / self.duration, 0.0, 1.0)
        w = FAMILIES[self.family].w(s, self.q)
        return (1.0 - w) * self.a + w * self.b


def evaluate_segments(segments: list[FittedSegment], t: np.ndarray) -> np.ndarray:
    """The piecewise curve at spectrum times ``t``."""
    t = np.asarray(t, dtype=float)
    starts = np.array([seg.start for seg in segments])
    idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(segments) - 1).ravel()
    # ``FittedSegment.evaluate``'s operations on every sample at once, but w's, which are one call
    # per segment on its samples (grouped by a stable sort: each group in its own order)
    flat = t.ravel()
    s = np.clip((flat - starts[idx]) / np.array([seg.duration for seg in segments])[idx], 0.0, 1.0)
    order = np.argsort(idx, kind="stable")
    edges = np.searchsorted(idx[order], np.arange(len(segments) + 1)).tolist()
    w = np.empty(flat.shape)
    for i, seg in enumerate(segments):
        if edges[i + 1] > edges[i]:
            sel = order[edges[i]:edges[i + 1]]
            w[sel] = FAMILIES[seg.family].w(s[sel], seg.q)
    a = np.array([seg.a for seg in segments])[idx]
    b = np.array([seg.b for seg in segments])[idx]
    return ((1.0 - w) * a + w * b).reshape(t.shape)


@dataclass
class ChannelFit:
    """The fitted curve of one channel and how well it matches the measured samples."""

    segments: list[FittedSegment]
    eps: float                       # eq. (9) over the whole channel
    mean_deg: float                  # mean |angle error| (deg)
    max_deg: float                   # max |angle error| (deg)
    tolerance: float                 # the working angle tolerance (deg, ≥ the requested one)
    noise_deg: float                 # mean |angle error| that the recording's noise alone gives
    notes: list[str] = field(default_factory=list)

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return evaluate_segments(self.segments, t)


class _Series:
    """One channel's samples with what the segmentation needs: weights and the noise level."""

    def __init__(self, t: np.ndarray, y: np.ndarray, theta: np.ndarray, theta_of_u: ThetaOfU,
                 tolerance: float) -> None:
        self.t, self.y, self.theta, self.theta_of_u = t, y, theta, theta_of_u
        up = theta_of_u(np.clip(y + SLOPE_STEP_U, 0.0, 1.0))
        down = theta_of_u(np.clip(y - SLOPE_STEP_U, 0.0, 1.0))
        span = np.clip(y + SLOPE_STEP_U, 0.0, 1.0) - np.clip(y - SLOPE_STEP_U, 0.0, 1.0)
        g = np.abs(up - down) / span
        median = float(np.median(g)) if g.size else 1.0
        self.g = np.clip(g, 0.05 * median, 20.0 * median)   # LS weights only; errors are judged exactly
        self.g2, self.yy = self.g * self.g, y * y          # what every stretch's sums start from
        n = t.shape[0]
        resid = np.zeros(0)
        if n >= 3:
            h1 = t[1:-1] - t[:-2]
            h2 = t[2:] - t[1:-1]
            w2 = h1 / (h1 + h2)
            w1 = 1.0 - w2
            resid = np.abs(theta[1:-1] - (w1 * theta[:-2] + w2 * theta[2:])) / np.sqrt(1.0 + w1 * w1 + w2 * w2)
        # Angle noise is Gaussian-like: σ = 1.4826 × median |residual|, E|noise| = 0.7979 σ.
        self.noise_deg = 0.7979 * 1.4826 * float(np.median(resid)) if resid.size else 0.0
        self.tolerance = max(tolerance, NOISE_MARGIN * self.noise_deg)
        self._memo: dict[tuple[int, int, bool, tuple[str, ...]], SegmentFit] = {}
        self._fits: dict[tuple[int, int, str], SegmentFit] = {}

    def samples(self, i: int, j: int) -> Samples:
        span = self.t[j] - self.t[i]
        s = (self.t[i:j + 1] - self.t[i]) / span if span > 0 else np.zeros(j - i + 1)
        sl = slice(i, j + 1)
        return Samples(s, self.y[sl], self.theta[sl], self.g2[sl], self.yy[sl])

    def best(self, i: int, j: int, first_passing: bool = False, order: tuple[str, ...] = ORDER) -> SegmentFit:
        """``best_fit`` of samples i..j (remembered: the searches ask for some stretches again)."""
        key = (i, j, first_passing, order)
        fit = self._memo.get(key)
        if fit is None:
            x = self.samples(i, j)

            def fit_of(name: str) -> SegmentFit:     # one family on i..j: the same whichever search asks
                k = (i, j, name)
                f = self._fits.get(k)
                if f is None:
                    f = self._fits[k] = fit_segment(FAMILIES[name], x, self.theta_of_u, self.tolerance)
                return f

            fit = best_fit(x, self.theta_of_u, self.tolerance, first_passing, order, fit_of)
            if len(self._memo) + len(self._fits) >= MEMO_FITS:
                self._memo.clear()
                self._fits.clear()
            self._memo[key] = fit
        return fit

    def feasible(self, i: int, j: int) -> bool:
        return passes(self.best(i, j, first_passing=True), self.tolerance)

    def reversed(self) -> _Series:
        """The same samples in reverse time order (for searching segments from the right)."""
        out = object.__new__(_Series)
        out.__dict__.update(self.__dict__)
        out.t = -self.t[::-1]
        out._memo = {}
        out._fits = {}
        for name in ("y", "theta", "g"):
            setattr(out, name, getattr(self, name)[::-1])
        out.g2, out.yy = np.ascontiguousarray(self.g2[::-1]), np.ascontiguousarray(self.yy[::-1])
        return out


def greedy_breaks(series: _Series) -> list[int]:
    """Sample indices where segments start/end, found left to right: each segment reaches as far as
    some family still fits within tolerance (galloping, then bisection). Neighbours share a sample.

    If a longer stretch passes whenever a shorter one does, this gives the fewest segments."""
    n = series.t.shape[0]
    breaks = [0]
    i = 0
    while i < n - 1:
        # Galloping first, the whole remainder only once the gallop reaches it: the same breaks as
        # trying the remainder first, without a fit over all the samples left at every break.
        good, bad = i + 1, n - 1              # two samples always fit (a line through them)
        probe = i + FIRST_PROBE
        while probe < bad:
            if series.feasible(i, probe):
                good = probe
                probe = i + 2 * (probe - i)
            else:
                bad = probe
                break
        else:
            if series.feasible(i, n - 1):
                breaks.append(n - 1)
                break
        while bad - good > 1:
            mid = (good + bad) // 2
            if series.feasible(i, mid):
                good = mid
            else:
                bad = mid
        breaks.append(good)
        i = good
    return breaks


def place_breaks(series: _Series, left: list[int]) -> list[int]:
    """Move each interior break to where the two segments beside it fit best (least angle SSE).

    The greedy search from the left puts every break as late as the tolerance allows; the same search
    from the right puts it as early as possible. With as many segments both ways, the best position
    lies between the two, so only that window is searched."""
    n = series.t.shape[0]
    right = [n - 1 - k for k in greedy_breaks(series.reversed())][::-1]
    if len(right) != len(left):
        return left
    out = list(left)
    for k in range(1, len(out) - 1):
        lo = max(min(left[k], right[k]) - 2, out[k - 1] + 2)
        hi = min(max(left[k], right[k]) + 2, out[k + 1] - 2)
        if hi <= lo:
            continue
        candidates = np.unique(np.linspace(lo, hi, min(PLACE_CANDIDATES, hi - lo + 1)).round().astype(int))
        # Each side tries the cheap closed-form shapes and the one the greedy search found for it.
        left_order = _place_order(series.best(out[k - 1], out[k], order=PLACE_ORDER).family)
        right_order = _place_order(series.best(out[k], out[k + 1], order=PLACE_ORDER).family)

        def cost(p: int, k: int = k, left: tuple[str, ...] = left_order,
                 right: tuple[str, ...] = right_order) -> float:
            return (series.best(out[k - 1], p, order=left).sse_deg
                    + series.best(p, out[k + 1], order=right).sse_deg)

        costs = [cost(int(p)) for p in candidates]
        best = int(candidates[int(np.argmin(costs))])
        step = int(candidates[1] - candidates[0]) if len(candidates) > 1 else 1
        if step > 1:                           # refine between the neighbouring candidates
            fine = [p for p in range(max(lo, best - step + 1), min(hi, best + step - 1) + 1) if p != best]
            fine_costs = [cost(p) for p in fine]
            if fine_costs and min(fine_costs) < min(costs):
                best = fine[int(np.argmin(fine_costs))]
        out[k] = best
    return out


def _place_order(family: str) -> tuple[str, ...]:
    return tuple(dict.fromkeys((*UNSHAPED, family)))


def merge_breaks(series: _Series, breaks: list[int]) -> list[int]:
    """Drop interior breaks whose two neighbouring segments one curve fits within tolerance."""
    breaks = list(breaks)
    k = 1
    while k < len(breaks) - 1:
        if series.feasible(breaks[k - 1], breaks[k + 1]):
            del breaks[k]
            k = max(1, k - 1)        # only the pair before the merge changed; those before it still fail
        else:
            k += 1
    return breaks


@dataclass
class _Layout:
    """The continuous parametrization of a piecewise curve for the joint refinement.

    Parameters: the first segment's start value, each non-hold segment's ``b``, each shaped segment's
    log shape parameter, and the interior breakpoint times. Every later start value follows from
    continuity, ``a_{i+1} = (1 − w_i(1))·a_i + w_i(1)·b_i`` (a hold passes its value on), so the
    curve cannot jump.
    """

    families: list[Family]
    t0: float
    t_end: float

    def index(self) -> tuple[list[int | None], list[int | None], list[int]]:
        """Positions in x of each segment's b and q, and of the breakpoints (a0 is x[0])."""
        return self._positions

    @functools.cached_property
    def _positions(self) -> tuple[list[int | None], list[int | None], list[int]]:
        # worked out once: the refinement asks at every evaluation
        pos = 1
        b_at: list[int | None] = []
        q_at: list[int | None] = []
        for fam in self.families:
            b_at.append(None if fam.holds else pos)
            pos += not fam.holds
            q_at.append(pos if fam.has_shape else None)
            pos += fam.has_shape
        return b_at, q_at, list(range(pos, pos + len(self.families) - 1))

    def unpack(self, x: np.ndarray) -> tuple[list[float], list[float], list[float], list[float]]:
        """x → (a per segment, b per segment, q per segment, boundaries incl. both ends)."""
        b_at, q_at, t_at = self.index()
        a_s: list[float] = []
        bs: list[float] = []
        qs: list[float] = []
        xs: list[float] = np.asarray(x, dtype=float).tolist()
        a = xs[0]
        for fam, bi, qi in zip(self.families, b_at, q_at, strict=False):
            a_s.append(a)
            q = math.exp(xs[qi]) if qi is not None else 0.0
            qs.append(q)
            if bi is None:
                bs.append(a)
                continue
            b = xs[bi]
            bs.append(b)
            w1 = fam.end_weight(q)
            a = (1.0 - w1) * a + w1 * b
        bounds = [self.t0] + [xs[k] for k in t_at] + [self.t_end]
        return a_s, bs, qs, bounds

    def segments(self, x: np.ndarray) -> list[FittedSegment]:
        a_s, bs, qs, bounds = self.unpack(x)
        return [FittedSegment(fam.name, bounds[i] - self.t0, bounds[i + 1] - bounds[i], a_s[i], bs[i], qs[i])
                for i, fam in enumerate(self.families)]

    def model(self, x: np.ndarray, t: np.ndarray, jacobian: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """u at sample times ``t`` (sorted, recording time) and, if asked, ∂u/∂x (analytic)."""
        if not jacobian:
            return self._sampled(x, t)[0], None
        b_at, q_at, t_at = self.index()
        a_s, bs, qs, bounds = self.unpack(x)
        n, p = t.shape[0], x.shape[0]
        u = np.empty(n)
        jac = np.zeros((n, p)) if jacobian else None
        da = np.zeros(p)                       # ∂a_i/∂x, carried along the continuity chain
        da[0] = 1.0
        cuts = [0, *np.searchsorted(t, np.array(bounds[1:-1]), side="right").tolist(), n]
        for i, fam in enumerate(self.families):
            k0, k1 = cuts[i], cuts[i + 1]
            dur = max(bounds[i + 1] - bounds[i], 1e-9)
            a, b, q = a_s[i], bs[i], qs[i]
            if k1 > k0:
                s = np.clip((t[k0:k1] - bounds[i]) / dur, 0.0, 1.0)
                w = fam.w(s, q)
                u[k0:k1] = (1.0 - w) * a + w * b
                if jac is not None:
                    blk = jac[k0:k1]
                    if fam.holds:
                        blk += da[None, :]
                    else:
                        blk += (1.0 - w)[:, None] * da[None, :]
                        blk[:, b_at[i]] += w
                        dws, dwq = fam.dw(s, q)
                        if q_at[i] is not None:
                            blk[:, q_at[i]] += (b - a) * dwq * q          # x holds log q
                        if i > 0:
                            blk[:, t_at[i - 1]] += (b - a) * dws * (s - 1.0) / dur
                        if i < len(self.families) - 1:
                            blk[:, t_at[i]] += (b - a) * dws * (-s) / dur
            if not fam.holds and jac is not None:
                w1 = fam.end_weight(q)
                nxt = (1.0 - w1) * da
                nxt[b_at[i]] += w1
                if q_at[i] is not None:
                    nxt[q_at[i]] += (b - a) * fam.d_end_weight(q) * q
                da = nxt
        return u, jac


    def _sampled(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int], np.ndarray]:
        """(u, w, s) at every sample, the first sample of each segment (and n), samples per segment.
        The same operations per sample as segment by segment, on all samples at once but w's."""
        a_s, bs, qs, bounds = self.unpack(x)
        n, count = t.shape[0], len(self.families)
        cuts = [0, *np.searchsorted(t, np.array(bounds[1:-1]), side="right").tolist(), n]
        rows = np.diff(cuts)                   # samples per segment
        dur = np.repeat([max(bounds[i + 1] - bounds[i], 1e-9) for i in range(count)], rows)
        s = np.clip((t - np.repeat(bounds[:-1], rows)) / dur, 0.0, 1.0)
        w = np.zeros(n)
        for i, fam in enumerate(self.families):
            if cuts[i + 1] > cuts[i]:
                w[cuts[i]:cuts[i + 1]] = fam.w(s[cuts[i]:cuts[i + 1]], qs[i])
        return (1.0 - w) * np.repeat(a_s, rows) + w * np.repeat(bs, rows), w, s, cuts, rows

    def model_sparse(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, Any]:
        """``model(x, t, jacobian=True)`` with ∂u/∂x as a sparse matrix (CSR, each row's columns in
        order): each sample depends on its segment's parameters and on the few that its start value
        inherits, so a curve of many segments has a Jacobian of a few entries per row. The entries are
        those of ``model``, each computed by the same operations; the element-wise ones run on all
        the samples at once, and only w and its derivatives are called segment by segment."""
        from scipy import sparse

        b_at, q_at, t_at = self.index()
        u, w, s, cuts, rows = self._sampled(x, t)
        a_s, bs, qs, bounds = self.unpack(x)
        n, p, count = t.shape[0], x.shape[0], len(self.families)
        dur = np.repeat([max(bounds[i + 1] - bounds[i], 1e-9) for i in range(count)], rows)
        a, b = np.repeat(a_s, rows), np.repeat(bs, rows)
        dws, dwq = np.zeros(n), np.zeros(n)
        # Each segment's entries as (column, source, factor): the value is factor × source[sample],
        # with the sources 1 − w, 1, w, ∂u/∂log q, ∂u/∂(its start), ∂u/∂(its end) (rows of ``table``).
        patterns: list[list[tuple[int, int, float]]] = []
        da: dict[int, float] = {0: 1.0}        # ∂a_i/∂x, its nonzero entries
        for i, fam in enumerate(self.families):
            k0, k1 = cuts[i], cuts[i + 1]
            q = qs[i]
            if k1 > k0 and not fam.holds:
                dws[k0:k1], dwq[k0:k1] = fam.dw(s[k0:k1], q)
            if fam.holds:
                entries = [(c, 1, v) for c, v in da.items()]
            else:
                entries = [(c, 0, v) for c, v in da.items()]
                entries.append((_known(b_at[i]), 2, 1.0))
                if q_at[i] is not None:
                    entries.append((_known(q_at[i]), 3, 1.0))
                if i > 0:
                    entries.append((t_at[i - 1], 4, 1.0))
                if i < count - 1:
                    entries.append((t_at[i], 5, 1.0))
            patterns.append(sorted(entries))
            if not fam.holds:
                w1 = fam.end_weight(q)
                nxt = {c: (1.0 - w1) * v for c, v in da.items()}
                bi = _known(b_at[i])
                nxt[bi] = nxt.get(bi, 0.0) + w1
                if q_at[i] is not None:
                    qi = _known(q_at[i])
                    nxt[qi] = nxt.get(qi, 0.0) + (bs[i] - a_s[i]) * fam.d_end_weight(q) * q
                da = {c: v for c, v in nxt.items() if v != 0.0}
        slope = (b - a) * dws
        table = np.stack([1.0 - w, np.ones(n), w, (b - a) * dwq * np.repeat(qs, rows),
                          slope * (s - 1.0) / dur, slope * (-s) / dur])
        # every sample gets its segment's pattern: entry j of row r is pattern[j] of r's segment
        width = np.array([len(pat) for pat in patterns])
        flat = [e for pat in patterns for e in pat]
        first = np.concatenate(([0], np.cumsum(width)[:-1]))
        per_row = np.repeat(width, rows)
        indptr = np.concatenate(([0], np.cumsum(per_row)))
        row_of = np.repeat(np.arange(n), per_row)
        pick = np.repeat(np.repeat(first, rows), per_row) + (np.arange(indptr[-1]) - indptr[row_of])
        cols = np.array([e[0] for e in flat], dtype=np.int64)[pick]
        source = np.array([e[1] for e in flat], dtype=np.int64)[pick]
        factor = np.array([e[2] for e in flat])[pick]
        values = table[source, row_of] * factor
        return u, sparse.csr_matrix((values, cols, indptr), shape=(n, p))


def _known(index: int | None) -> int:
    """A parameter position the family guarantees (a non-hold has b, a shaped family q)."""
    assert index is not None
    return index


def _refine(series: _Series, breaks_t: list[float], fits: list[SegmentFit]) -> list[FittedSegment]:
    """Joint least squares of the continuous curve (values, shapes, breakpoints), in angle, with an
    analytic Jacobian (one model evaluation per iteration instead of one per parameter)."""
    opt = _optimize()
    t, theta = series.t, series.theta
    families = [FAMILIES[f.family] for f in fits]
    layout = _Layout(families, breaks_t[0], breaks_t[-1])
    x0: list[float] = [fits[0].a]
    lo: list[float] = [0.0]
    hi: list[float] = [1.0]
    for fam, f in zip(families, fits, strict=False):
        if not fam.holds:
            x0.append(f.b)
            lo.append(0.0)
            hi.append(1.0)
        if fam.has_shape:
            qlo, qhi = fam.log_q_bounds
            x0.append(math.log(f.q))
            lo.append(qlo)
            hi.append(qhi)
    for k in range(1, len(breaks_t) - 1):
        reach = 0.45 * min(breaks_t[k] - breaks_t[k - 1], breaks_t[k + 1] - breaks_t[k])
        x0.append(breaks_t[k])
        lo.append(breaks_t[k] - reach)
        hi.append(breaks_t[k] + reach)
    lo_a, hi_a = np.array(lo), np.array(hi)
    span = np.maximum(hi_a - lo_a, 1e-12)
    x0a = np.clip(np.array(x0), lo_a + 1e-9 * span, hi_a - 1e-9 * span)

    h = 1e-6

    def residuals(x: np.ndarray) -> np.ndarray:
        return theta - series.theta_of_u(layout.model(x, t)[0])

    def slope_of(u: np.ndarray) -> np.ndarray:
        up, down = np.clip(u + h, 0.0, 1.0), np.clip(u - h, 0.0, 1.0)
        return (series.theta_of_u(up) - series.theta_of_u(down)) / np.maximum(up - down, 1e-300)

    def jacobian(x: np.ndarray) -> np.ndarray:
        # r = θ − Θ(u(x)): ∂r/∂x = −Θ'(u)·∂u/∂x, Θ' by a central difference of the exact kinematics.
        u, du = layout.model(x, t, jacobian=True)
        assert du is not None     # asked for with jacobian=True
        return -slope_of(u)[:, None] * du

    def sparse_jacobian(x: np.ndarray) -> Any:
        from scipy import sparse

        u, du = layout.model_sparse(x, t)
        return sparse.diags(-slope_of(u)) @ du

    # Plain least squares in angle (the maximum-likelihood fit for Gaussian angle noise). A robust loss
    # would treat the few samples of a fast onset as outliers and let a breakpoint slide past them.
    # A curve of many segments (a long, busy recording) has a sparse Jacobian: its dense SVD would
    # cost O(samples × parameters²) time and O(samples × parameters) memory, so it goes to LSMR.
    if len(x0a) <= DENSE_REFINE_PARAMS:
        res = opt.least_squares(residuals, x0a, jac=jacobian, bounds=(lo_a, hi_a), x_scale="jac", ftol=1e-5,
                                xtol=1e-5, gtol=1e-5, max_nfev=20 * len(x0a) + 20)
    else:
        res = opt.least_squares(residuals, x0a, jac=sparse_jacobian, bounds=(lo_a, hi_a), x_scale="jac",
                                ftol=1e-5, xtol=1e-5, gtol=1e-5, max_nfev=20 * len(x0a) + 20, tr_solver="lsmr")
    refined, start = layout.segments(res.x), layout.segments(x0a)
    # Keep the refinement only if it is no worse, overall and segment by segment.
    if _worst_excess(series, refined)[1] <= max(_worst_excess(series, start)[1], 1.0) and \
            float(np.mean(np.abs(residuals(res.x)))) <= float(np.mean(np.abs(residuals(x0a)))) * 1.0001:
        return refined
    return start


def fit_channel(t: np.ndarray, y: np.ndarray, theta: np.ndarray, theta_of_u: ThetaOfU,
                tolerance_deg: float = DEFAULT_TOLERANCE_DEG) -> ChannelFit:
    """Fit one channel: times ``t`` (strictly increasing), contractions ``y``, the measured angles
    ``theta`` they came from, and the channel's exact u → θ map; ``tolerance_deg`` is the mean angle
    error a segment may have (raised to what the noise allows)."""
    t = np.asarray(t, dtype=float)
    series = _Series(t, np.asarray(y, dtype=float), np.asarray(theta, dtype=float), theta_of_u, tolerance_deg)
    breaks = merge_breaks(series, place_breaks(series, greedy_breaks(series)))
    segments: list[FittedSegment] = []
    for _round in range(MAX_REFINE_ROUNDS):
        breaks = _drop_short(t, breaks)
        fits = [series.best(i, j) for i, j in itertools.pairwise(breaks)]
        segments = _refine(series, [float(t[i]) for i in breaks], fits)
        bad = _failing_segment(series, segments)
        if bad is None:
            break
        breaks = _split(series, segments, breaks, bad)
    segments = _join_holds(segments)
    fitted = evaluate_segments(segments, t - t[0])
    dtheta = np.abs(series.theta - theta_of_u(fitted))
    notes: list[str] = []
    if series.tolerance > tolerance_deg * (1 + 1e-9):
        notes.append(f"tolerance raised to {series.tolerance:.2g}° (the recording's noise alone gives "
                     f"{series.noise_deg:.2g}°)")
    return ChannelFit(segments, epsilon(series.y, fitted), float(np.mean(dtheta)), float(np.max(dtheta)),
                      series.tolerance, series.noise_deg, notes)


def _join_holds(segments: list[FittedSegment]) -> list[FittedSegment]:
    """Adjacent holds are one hold (continuity gives them the same value)."""
    out: list[FittedSegment] = []
    for seg in segments:
        if out and seg.family == out[-1].family and FAMILIES[seg.family].holds:
            prev = out.pop()
            seg = FittedSegment(prev.family, prev.start, prev.duration + seg.duration, prev.a, prev.a, 0.0)
        out.append(seg)
    return out


def _drop_short(t: np.ndarray, breaks: list[int]) -> list[int]:
    """Remove interior breaks that would make a segment shorter than MIN_SEGMENT_S."""
    out = [breaks[0]]
    for k in breaks[1:-1]:
        if t[k] - t[out[-1]] >= MIN_SEGMENT_S and t[breaks[-1]] - t[k] >= MIN_SEGMENT_S:
            out.append(k)
    out.append(breaks[-1])
    return out


def _segment_samples(series: _Series, segments: list[FittedSegment]) -> list[np.ndarray]:
    """Each segment's sample indices, both ends included (the times are increasing)."""
    local = series.t - series.t[0]
    starts = np.array([seg.start for seg in segments])
    lo = np.searchsorted(local, starts, side="left").tolist()
    hi = np.searchsorted(local, starts + np.array([seg.duration for seg in segments]), side="right").tolist()
    return [np.arange(a, b) for a, b in zip(lo, hi, strict=True)]


def _worst_excess(series: _Series, segments: list[FittedSegment]) -> tuple[int | None, float]:
    """The segment that misses the tolerance most, and by what factor (≤ 1: every segment passes)."""
    fitted = evaluate_segments(segments, series.t - series.t[0])
    dtheta = series.theta - series.theta_of_u(fitted)
    tol = series.tolerance
    worst, worst_excess = None, 0.0
    for i, idx in enumerate(_segment_samples(series, segments)):
        if idx.size < 3:
            continue
        excess = max(float(np.mean(np.abs(dtheta[idx]))) / tol, local_peak(dtheta[idx]) / (PEAK_FACTOR * tol))
        if excess > worst_excess:
            worst, worst_excess = i, excess
    return worst, worst_excess


def _failing_segment(series: _Series, segments: list[FittedSegment]) -> int | None:
    """Index of the segment that misses the tolerance worst after the joint fit (10% slack), if any."""
    worst, excess = _worst_excess(series, segments)
    return worst if excess > 1.1 else None


def _split(series: _Series, segments: list[FittedSegment], breaks: list[int], seg: int) -> list[int]:
    """Add a break inside segment ``seg`` at its sample of largest angle error."""
    idx = _segment_samples(series, segments)[seg]
    if idx.size < 3:
        return breaks
    fitted = evaluate_segments(segments, series.t[idx] - series.t[0])
    miss = np.abs(series.theta[idx] - series.theta_of_u(fitted))
    k = int(idx[int(np.argmax(miss[1:-1])) + 1])
    return sorted(set(breaks) | {k})


# --------------------------------------------------------------------------------------------------
# A whole recording

@dataclass
class RecordingFit:
    """Every recorded channel fitted, plus what the recording did not have."""

    source: str
    t0: float                                   # recording time of spectrum time 0 (the first sample)
    duration: float                             # s, last sample − first sample
    samples: int
    tolerance: float                            # deg, as requested
    channels: dict[str, ChannelFit]             # the hand's order
    u: dict[str, np.ndarray]                    # measured u per fitted channel (after clipping)
    missing: list[str]                          # channels the recording does not have
    clipped: dict[str, int]                     # samples outside the hand's range, clipped to it
    seconds: float = 0.0                        # fitting time
    hand_channels: tuple[str, ...] = ()         # the hand's driven channels (empty: the default hand's)

    def missing_note(self) -> list[str]:
        """What the fitted spectrum does for each joint the recording lacks."""
        from controller.names import CHANNELS

        lines: list[str] = []
        missing = set(self.missing)
        fingers: dict[str, list[str]] = {}
        for c in self.hand_channels or CHANNELS:
            fingers.setdefault(c.split(".")[0], []).append(c)
        for finger, chans in fingers.items():
            absent = [c for c in chans if c in missing]
            if len(absent) == len(chans):
                lines.append(f"{finger}: not in the recording; holds the open hand (u0)")
                continue
            for c in absent:
                if finger != "thumb" and c.endswith(".dip") and f"{finger}.pip" not in missing:
                    lines.append(f"{c}: not in the recording; follows the dip rule θ_dip = 2/3 θ_pip (eq. 2)")
                else:
                    lines.append(f"{c}: not in the recording; holds the open hand (u0)")
        return lines


def channel_theta_of_u(kinematics: Kinematics | MixedKinematics, index: int, u0: np.ndarray) -> ThetaOfU:
    """The exact u → θ map of one channel: that joint's own kinematics, the same formula on one row
    (``u0``, the other channels' values, does not enter: each joint's angle is its own u's)."""
    from controller.model.kinematics import Kinematics
    from controller.model.linear import make_kinematics

    one = make_kinematics([kinematics.joints[index]])
    if isinstance(one, Kinematics):
        return one.theta_deg_of_one()      # the same values, at a fraction of the calls' cost

    def theta_of_u(u: np.ndarray) -> np.ndarray:
        return np.asarray(one.theta_deg_rows(np.asarray(u, dtype=float)[None, :]), dtype=float)[0]

    return theta_of_u


def measured(recording: Recording, hand: HandModel) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """(θ clipped to the hand's range, u through the exact inverse kinematics, clipped counts).

    Both arrays are (N, channels) in the hand's order; channels the recording lacks are the open hand
    (θ = 0). u is only defined inside [θ_min, θ_max], so angles outside are clipped first (and counted)."""
    index = channel_index(hand)
    n = recording.t.shape[0]
    theta = np.zeros((n, len(index)))
    lo = np.asarray(hand.theta_min_deg, dtype=float)
    hi = np.asarray(hand.theta_max_deg, dtype=float)
    clipped: dict[str, int] = {}
    for channel, values in recording.theta_deg.items():
        i = index[channel]
        outside = (values < lo[i]) | (values > hi[i])
        if outside.any():
            clipped[channel] = int(outside.sum())
        theta[:, i] = np.clip(values, lo[i], hi[i])
    return theta, np.asarray(hand.kinematics.u_from_theta(theta), dtype=float), clipped


def fit_recording(recording: Recording, hand: HandModel, tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
                  on_channel: Callable[[str], None] | None = None) -> RecordingFit:
    """Fit every channel of a recording (``controller.fit.recording.Recording``) on ``hand``; linear
    joints fit in their own u (docs/hands.md), like the chord joints. ``on_channel(name)`` is called
    after each channel (the command's progress)."""
    start = time.perf_counter()
    index = channel_index(hand)
    theta, u, clipped = measured(recording, hand)
    u0 = np.asarray(hand.u0, dtype=float)
    channels: dict[str, ChannelFit] = {}
    driven = set(getattr(hand, "actuated", ()) or index)    # a passive joint follows its rule: not fitted
    for channel in recording.channels:
        if channel not in driven:
            continue
        i = index[channel]
        channels[channel] = fit_channel(recording.t, u[:, i], theta[:, i],
                                        channel_theta_of_u(hand.kinematics, i, u0), tolerance_deg)
        if on_channel is not None:
            on_channel(channel)
    t = recording.t
    return RecordingFit(recording.source, float(t[0]), float(t[-1] - t[0]), int(t.shape[0]), tolerance_deg,
                        channels, {c: u[:, index[c]] for c in channels}, recording.missing,
                        clipped, time.perf_counter() - start, tuple(getattr(hand, "actuated", ())))


def channel_index(hand: HandModel) -> dict[str, int]:
    """Channel → column of the hand's θ/u arrays (the default hand's 15 when it names none)."""
    from controller.names import CHANNEL_INDEX

    channels = tuple(getattr(hand, "channels", ()) or ())
    return {c: i for i, c in enumerate(channels)} if channels else dict(CHANNEL_INDEX)
