"""Curve segments of a multi-curve spectrum (paper eq. (5)–(7)): exact closed forms, scalar and vectorized.

A segment gives the normalized contraction ``u`` of one tendon channel over its own local time
``t ∈ [0, duration]`` (time since the segment started). Every segment has a scalar path ``at(t)``
(plain ``math``, for the realtime tick) and a vectorized path ``many(ts)`` (numpy, for rendering).
Both evaluate the same formula in the same order, so they agree to the last few ulps.

Two ways to write a segment, mapped onto the classes below by ``controller.motion.families`` (which
family builds which class, with which parameters and defaults):

* by its end points ``from``/``to`` over ``duration`` (an :class:`EndpointSegment`): the value is
  ``(1 − w(s))·from + w(s)·to`` with ``s = t/duration`` and a shape function ``w`` with ``w(0) = 0`` and
  ``w(1) = 1`` exactly, so a segment starts and ends exactly on the written values;
* in the paper's own parameters (:class:`PaperLinear`, :class:`PaperExp`, :class:`PaperLog`,
  :class:`PaperPower`, :class:`Periodic`).

A value outside [0, 1] is clamped by ``at``/``many``; the loader warns about every segment whose
formula leaves the range (``raw_range``), so clamping is never silent.
"""
from __future__ import annotations

import itertools
import math
from bisect import bisect_right
from collections.abc import Callable, Sequence

import numpy as np

TWO_PI = 2.0 * math.pi
LN10 = math.log(10.0)


# --------------------------------------------------------------------------------------------------
# The formulas of the end-point shapes w(s; q), vectorized, and what the fitter needs of them: the
# partial derivatives (∂w/∂s, ∂w/∂q) and, where w(1) depends on q, the end weight. ``q`` is a
# family's natural shape parameter: k = duration/τ (exp), k = duration/β (log), the exponent p
# (power), the cycles n (cosine, sine). ``controller.motion.families`` says which family uses which.

def w_hold(s: np.ndarray, q: float) -> np.ndarray:
    return np.zeros_like(s)


def w_linear(s: np.ndarray, q: float) -> np.ndarray:
    return s


def w_exp(s: np.ndarray, k: float, den: float | None = None) -> np.ndarray:
    # e^{k(s−1)}·expm1(−ks)/expm1(−k): exact at both ends, cannot overflow. ``den``: expm1(−k) as
    # numpy computes it, if the caller keeps it.
    return np.exp(k * (s - 1.0)) * (np.expm1(-k * s) / (float(np.expm1(-k)) if den is None else den))


def w_log(s: np.ndarray, k: float, den: float | None = None) -> np.ndarray:
    return np.log1p(k * s) / (float(np.log1p(k)) if den is None else den)


def w_power(s: np.ndarray, p: float) -> np.ndarray:
    return np.power(s, p)


def w_cosine(s: np.ndarray, n: float) -> np.ndarray:
    return 0.5 - 0.5 * np.cos(TWO_PI * n * s)


def w_sine(s: np.ndarray, n: float) -> np.ndarray:
    return np.sin(TWO_PI * n * s)


def dw_hold(s: np.ndarray, q: float) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros_like(s), np.zeros_like(s)


def dw_linear(s: np.ndarray, q: float) -> tuple[np.ndarray, np.ndarray]:
    return np.ones_like(s), np.zeros_like(s)


