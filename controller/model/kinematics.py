"""Normalized tendon contraction u ↔ joint angle θ, exactly as docs/design.md §2 (the paper's eq. (3), (4)).

Each joint's tendon segment spans the joint between two attachment points at distances ``a``
(proximal) and ``b`` (distal); its chord length at flexion θ is ℓ(θ) = sqrt(a² + b² + 2ab cos θ).

* flexion branch, u ∈ [u0, 1]: the chord shortens linearly in u from ℓ(0) = a + b to ℓ(θ_max);
  θ follows from the law of cosines;
* extension branch, u ∈ [0, u0]: θ = θ_min (u0 − u) / u0 (the chord model is symmetric in θ and
  cannot describe hyperextension).

The law of cosines is evaluated in its half-angle form, which is the same equation but well
conditioned near θ = 0 (``acos`` of a number near 1 loses half the digits, so the plain form would
put the open hand at 1e-6° instead of 0): with d = ℓ(0) − ℓ the chord shortening,

    sin²(θ/2) = (1 − cos θ)/2 = d (2ℓ(0) − d) / (4ab),      θ = 2 asin(sqrt(...)),

and the inverse d = 4ab sin²(θ/2) / (ℓ(0) + ℓ(θ)), with sin²(θ/2) = tan²(θ/2) / (1 + tan²(θ/2))
(numpy's float64 tan is vectorized in SIMD, its sin is not: 8x faster here). u is clamped to
[0, 1] and θ to [θ_min, θ_max] (a tendon cannot contract beyond its range); NaN is refused with
ValueError. A joint with θ_min = 0 has no extension range: all u ≤ u0 give 0°, and 0° gives u0.

Two paths with the same formulas in the same order: vectorized numpy (``theta_deg``,
``u_from_theta``; any shape (..., 15)) and plain floats with the math module for one realtime tick
(``theta_deg_tick``, ``u_from_theta_tick``). They agree to the last bit except where numpy's SIMD
``arcsin``/``tan`` and libm's differ by 1 ulp (measured on this CPU: at most 1 ulp).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from controller.config.fingers import MIN_RANGE_DEG
from controller.model import tickcode

RAD2DEG = 180.0 / math.pi
DEG2RAD = math.pi / 180.0
CLIP_FROM = 1024        # values: from here a one-sided clamp is a clip (faster per value, slower per call)


def _at_least(x: np.ndarray, lo: float, out: np.ndarray | None = None) -> np.ndarray:
    """``maximum(x, lo)``; on large arrays as a clip with an infinite top, the same values for
    every x that is not -0.0 (where the two pick different zeros), twice as fast per value."""
    if x.size >= CLIP_FROM:
        return np.clip(x, lo, math.inf, out=out)
    return np.maximum(x, lo, out=out)


def _at_most(x: np.ndarray, hi: float | np.ndarray) -> None:
    """``minimum(x, hi)`` in place (a clip with an infinite bottom on large arrays; see ``_at_least``)."""
    if x.size >= CLIP_FROM:
        np.clip(x, -math.inf, hi, out=x)
    else:
        np.minimum(x, hi, out=x)


@dataclass(frozen=True)
class JointGeometry:
    """One joint's tendon geometry and range: attachment distances (mm), u0, angle limits (deg)."""

    a_mm: float
    b_mm: float
    u0: float
    theta_min_deg: float
    theta_max_deg: float

    def __post_init__(self) -> None:
        if not (self.a_mm > 0 and self.b_mm > 0):
            raise ValueError("attachment distances must be positive")
        if not 0.0 < self.u0 < 1.0:
            raise ValueError("u0 must lie strictly between 0 and 1")
        if not (-180.0 < self.theta_min_deg <= -MIN_RANGE_DEG or self.theta_min_deg == 0.0):
            raise ValueError(f"theta_min_deg must be 0 or in (-180, -{MIN_RANGE_DEG:g}]")
        if not MIN_RANGE_DEG <= self.theta_max_deg < 180.0:
            raise ValueError(f"theta_max_deg must be in [{MIN_RANGE_DEG:g}, 180): the chord shortens only up to 180°")

    def chord_mm(self, theta_deg: float) -> float:
        """Tendon chord length ℓ(θ) = sqrt(a² + b² + 2ab cos θ) (the paper's chord geometry)."""
        a, b = self.a_mm, self.b_mm
        return math.sqrt(a * a + b * b + 2.0 * a * b * math.cos(theta_deg * DEG2RAD))

    @property
    def chord_open_mm(self) -> float:
        return self.a_mm + self.b_mm

    @property
    def shortening_max_mm(self) -> float:
        """ℓ(0) − ℓ(θ_max), computed without cancellation."""
        return _shortening(self.a_mm, self.b_mm, self.theta_max_deg)