def dw_exp(s: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    # w = (e^{ks} − 1)/(e^k − 1); both derivatives written with e^{k(s−1)} so they cannot overflow.
    tail = np.exp(k * (s - 1.0))
    den = -math.expm1(-k)                    # 1 − e^{−k}
    return k * tail / den, (s * tail - w_exp(s, k)) / den


def dw_log(s: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    big_l = math.log1p(k)
    return k / ((1.0 + k * s) * big_l), s / ((1.0 + k * s) * big_l) - w_log(s, k) / ((1.0 + k) * big_l)


def dw_power(s: np.ndarray, p: float) -> tuple[np.ndarray, np.ndarray]:
    safe = np.maximum(s, 1e-12)
    return p * np.power(safe, p - 1.0), np.where(s > 0.0, np.power(safe, p) * np.log(safe), 0.0)


def dw_cosine(s: np.ndarray, n: float) -> tuple[np.ndarray, np.ndarray]:
    sine = np.sin(2.0 * math.pi * n * s)
    return math.pi * n * sine, math.pi * s * sine


def end_cosine(n: float) -> float:
    """w(1) of the cosine shape: where n cycles end, (1 − cos 2πn)/2."""
    return 0.5 - 0.5 * math.cos(2.0 * math.pi * n)


def d_end_cosine(n: float) -> float:
    """∂w(1)/∂n of the cosine shape."""
    return math.pi * math.sin(2.0 * math.pi * n)


# --------------------------------------------------------------------------------------------------
# The same families as a transition's rest-to-rest time scaling: s ∈ [0, 1] (the caller clips it),
# w(0) = 0, w(1) = 1, with k the exp and log curvature; scalar (math) and vectorized (numpy), and the
# peak rate max dw/ds over [0, 1] (a move's peak speed relative to its average speed).

def ease_linear(s: float, k: float) -> float:
    return s


def ease_linear_many(s: np.ndarray, k: float) -> np.ndarray:
    return s


def ease_cosine(s: float, k: float) -> float:
    return 0.5 - 0.5 * math.cos(math.pi * s)


def ease_cosine_many(s: np.ndarray, k: float) -> np.ndarray:
    return 0.5 - 0.5 * np.cos(math.pi * s)


def ease_exp(s: float, k: float) -> float:
    return math.expm1(k * s) / math.expm1(k)


def ease_exp_many(s: np.ndarray, k: float) -> np.ndarray:
    return np.expm1(k * s) / math.expm1(k)


def ease_log(s: float, k: float) -> float:
    return math.log1p(k * s) / math.log1p(k)


def ease_log_many(s: np.ndarray, k: float) -> np.ndarray:
    return np.log1p(k * s) / math.log1p(k)


def peak_linear(k: float) -> float:
    return 1.0


def peak_cosine(k: float) -> float:
    return math.pi / 2.0


def peak_exp(k: float) -> float:
    return k * math.exp(k) / math.expm1(k)


def peak_log(k: float) -> float:
    return k / math.log1p(k)


class Segment:
    """One piece of a channel's curve over local time ``[0, duration]``."""

    __slots__ = ("duration",)
    shape: str = "segment"

    def __init__(self, duration: float) -> None:
        self.duration = float(duration)

    # The formula, unclamped, for t in [0, duration] (every caller holds t there). Subclasses
    # implement both paths.
    def raw(self, t: float) -> float:
        raise NotImplementedError

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def scalar(self) -> Callable[[float], float]:
        """``raw`` as a plain function of t, the segment's numbers bound in it (the tick calls it once
        per channel: no attribute look-ups on the way). The same expression as ``raw``."""
        return self.raw

    def critical_times(self) -> list[float]:
        """Local times at which the formula's extremes over the segment can lie (ends included)."""
        return [0.0, self.duration]

    def at(self, t: float) -> float:
        """The contraction at local time ``t`` (held at the ends outside the segment), clamped to [0, 1]."""
        if t < 0.0:
            t = 0.0
        elif t > self.duration:
            t = self.duration
        v = self.raw(t)
        return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)

    def many(self, t: np.ndarray) -> np.ndarray:
        """Vectorized :meth:`at`: t held in [0, duration], the value in [0, 1].

        Each clamp is ``clip(x + 0.0, 0, hi)``: the same values as ``minimum(maximum(x, 0), hi)``
        (adding +0.0 turns -0.0 into +0.0, as ``maximum(-0.0, 0.0)`` does, and changes nothing else),
        in one fast kernel instead of two slower ones."""
        x = t + 0.0
        np.clip(x, 0.0, self.duration, out=x)
        v = self.raw_many(x)                     # a fresh array (every raw_many computes a new one)
        v += 0.0
        np.clip(v, 0.0, 1.0, out=v)
        return v

    def raw_local(self, x: np.ndarray, out: np.ndarray) -> None:
        """The formula, not yet clamped to [0, 1], into ``out`` for sorted local times ``x`` ≥ +0 that
        this call may overwrite (a sorted track's slice: ``t − start`` of a time at or after the start
        is never negative nor -0.0, so ``many``'s lower clamp of t has nothing to do); ``Track.many``
        clamps its whole row after its segments, the same values as ``many``."""
        if x[-1] > self.duration:                # sorted: only a slice that runs past the end is held
            np.minimum(x, self.duration, out=x)
        self._raw_into(x, out)

    def _raw_in_range(self, t: np.ndarray) -> np.ndarray:
        """``raw_many`` for t already in [+0, duration], as a fresh array."""
        return self.raw_many(t)

    def _raw_into(self, t: np.ndarray, out: np.ndarray) -> None:
        """``_raw_in_range`` into ``out`` (t sorted, in [+0, duration], ours to overwrite)."""
        out[...] = self._raw_in_range(t)

    @property
    def shape_name(self) -> str:
        return self.shape

    @property
    def start_value(self) -> float:
        return self.at(0.0)

    @property
    def end_value(self) -> float:
        return self.at(self.duration)

    def raw_range(self) -> tuple[float, float, float, float]:
        """``(lo, t_lo, hi, t_hi)``: the formula's extreme values over the segment and where they occur."""
        times = self.critical_times()
        values = [self.raw(t) for t in times]
        i_lo = min(range(len(values)), key=values.__getitem__)
        i_hi = max(range(len(values)), key=values.__getitem__)
        return values[i_lo], times[i_lo], values[i_hi], times[i_hi]


class Hold(Segment):
    """A constant value."""

    __slots__ = ("value",)
    shape = "hold"

    def __init__(self, value: float, duration: float) -> None:
        super().__init__(duration)
        self.value = float(value)

    def raw(self, t: float) -> float:
        return self.value

    def scalar(self) -> Callable[[float], float]:
        value = self.value
        return lambda t: value

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        return np.full(t.shape, self.value)

    def _raw_into(self, t: np.ndarray, out: np.ndarray) -> None:
        out[...] = self.value


# --------------------------------------------------------------------------------------------------
# End-point forms: (1 - w(s)) * a + w(s) * b, s = t / duration.

class EndpointSegment(Segment):
    """From ``a`` to ``b`` over ``duration`` through a normalized shape function ``w(s)``."""

    __slots__ = ("a", "b")

    def __init__(self, a: float, b: float, duration: float) -> None:
        super().__init__(duration)
        self.a = float(a)
        self.b = float(b)

    # The scalar ``raw`` of each shape writes w(s), s = t / duration, into (1 − w)·a + w·b itself:
    # one call per tick, not two (t ∈ [0, duration] keeps s in [0, 1]).
    def w_many(self, s: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        s = t / self.duration
        s += 0.0                                 # minimum(maximum(s, 0), 1), as one clip (see Segment.many)
        np.clip(s, 0.0, 1.0, out=s)
        return self._from_s(s, t)

    def _raw_in_range(self, t: np.ndarray) -> np.ndarray:
        # t in [+0, duration]: s = t / duration is in [+0, 1] already (a correctly rounded quotient)
        return self._from_s(t / self.duration, t)

    def _raw_into(self, t: np.ndarray, out: np.ndarray) -> None:
        # The sorted-slice path (Track.many calls it once per segment, ~10^3 values): w_many's steps
        # in place with the ufuncs' positional ``out`` (cheaper per call than the keyword), then the mix.
        np.divide(t, self.duration, t)
        self._w_in_place(t)
        one_minus = np.subtract(1.0, t)
        np.multiply(one_minus, self.a, one_minus)
        np.multiply(t, self.b, t)
        np.add(one_minus, t, out)

    def _w_in_place(self, s: np.ndarray) -> None:
        """``s`` := ``w_many(s)``, the same steps on the same numbers."""
        s[...] = self.w_many(s)

    def _from_s(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        return self._mix(self.w_many(s))         # s itself or a fresh array: both ours to overwrite

    def _mix(self, w: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(1 − w)·a + w·b, in this order, into ``out`` if given (``w`` is overwritten)."""
        one_minus = 1.0 - w
        one_minus *= self.a
        w *= self.b
        return np.add(one_minus, w, out=out)


class LinearTo(EndpointSegment):
    """Straight line (eq. 5 by its end points): ``w = s``."""

    __slots__ = ()
    shape = "linear"

    def raw(self, t: float) -> float:
        s = t / self.duration
        return (1.0 - s) * self.a + s * self.b

    def scalar(self) -> Callable[[float], float]:
        d, a, b = self.duration, self.a, self.b

        def raw(t: float) -> float:
            s = t / d
            return (1.0 - s) * a + s * b
        return raw

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return w_linear(s, 0.0)

    def _w_in_place(self, s: np.ndarray) -> None:
        pass                                     # w = s


class ExpTo(EndpointSegment):
    """Slow then fast (eq. 6 by its end points): ``w = (e^{ks} − 1)/(e^k − 1)``, ``k = duration/τ``.

    Written as ``e^{k(s−1)}·expm1(−ks)/expm1(−k)``, which is exact at both ends and cannot overflow.
    """

    __slots__ = ("_den_np", "den", "k")
    shape = "exp"

    def __init__(self, a: float, b: float, duration: float, tau: float) -> None:
        super().__init__(a, b, duration)
        self.k = self.duration / float(tau)
        self.den = math.expm1(-self.k)
        self._den_np = float(np.expm1(-self.k))   # the vectorized path's (numpy's expm1, not libm's)

    def raw(self, t: float) -> float:
        k = self.k
        s = t / self.duration
        w = math.exp(k * (s - 1.0)) * (math.expm1(-k * s) / self.den)
        return (1.0 - w) * self.a + w * self.b

    def scalar(self) -> Callable[[float], float]:
        k, d, den, a, b, exp, expm1 = self.k, self.duration, self.den, self.a, self.b, math.exp, math.expm1

        def raw(t: float) -> float:
            s = t / d
            w = exp(k * (s - 1.0)) * (expm1(-k * s) / den)
            return (1.0 - w) * a + w * b
        return raw

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return w_exp(s, self.k, self._den_np)

    def _w_in_place(self, s: np.ndarray) -> None:
        k = self.k                               # w_exp: e^{k(s−1)}·(expm1(−ks)/den)
        tail = np.subtract(s, 1.0)
        np.multiply(tail, k, tail)
        np.exp(tail, tail)
        np.multiply(s, -k, s)
        np.expm1(s, s)
        np.divide(s, self._den_np, s)
        np.multiply(tail, s, s)


class LogTo(EndpointSegment):
    """Fast then slow (eq. 7 by its end points): ``w = ln(1 + ks)/ln(1 + k)``, ``k = duration/β``."""

    __slots__ = ("_den_np", "den", "k")
    shape = "log"

    def __init__(self, a: float, b: float, duration: float, beta: float) -> None:
        super().__init__(a, b, duration)
        self.k = self.duration / float(beta)
        self.den = math.log1p(self.k)
        self._den_np = float(np.log1p(self.k))    # the vectorized path's (numpy's log1p, not libm's)

    def raw(self, t: float) -> float:
        w = math.log1p(self.k * (t / self.duration)) / self.den
        return (1.0 - w) * self.a + w * self.b

    def scalar(self) -> Callable[[float], float]:
        k, d, den, a, b, log1p = self.k, self.duration, self.den, self.a, self.b, math.log1p

        def raw(t: float) -> float:
            w = log1p(k * (t / d)) / den
            return (1.0 - w) * a + w * b
        return raw

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return w_log(s, self.k, self._den_np)

    def _w_in_place(self, s: np.ndarray) -> None:
        np.multiply(s, self.k, s)                # w_log: log1p(k·s)/den
        np.log1p(s, s)
        np.divide(s, self._den_np, s)


class PowerTo(EndpointSegment):
    """Power law by its end points: ``w = s^p`` (p < 1 fast then slow, p > 1 slow then fast)."""

    __slots__ = ("p",)
    shape = "power"

    def __init__(self, a: float, b: float, duration: float, exponent: float) -> None:
        super().__init__(a, b, duration)
        self.p = float(exponent)

    def raw(self, t: float) -> float:
        w = (t / self.duration) ** self.p
        return (1.0 - w) * self.a + w * self.b

    def scalar(self) -> Callable[[float], float]:
        d, p, a, b = self.duration, self.p, self.a, self.b

        def raw(t: float) -> float:
            w = (t / d) ** p
            return (1.0 - w) * a + w * b
        return raw

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return w_power(s, self.p)

    def _w_in_place(self, s: np.ndarray) -> None:
        np.power(s, self.p, s)


class _ExactEnd(EndpointSegment):
    """An end-point shape whose trigonometry misses its end value by an ulp: ``exact_end`` (or None)
    is the value at and after ``duration``, set by the subclass."""

    __slots__ = ("exact_end",)

    exact_end: float | None

    def _from_s(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        out = super()._from_s(s, t)
        if self.exact_end is not None:
            out[t >= self.duration] = self.exact_end
        return out

    def _raw_into(self, t: np.ndarray, out: np.ndarray) -> None:
        end = None
        if self.exact_end is not None and t[-1] >= self.duration:
            end = int(np.searchsorted(t, self.duration, side="left"))
        super()._raw_into(t, out)
        if end is not None:
            out[end:] = self.exact_end           # t sorted: the times at the end are a tail


class CosineTo(_ExactEnd):
    """Cosine by its end points: ``w = (1 − cos 2πns)/2`` with ``n`` cycles.

    ``n = 0.5`` (default) is a smooth ease-in/ease-out from ``a`` to ``b``; ``n = 1`` goes to ``b`` and
    back to ``a``; whole numbers of cycles give a back-and-forth motion that ends where it started.
    """

    __slots__ = ("cycles", "omega")
    shape = "cosine"

    def __init__(self, a: float, b: float, duration: float, cycles: float) -> None:
        super().__init__(a, b, duration)
        self.cycles = float(cycles)
        self.omega = TWO_PI * self.cycles
        # Exact ends: cos(2πn) is not exactly ±1 in floating point for every n.
        half_cycles = self.cycles * 2.0
        self.exact_end = (self.b if round(half_cycles) % 2 else self.a) if half_cycles == round(half_cycles) else None

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return w_cosine(s, self.cycles)

    def _w_in_place(self, s: np.ndarray) -> None:
        np.multiply(s, TWO_PI * self.cycles, s)  # w_cosine: 0.5 − 0.5·cos(2πn·s)
        np.cos(s, s)
        np.multiply(s, 0.5, s)
        np.subtract(0.5, s, s)

    def critical_times(self) -> list[float]:
        # Extremes of cos(2πn s) at s = j/(2n); w stays within [0, 1], so the value within [a, b].
        out = [0.0, self.duration]
        j = 1
        while j / (2.0 * self.cycles) < 1.0:
            out.append(j / (2.0 * self.cycles) * self.duration)
            j += 1
        return out

    def raw(self, t: float) -> float:
        if t >= self.duration and self.exact_end is not None:
            return self.exact_end
        w = 0.5 - 0.5 * math.cos(self.omega * (t / self.duration))
        return (1.0 - w) * self.a + w * self.b

    def scalar(self) -> Callable[[float], float]:
        d, omega, a, b, end, cos = self.duration, self.omega, self.a, self.b, self.exact_end, math.cos

        def raw(t: float) -> float:
            if t >= d and end is not None:
                return end
            w = 0.5 - 0.5 * cos(omega * (t / d))
            return (1.0 - w) * a + w * b
        return raw


class SineTo(_ExactEnd):
    """Sine by its end points: ``w = sin 2πns`` with ``n`` cycles.

    ``n = 0.25`` (default) is a quarter sine, fast then slow from ``a`` to ``b``; ``n = 0.5`` goes to ``b``
    and back to ``a``. Past a quarter cycle the value swings beyond ``a`` on the other side (clamped to
    [0, 1] with a load-time warning if it leaves the range).
    """

    __slots__ = ("cycles", "omega")
    shape = "sine"

    def __init__(self, a: float, b: float, duration: float, cycles: float) -> None:
        super().__init__(a, b, duration)
        self.cycles = float(cycles)
        self.omega = TWO_PI * self.cycles
        # Exact ends at whole quarter cycles (sin is not exactly 0 or ±1 there in floating point).
        quarters = self.cycles * 4.0
        w_end = (0.0, 1.0, 0.0, -1.0)[round(quarters) % 4]
        self.exact_end = (1.0 - w_end) * self.a + w_end * self.b if quarters == round(quarters) else None

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return w_sine(s, self.cycles)

    def _w_in_place(self, s: np.ndarray) -> None:
        np.multiply(s, TWO_PI * self.cycles, s)  # w_sine: sin(2πn·s)
        np.sin(s, s)

    def critical_times(self) -> list[float]:
        # Extremes of sin(2πn s) at s = (1/4 + j/2)/n.
        out = [0.0, self.duration]
        j = 0
        while True:
            s = (0.25 + 0.5 * j) / self.cycles
            if s >= 1.0:
                break
            out.append(s * self.duration)
            j += 1
        return out

    def raw(self, t: float) -> float:
        if t >= self.duration and self.exact_end is not None:
            return self.exact_end
        w = math.sin(self.omega * (t / self.duration))
        return (1.0 - w) * self.a + w * self.b

    def scalar(self) -> Callable[[float], float]:
        d, omega, a, b, end, sin = self.duration, self.omega, self.a, self.b, self.exact_end, math.sin

        def raw(t: float) -> float:
            if t >= d and end is not None:
                return end
            w = sin(omega * (t / d))
            return (1.0 - w) * a + w * b
        return raw


# --------------------------------------------------------------------------------------------------
# The paper's own parameters. ``t`` is always the time since the segment started.

class PaperLinear(Segment):
    """Eq. (5): ``u = u0 + α t``."""

    __slots__ = ("alpha", "u0")
    shape = "linear"

    def __init__(self, u0: float, alpha: float, duration: float) -> None:
        super().__init__(duration)
        self.u0 = float(u0)
        self.alpha = float(alpha)

    def raw(self, t: float) -> float:
        return self.u0 + self.alpha * t

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        return self.u0 + self.alpha * t


class PaperExp(Segment):
    """Eq. (6), shifted so that ``u0`` is the start value: ``u = u0 + (e^{t/τ} − 1)``.

    The paper writes ``ΔL(t) = ΔL0 + e^{t/τ}`` and calls ΔL0 the contraction at the start, which the
    literal formula contradicts (it starts at ΔL0 + 1). Subtracting the constant 1 keeps the paper's
    curve (same shape, same τ) and makes ``u0`` the start value, as its text says.
    """

    __slots__ = ("inv_tau", "u0")
    shape = "exp"

    def __init__(self, u0: float, tau: float, duration: float) -> None:
        super().__init__(duration)
        self.u0 = float(u0)
        self.inv_tau = 1.0 / float(tau)

    def raw(self, t: float) -> float:
        return self.u0 + math.expm1(t * self.inv_tau)

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        return self.u0 + np.expm1(t * self.inv_tau)


class PaperLog(Segment):
    """Eq. (7): ``u = α·lg(t + β)`` (base-10 logarithm); needs ``t + β > 0`` over the segment."""

    __slots__ = ("alpha", "beta", "scale")
    shape = "log"

    def __init__(self, alpha: float, beta: float, duration: float) -> None:
        super().__init__(duration)
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.scale = self.alpha / LN10

    def raw(self, t: float) -> float:
        return self.scale * math.log(t + self.beta)

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        return self.scale * np.log(t + self.beta)


class PaperPower(Segment):
    """Power law in paper-style parameters: ``u = u0 + α t^p``."""

    __slots__ = ("alpha", "p", "u0")
    shape = "power"

    def __init__(self, u0: float, alpha: float, exponent: float, duration: float) -> None:
        super().__init__(duration)
        self.u0 = float(u0)
        self.alpha = float(alpha)
        self.p = float(exponent)

    def raw(self, t: float) -> float:
        return self.u0 + self.alpha * (t if t > 0.0 else 0.0) ** self.p

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        return self.u0 + self.alpha * np.power(np.maximum(t, 0.0), self.p)


class Periodic(Segment):
    """Sine or cosine by period: ``u = center + amplitude·f(2π t/period + phase)``, f = sin or cos."""

    __slots__ = ("amplitude", "center", "omega", "period", "phase", "use_cos")
    shape = "sine"

    def __init__(self, cosine: bool, center: float, amplitude: float, period: float, phase_rad: float,
                 duration: float) -> None:
        super().__init__(duration)
        self.use_cos = bool(cosine)
        self.center = float(center)
        self.amplitude = float(amplitude)
        self.period = float(period)
        self.phase = float(phase_rad)
        self.omega = TWO_PI / self.period

    @property
    def shape_name(self) -> str:
        return "cosine" if self.use_cos else "sine"

    def raw(self, t: float) -> float:
        x = self.omega * t + self.phase
        return self.center + self.amplitude * (math.cos(x) if self.use_cos else math.sin(x))

    def scalar(self) -> Callable[[float], float]:
        omega, phase, center, amplitude = self.omega, self.phase, self.center, self.amplitude
        f = math.cos if self.use_cos else math.sin

        def raw(t: float) -> float:
            return center + amplitude * f(omega * t + phase)
        return raw

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        x = self.omega * t + self.phase
        return self.center + self.amplitude * (np.cos(x) if self.use_cos else np.sin(x))

    def _raw_into(self, t: np.ndarray, out: np.ndarray) -> None:
        np.multiply(t, self.omega, t)            # raw_many's steps, in place
        np.add(t, self.phase, t)
        (np.cos if self.use_cos else np.sin)(t, t)
        np.multiply(t, self.amplitude, t)
        np.add(t, self.center, out)

    def critical_times(self) -> list[float]:
        # Extremes where x = omega*t + phase hits a multiple of π (cos) or π/2 + jπ (sin).
        offset = 0.0 if self.use_cos else 0.5 * math.pi
        out = [0.0, self.duration]
        j = math.ceil((self.phase - offset) / math.pi)
        while True:
            t = (offset + j * math.pi - self.phase) / self.omega
            if t >= self.duration:
                break
            if t > 0.0:
                out.append(t)
            j += 1
        return out


# --------------------------------------------------------------------------------------------------
# Keyframes: monotone piecewise-cubic Hermite interpolation (Fritsch–Carlson), no overshoot.

def pchip_slopes(xs: Sequence[float], ys: Sequence[float]) -> list[float]:
    """Knot slopes that keep a cubic Hermite interpolant monotone on every interval (no overshoot).

    Interior knots: zero where the data turns (or is flat on either side), else the weighted harmonic
    mean of the neighbouring secants (Fritsch–Butland), which never exceeds three times either secant,
    inside the Fritsch–Carlson monotonicity region. End knots: the three-point one-sided estimate,
    limited the same way.
    """
    n = len(xs)
    h = [xs[i + 1] - xs[i] for i in range(n - 1)]
    d = [(ys[i + 1] - ys[i]) / h[i] for i in range(n - 1)]
    if n == 2:
        return [d[0], d[0]]
    m = [0.0] * n
    for i in range(1, n - 1):
        if d[i - 1] * d[i] > 0.0:
            w1 = 2.0 * h[i] + h[i - 1]
            w2 = h[i] + 2.0 * h[i - 1]
            m[i] = (w1 + w2) / (w1 / d[i - 1] + w2 / d[i])

    def end_slope(h0: float, h1: float, d0: float, d1: float) -> float:
        s = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
        if s * d0 <= 0.0:
            return 0.0
        if d0 * d1 <= 0.0 and abs(s) > 3.0 * abs(d0):
            return 3.0 * d0
        return s

    m[0] = end_slope(h[0], h[1], d[0], d[1])
    m[-1] = end_slope(h[-1], h[-2], d[-1], d[-2])
    return m


class Keyframes(Segment):
    """Smooth curve through ``(t_i, u_i)`` knots; between two knots it stays between their values."""

    __slots__ = ("_hs", "_ms", "_piece_rows", "_pieces", "_xs", "_ys", "ms", "xs", "ys")
    shape = "keyframes"

    def __init__(self, xs: Sequence[float], ys: Sequence[float]) -> None:
        if len(xs) < 2 or len(xs) != len(ys):
            raise ValueError("keyframes need at least two (t, u) points")
        if xs[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(xs)):
            raise ValueError("keyframe times must start at 0 and increase strictly")
        super().__init__(xs[-1])
        self.xs = [float(x) for x in xs]
        self.ys = [float(y) for y in ys]
        self.ms = pchip_slopes(self.xs, self.ys)
        self._xs = np.array(self.xs)
        self._ys = np.array(self.ys)
        self._ms = np.array(self.ms)
        self._hs = np.diff(self._xs)
        # per interval (x0, h, y0, y1, m0, m1), what the scalar path's _hermite takes
        xs_, ys_, ms_ = self.xs, self.ys, self.ms
        self._pieces = [(xs_[i], xs_[i + 1] - xs_[i], ys_[i], ys_[i + 1], ms_[i], ms_[i + 1])
                        for i in range(len(xs_) - 1)]
        # the same numbers as rows (x0, h, y0, y1, h·m0, h·m1) by interval, for the sorted path
        self._piece_rows = np.array([[x0, h, y0, y1, h * m0, h * m1] for x0, h, y0, y1, m0, m1 in self._pieces]).T

    def raw(self, t: float) -> float:
        if t <= 0.0:
            return self.ys[0]
        if t >= self.duration:
            return self.ys[-1]
        x0, h, y0, y1, m0, m1 = self._pieces[bisect_right(self.xs, t) - 1]
        return _hermite((t - x0) / h, h, y0, y1, m0, m1)

    def raw_many(self, t: np.ndarray) -> np.ndarray:
        xs = self._xs
        i = np.minimum(np.maximum(np.searchsorted(xs, t, side="right") - 1, 0), len(xs) - 2)
        h = self._hs[i]
        s = np.minimum(np.maximum((t - xs[i]) / h, 0.0), 1.0)
        out = _hermite(s, h, self._ys[i], self._ys[i + 1], self._ms[i], self._ms[i + 1])
        out = np.where(t >= xs[-1], self.ys[-1], out)
        return np.where(t <= 0.0, self.ys[0], out)

    def _raw_into(self, t: np.ndarray, out: np.ndarray) -> None:
        # t sorted: the times of each interval are a slice, evaluated with that interval's numbers
        # (raw_many's formula, without its gathers and selects)
        # x0 ≤ t ≤ the interval's end there, so s = (t − x0)/h is in [+0, 1] as rounded (rounding is
        # monotone and h is the end minus x0 as rounded): raw_many's clamp of s has nothing to do
        if len(self._pieces) == 1:
            x0, h, y0, y1, m0, m1 = self._pieces[0]
            s = np.subtract(t, x0)
            np.divide(s, h, s)
            _hermite_into(s, h, y0, y1, m0, m1, out)
        else:
            # every interval at once, each sample with its interval's numbers (one repeat of the rows)
            cuts = [0, *np.searchsorted(t, self._xs[1:-1], side="left").tolist(), t.shape[0]]
            counts = [b - a for a, b in itertools.pairwise(cuts)]
            x0, h, y0, y1, hm0, hm1 = np.repeat(self._piece_rows, counts, axis=1)
            s = np.subtract(t, x0)
            np.divide(s, h, s)
            _hermite_terms(s, y0, y1, hm0, hm1, out)
        out[int(np.searchsorted(t, self.xs[-1], side="left")):] = self.ys[-1]
        out[:int(np.searchsorted(t, 0.0, side="right"))] = self.ys[0]

    def raw_range(self) -> tuple[float, float, float, float]:
        # No overshoot: the curve's extremes are its knots.
        i_lo = min(range(len(self.ys)), key=self.ys.__getitem__)
        i_hi = max(range(len(self.ys)), key=self.ys.__getitem__)
        return self.ys[i_lo], self.xs[i_lo], self.ys[i_hi], self.xs[i_hi]


def _hermite(s, h, y0, y1, m0, m1):
    """Cubic Hermite basis on one interval; works on floats and numpy arrays alike."""
    s2 = s * s
    r = 1.0 - s
    r2 = r * r
    return y0 * ((1.0 + 2.0 * s) * r2) + (h * m0) * (s * r2) + y1 * (s2 * (3.0 - 2.0 * s)) - (h * m1) * (s2 * r)


def _hermite_into(s: np.ndarray, h: float, y0: float, y1: float, m0: float, m1: float, out: np.ndarray) -> None:
    """``_hermite`` of an array ``s`` (overwritten) into ``out``: the same products and sums in the same
    order (2·s computed once, the temporaries reused, the ufuncs' positional ``out``)."""
    _hermite_terms(s, y0, y1, h * m0, h * m1, out)


def _hermite_terms(s: np.ndarray, y0: float | np.ndarray, y1: float | np.ndarray, hm0: float | np.ndarray,
                   hm1: float | np.ndarray, out: np.ndarray) -> None:
    """``_hermite_into`` with h·m0 and h·m1 given: numbers, or arrays of ``s``'s shape (a number per value)."""
    s2 = np.multiply(s, s)
    r = np.subtract(1.0, s)
    r2 = np.multiply(r, r)
    two_s = np.multiply(s, 2.0)
    first = np.add(two_s, 1.0)                   # y0·((1 + 2s)·r²)
    np.multiply(first, r2, first)
    np.multiply(first, y0, first)
    np.multiply(s, r2, r2)                       # (h·m0)·(s·r²)
    np.multiply(r2, hm0, r2)
    np.add(first, r2, first)
    np.subtract(3.0, two_s, two_s)               # y1·(s²·(3 − 2s))
    np.multiply(two_s, s2, two_s)
    np.multiply(two_s, y1, two_s)
    np.add(first, two_s, first)
    np.multiply(r, s2, r)                        # (h·m1)·(s²·r)
    np.multiply(r, hm1, r)
    np.subtract(first, r, out)


# --------------------------------------------------------------------------------------------------

class Track:
    """One channel's segments laid end to end, from local time 0 to ``end``; holds its end value after."""

    __slots__ = ("_spans", "_starts", "end", "end_value", "segments", "span", "start_value", "starts")
    span: tuple[float, float, Callable[[float], float], float, Callable[[float], float]]

    def __init__(self, segments: Sequence[Segment]) -> None:
        if not segments:
            raise ValueError("a track needs at least one segment")
        self.segments = list(segments)
        starts = [0.0]
        for seg in self.segments[:-1]:
            starts.append(starts[-1] + seg.duration)
        self.starts = starts
        self._starts = np.array(starts)
        self.end = starts[-1] + self.segments[-1].duration
        self.start_value = self.segments[0].start_value
        self.end_value = self.segments[-1].end_value
        # (start, next start, segment.at) per segment: the realtime tick's time moves forward, so the
        # segment of the last call is tried first and the bisection only runs when t leaves it
        bounds = [*starts[1:], self.end]
        self._spans = [(a, b, seg.scalar(), seg.duration, seg.at)
                       for a, b, seg in zip(starts, bounds, self.segments, strict=True)]
        self.span = self._spans[0]       # (start, next start, raw, duration, at) of the last call's segment

    def at(self, t: float) -> float:
        lo, hi, raw, duration, _ = self.span
        if lo < t < hi:
            # Segment.at inlined (the tick path: one call, not three): local time held at the
            # segment's end, the formula, the value clipped to [0, 1]
            x = t - lo
            v = raw(x if x < duration else duration)
            return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
        if t == lo and 0.0 < lo < hi:    # the same segment bisect_right would pick
            return self.span[4](0.0)
        if t >= self.end:
            return self.end_value
        if t <= 0.0:
            return self.start_value
        i = bisect_right(self.starts, t) - 1
        self.span = span = self._spans[i]
        return span[4](t - span[0])

    def many(self, t: np.ndarray, ascending: bool = False, out: np.ndarray | None = None) -> np.ndarray:
        """Vectorized :meth:`at` over a 1-D array; ``ascending=True`` promises ``t`` is sorted (faster).

        ``out``: a 1-D array of ``t``'s shape to write into (a row of the caller's array).
        """
        if out is None:
            out = np.empty(t.shape)
        if len(self.segments) == 1:
            out[...] = self.segments[0].many(t)
        elif ascending:
            # Segment i covers [start_i, start_i+1): on sorted times that is one slice per segment,
            # and so are the times past the end and up to 0 (the ends' values, as below).
            # Each segment writes its formula; one clamp to [0, 1] of the row then does what each
            # segment's ``many`` would (the same maximum and minimum, element by element).
            edges = [*np.searchsorted(t, self._starts, side="left").tolist(), t.shape[0]]
            for i, seg in enumerate(self.segments):
                a, b = edges[i], edges[i + 1]
                if b > a:
                    seg.raw_local(t[a:b] - self.starts[i], out[a:b])
            first = int(np.searchsorted(t, 0.0, side="right"))
            after = int(np.searchsorted(t, self.end, side="left"))
            written = out[first:after]
            written += 0.0                         # minimum(maximum(v, 0), 1) as one clip (Segment.many)
            np.clip(written, 0.0, 1.0, out=written)
            out[after:] = self.end_value
            out[:first] = self.start_value
            return out
        else:
            idx = np.searchsorted(self._starts, t, side="right") - 1
            for i, seg in enumerate(self.segments):
                mask = idx == i
                if mask.any():
                    out[mask] = seg.many(t[mask] - self.starts[i])
        out[t >= self.end] = self.end_value
        out[t <= 0.0] = self.start_value
        return out