def check_tick_values(values: Sequence[float], n: int, what: str) -> None:
    """ValueError unless ``values`` are ``n`` numbers without a NaN (the scalar tick paths' one check)."""
    if len(values) != n:
        raise ValueError(f"expected {n} values, got {len(values)}")
    total = sum(values)
    if total != total:
        raise ValueError(f"{what} contains NaN")


def _shortening(a: float, b: float, theta_deg: float) -> float:
    """ℓ(0) − ℓ(θ) for θ ≥ 0 as 4ab sin²(θ/2) / (ℓ(0) + ℓ(θ))."""
    s = math.sin(0.5 * theta_deg * DEG2RAD)
    q = 4.0 * a * b * s * s
    ell0 = a + b
    return q / (ell0 + math.sqrt(ell0 * ell0 - q))


class Kinematics:
    """Exact u ↔ θ for tendon (chord-model) joints, in the hand's channel order; vectorized and
    scalar-tick paths. The default hand is 15 of them; ``MixedKinematics`` adds linear joints."""

    def __init__(self, joints: Sequence[JointGeometry]) -> None:
        if not joints:
            raise ValueError("expected at least one joint")
        self.joints: tuple[JointGeometry, ...] = tuple(joints)
        u0 = [j.u0 for j in joints]
        ell0 = [j.a_mm + j.b_mm for j in joints]
        # flexion: d = (u - u0) * rate is the chord shortening; q = d (2 ell0 - d) * inv4ab = sin²(θ/2)
        rate = [j.shortening_max_mm / (1.0 - j.u0) for j in joints]
        inv_rate = [(1.0 - j.u0) / j.shortening_max_mm for j in joints]
        two_ell0 = [2.0 * e for e in ell0]
        inv4ab = [1.0 / (4.0 * j.a_mm * j.b_mm) for j in joints]
        four_ab = [4.0 * j.a_mm * j.b_mm for j in joints]
        ell0_sq = [e * e for e in ell0]
        # extension: θ = (u0 - u) / u0 * θ_min and u = u0 (1 - θ / θ_min), written so that u = 0 gives
        # θ_min and θ_min gives u = 0 exactly (θ_min = 0: no extension range, the divisor is a stand-in)
        tdiv = [j.theta_min_deg if j.theta_min_deg < 0 else -1.0 for j in joints]
        tmin = [j.theta_min_deg for j in joints]
        tmax = [j.theta_max_deg for j in joints]
        self._tick = tuple(zip(u0, rate, two_ell0, inv4ab, tmin, tmax, strict=False))
        self._tick_inv = tuple(zip(u0, inv_rate, ell0, ell0_sq, four_ab, tdiv, tmin, tmax, strict=False))
        self.tick_constants: tuple[tickcode.Chord, ...] = tuple(
            tickcode.Chord(*c) for c in zip(u0, rate, two_ell0, inv4ab, inv_rate, ell0, ell0_sq, four_ab, tdiv,
                                           tmin, tmax, strict=True))
        # the loops until the path has run a while (``tickcode.GENERATE_AFTER``) or is prepared
        self._tick_calls = 0
        self._theta_tick: tickcode.TickFn = self._first_theta_tick
        self._u_tick: tickcode.TickFn = self._first_u_tick
        col = lambda v: np.array(v, dtype=float)[:, None]  # noqa: E731  (15, 1): broadcasts along time
        self._u0 = col(u0)
        self._rate = col(rate)
        self._inv_rate = col(inv_rate)
        self._ell0 = col(ell0)
        self._two_ell0 = col(two_ell0)
        self._ell0_sq = col(ell0_sq)
        self._inv4ab = col(inv4ab)
        self._four_ab = col(four_ab)
        self._tdiv = col(tdiv)
        self._tmin = col(tmin)
        self._tmax = col(tmax)
        self._u0_flat = np.array(u0, dtype=float)       # (15,): compared with a block's extremes per joint
        self._tmin_flat = np.array(tmin, dtype=float)
        self._tmax_flat = np.array(tmax, dtype=float)

    # -- vectorized ---------------------------------------------------------------------------
    # The work is done on (15, M) rows, one contiguous row per joint, so every operation runs along
    # time with per-joint constants (a (..., 15) layout would make numpy loop 15 elements at a time).
    # ``*_rows`` take and give that layout (the render keeps it end to end); the (..., 15) forms
    # transpose in and out.
    def theta_deg(self, u: np.ndarray | Sequence[float]) -> np.ndarray:
        """u (..., 15) → θ in degrees (..., 15)."""
        arr, cols = self._columns(u)
        out = np.empty(cols.shape)
        self._theta_into(cols, out, cols, np.empty(cols.shape), np.empty(cols.shape, dtype=bool))
        return np.ascontiguousarray(out.T).reshape(arr.shape)

    def u_from_theta(self, theta_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """θ in degrees (..., 15) → u (..., 15); the exact inverse of ``theta_deg``."""
        arr, cols = self._columns(theta_deg)
        out = np.empty(cols.shape)
        self._u_into(cols, out, cols, np.empty(cols.shape), np.empty(cols.shape), np.empty(cols.shape, dtype=bool))
        return np.ascontiguousarray(out.T).reshape(arr.shape)

    def theta_deg_rows(self, u: np.ndarray) -> np.ndarray:
        """u (15, M) → θ in degrees (15, M), the same values as ``theta_deg`` on the transpose."""
        rows = self._float_rows(u)
        out = np.empty(rows.shape)
        self.theta_rows_into(rows, out, np.empty((2, *rows.shape)), np.empty(rows.shape, dtype=bool))
        return out

    def u_from_theta_rows(self, theta_deg: np.ndarray) -> np.ndarray:
        """θ in degrees (15, M) → u (15, M), the same values as ``u_from_theta`` on the transpose."""
        rows = self._float_rows(theta_deg)
        out = np.empty(rows.shape)
        self.u_rows_into(rows, out, np.empty((3, *rows.shape)), np.empty(rows.shape, dtype=bool))
        return out

    def theta_rows_into(self, u: np.ndarray, out: np.ndarray, work: np.ndarray, mask: np.ndarray) -> None:
        """``theta_deg_rows`` of float rows ``u`` (15, M), which it only reads, into ``out`` (15, M),
        computing in ``work`` (two or more float arrays of that shape) and ``mask`` (bool, that shape):
        the render hands the same arrays to every block instead of allocating."""
        self._theta_into(u, out, work[0], work[1], mask)

    def u_rows_into(self, theta_deg: np.ndarray, out: np.ndarray, work: np.ndarray, mask: np.ndarray) -> None:
        """``u_from_theta_rows`` of float rows ``theta_deg`` into ``out``, computing in ``work`` (three or
        more float arrays of that shape) and ``mask``, as ``theta_rows_into``."""
        self._u_into(theta_deg, out, work[0], work[1], work[2], mask)

    # The steps below write into arrays they are given, and each joint's extremes in a block (one
    # read-only pass) say which steps any value needs: the clamp of the input, and the steps that
    # set the range's ends and the extension branch. Skipping a step where it would change nothing
    # keeps every value.
    def _theta_into(self, u: np.ndarray, q: np.ndarray, cols: np.ndarray, d: np.ndarray, mask: np.ndarray) -> None:
        """θ of rows ``u`` into ``q``; ``cols`` (which may be ``u`` itself), ``d`` and ``mask`` are
        overwritten. ValueError if ``u`` holds a NaN."""
        if u.shape[1] == 0:
            return
        lo, hi = np.minimum.reduce(u, axis=1), np.maximum.reduce(u, axis=1)
        if np.isnan(lo).any():                           # the minimum of values with a NaN is NaN
            raise ValueError("u contains NaN")
        if lo.min() >= 0.0 and hi.max() <= 1.0:
            cols = u                                     # in [0, 1] already (a -0.0 reaches no output)
        else:
            np.clip(u, 0.0, 1.0, out=cols)
        np.subtract(cols, self._u0, out=d)               # u0 > 0: never -0.0
        d *= self._rate                                  # chord shortening (< 0 below u0: see the end)
        np.subtract(self._two_ell0, d, out=q)
        q *= d
        q *= self._inv4ab                                # sin²(θ/2) for u ≥ u0
        # one clip for maximum(d, 0) and minimum(q, 1): below u0 (d < 0, so q < 0) it gives 0°, as
        # the clamp of d would, and the extension branch replaces that value below
        np.clip(q, 0.0, 1.0, out=q)
        np.sqrt(q, out=q)
        np.arcsin(q, out=q)
        q *= 2.0 * RAD2DEG
        _at_most(q, self._tmax)                          # never an ulp beyond θ_max ...
        if hi.max() >= 1.0:
            np.greater_equal(cols, 1.0, out=mask)
            np.copyto(q, self._tmax, where=mask)         # ... and u = 1 is θ_max exactly
        if (lo < self._u0_flat).any():
            np.less(cols, self._u0, out=mask)
            np.subtract(self._u0, cols, out=d)
            d /= self._u0
            d *= self._tmin
            np.copyto(q, d, where=mask)

    def _u_into(self, theta: np.ndarray, q: np.ndarray, cols: np.ndarray, s2: np.ndarray, tmp: np.ndarray,
                mask: np.ndarray) -> None:
        """u of rows of angles ``theta`` into ``q``; ``cols`` (which may be ``theta`` itself), ``s2``,
        ``tmp`` and ``mask`` are overwritten. ValueError if ``theta`` holds a NaN."""
        if theta.shape[1] == 0:
            return
        lo, hi = np.minimum.reduce(theta, axis=1), np.maximum.reduce(theta, axis=1)
        if np.isnan(lo).any():
            raise ValueError("theta contains NaN")
        if (lo >= self._tmin_flat).all() and (hi <= self._tmax_flat).all():
            cols = theta                                 # in [θ_min, θ_max] already
        else:
            np.clip(theta, self._tmin, self._tmax, out=cols)
        # θ < 0 takes the extension branch below, which replaces what these steps give it (finite:
        # θ/2 > -90°), so they need no clamp at 0 (the sign of a zero, which squaring drops, aside)
        np.multiply(cols, 0.5 * DEG2RAD, out=s2)
        np.tan(s2, out=s2)                               # sin²(θ/2) = tan²/(1 + tan²): numpy's tan is
        s2 *= s2                                         # SIMD, its sin is not (8x slower here)
        np.add(s2, 1.0, out=tmp)
        s2 /= tmp
        np.multiply(s2, self._four_ab, out=q)
        np.subtract(self._ell0_sq, q, out=tmp)
        np.sqrt(tmp, out=tmp)
        tmp += self._ell0
        q /= tmp                                         # chord shortening
        q *= self._inv_rate
        q += self._u0
        _at_most(q, 1.0)                                 # never an ulp beyond 1 ...
        if (hi >= self._tmax_flat).any():
            np.greater_equal(cols, self._tmax, out=mask)
            np.copyto(q, 1.0, where=mask)                # ... and θ_max is u = 1 exactly
        if lo.min() < 0.0:
            np.less(cols, 0.0, out=mask)
            np.divide(cols, self._tdiv, out=tmp)
            np.subtract(1.0, tmp, out=tmp)
            tmp *= self._u0
            np.copyto(q, tmp, where=mask)

    def _columns(self, values: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        arr = np.asarray(values, dtype=float)
        self._check_shape(arr)
        cols = np.ascontiguousarray(arr.reshape(-1, arr.shape[-1]).T)
        if cols is arr or np.shares_memory(cols, arr):
            cols = cols.copy()
        return arr, cols

    def theta_deg_of_one(self) -> Callable[[np.ndarray], np.ndarray]:
        """θ (deg) of a 1-D array of u, for a one-joint model: ``_theta_rows``' steps on the joint's
        constants as floats, as calls that allocate (cheaper than ``out=`` on the few values the
        fitter judges ~10^5 times), hence the same values. No NaN check: the caller's values are its
        own model's. (The first clamp is maximum/minimum instead of clip; the sign of a zero it picks
        reaches no output: every later step subtracts from it or compares it.)"""
        if len(self.joints) != 1:
            raise ValueError("theta_deg_of_one needs a model of one joint")
        u0, rate, two_ell0, inv4ab, tmin, tmax = self._tick[0]
        scale = 2.0 * RAD2DEG
        maximum, minimum, sqrt, arcsin, copyto = np.maximum, np.minimum, np.sqrt, np.arcsin, np.copyto

        def theta(u: np.ndarray) -> np.ndarray:
            cols = minimum(maximum(u, 0.0), 1.0)
            d = maximum(cols - u0, 0.0) * rate
            q = minimum((two_ell0 - d) * d * inv4ab, 1.0)
            q = minimum(arcsin(sqrt(q)) * scale, tmax)
            copyto(q, tmax, where=cols >= 1.0)
            copyto(q, (u0 - cols) / u0 * tmin, where=cols < u0)
            return q
        return theta

    def _float_rows(self, values: np.ndarray) -> np.ndarray:
        """``values`` as a (15, M) float array (not copied: the rows paths only read their input)."""
        rows = np.asarray(values, dtype=float)
        if rows.ndim != 2 or rows.shape[0] != len(self.joints):
            raise ValueError(f"expected an array of shape ({len(self.joints)}, M), got {rows.shape}")
        return rows

    # -- scalar tick path ---------------------------------------------------------------------
    # The formulas below as straight-line code, one function per hand (``controller.model.tickcode``):
    # the same operations on the same constants, so the same values, in about half the time.
    def theta_deg_tick(self, u: Sequence[float]) -> list[float]:
        """15 contractions → 15 angles (deg), plain floats; the same formulas as ``theta_deg``."""
        return self._theta_tick(u)

    def u_from_theta_tick(self, theta_deg: Sequence[float]) -> list[float]:
        """15 angles (deg) → 15 contractions, plain floats; the same formulas as ``u_from_theta``."""
        return self._u_tick(theta_deg)

    def prepare_tick(self) -> None:
        """Write the tick path's code now, both directions (``tickcode.GENERATE_AFTER``)."""
        self._theta_tick = tickcode.theta_tick_fn(self.tick_constants)
        self._u_tick = tickcode.u_tick_fn(self.tick_constants)

    def _first_theta_tick(self, u: Sequence[float]) -> list[float]:
        self._tick_calls += 1
        if self._tick_calls >= tickcode.GENERATE_AFTER:
            self.prepare_tick()
        return self.theta_deg_tick_loop(u)

    def _first_u_tick(self, theta_deg: Sequence[float]) -> list[float]:
        self._tick_calls += 1
        if self._tick_calls >= tickcode.GENERATE_AFTER:
            self.prepare_tick()
        return self.u_from_theta_tick_loop(theta_deg)

    def theta_deg_tick_loop(self, u: Sequence[float]) -> list[float]:
        """``theta_deg_tick`` as a loop over the joints (the reference the generated code follows)."""
        check_tick_values(u, len(self._tick), "u")
        asin, sqrt, k = math.asin, math.sqrt, 2.0 * RAD2DEG
        # one comprehension (no per-joint calls): d = chord shortening, q = sin²(θ/2)
        return [((r if (r := k * asin(sqrt(q if q < 1.0 else 1.0))) < tmax else tmax) if v < 1.0 else tmax) if v >= u0
                else (u0 - (v if v > 0.0 else 0.0)) / u0 * tmin
                for v, (u0, rate, two_ell0, inv4ab, tmin, tmax) in zip(u, self._tick, strict=False)
                for d in (((v if v < 1.0 else 1.0) - u0) * rate,)
                for q in (d * (two_ell0 - d) * inv4ab,)]

    def u_from_theta_tick_loop(self, theta_deg: Sequence[float]) -> list[float]:
        """``u_from_theta_tick`` as a loop over the joints (the reference the generated code follows)."""
        check_tick_values(theta_deg, len(self._tick_inv), "theta")
        tan, sqrt, half = math.tan, math.sqrt, 0.5 * DEG2RAD
        return [((r if (r := u0 + q / (ell0 + sqrt(ell0_sq - q)) * inv_rate) < 1.0 else 1.0) if t < tmax else 1.0) if t >= 0.0
                else u0 * (1.0 - (t if t > tmin else tmin) / tdiv)
                for t, (u0, inv_rate, ell0, ell0_sq, four_ab, tdiv, tmin, tmax) in zip(theta_deg, self._tick_inv, strict=False)
                for h in (tan(half * (t if t < tmax else tmax)),)
                for q in (h * h / (h * h + 1.0) * four_ab,)]

    def _check_shape(self, arr: np.ndarray) -> None:
        if arr.ndim == 0 or arr.shape[-1] != len(self.joints):
            raise ValueError(f"expected an array of shape (..., {len(self.joints)}), got {arr.shape}")
