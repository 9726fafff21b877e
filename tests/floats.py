"""Tolerances for comparing floats computed by two paths, and the helpers that apply them.

Two paths (scalar ``math`` and vectorized numpy, a tick and a block of rows, one machine and another)
may round differently in the last bits: numpy picks its SIMD kernels for sin, cos, arcsin, exp… by the
CPU (SSE, AVX2, AVX-512, NEON), and each is within a few ulp of the true value, not equal to libm's.
The model's arithmetic is well conditioned (θ = 2·asin(sqrt(q)) keeps a few ulp of relative error down
to θ = 0; the constraints are continuous and Lipschitz), so such differences stay near 1e-14° for angles
up to 180° and 1e-16 for contractions in [0, 1]. The bounds here leave about four orders of magnitude
above that, and are still far below anything a change of the arithmetic moves.

Exact equality stays right where a value is selected, not computed (an end point written in a file,
a clamp to a limit, a feasible posture returned unchanged, the same path run twice), and where both
sides are the same Python float arithmetic: + − × ÷ and sqrt are correctly rounded by IEEE 754, so the
same operations in the same order give the same bits on every CPU (Python never fuses a multiply and an
add). Library functions do not: ``math``'s libm, numpy's SIMD kernels, BLAS (``np.dot``, ``@``, whose
kernel and summation order OpenBLAS picks by CPU), and compiled loops that a compiler may turn into
fused multiply-adds on aarch64 (``np.interp``).

Ticks are whole numbers rounded from floats: a value that two paths compute 1 ulp apart can round to
neighbouring ticks when it lies on a rounding boundary (.5, or a whole number when truncating), so
``assert_ticks_agree`` allows either neighbour within ``TICK_TOL`` of one and nothing else. Ticks reach
~1e5, where an ulp is ~1.5e-11; TICK_TOL leaves five orders of magnitude above that and is a millionth
of a tick, so it excuses about one goal in half a million from the exact check.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

THETA_TOL_DEG = 1e-9   # joint angles, degrees
U_TOL = 1e-12          # contractions, 0..1
T_TOL_S = 1e-12        # times on a grid, seconds
TICK_TOL = 1e-6        # servo ticks before rounding: how close to a rounding boundary counts as on it


def assert_close(got: object, want: object, atol: float, what: str = "values") -> None:
    """``|got - want| <= atol`` element-wise (same shape, NaN only where NaN), naming the worst element."""
    a, b = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert a.shape == b.shape, f"{what}: shape {a.shape}, expected {b.shape}"
    nan = np.isnan(a) | np.isnan(b)
    assert np.array_equal(np.isnan(a), np.isnan(b)), f"{what}: NaN in one but not the other"
    diff = np.where(nan, 0.0, np.abs(a - b))
    if diff.size and float(diff.max()) > atol:
        at = np.unravel_index(int(np.argmax(diff)), diff.shape)
        raise AssertionError(f"{what}: at {tuple(int(i) for i in at)} got {float(a[at])!r}, expected {float(b[at])!r} "
                             f"(|Δ| = {float(diff[at]):.3g} > {atol:g})")


def assert_ticks_agree(got: Sequence[int], ticks: Sequence[float], truncate: bool | Sequence[bool] = False,
                       what: str = "ticks", tol: float = TICK_TOL) -> None:
    """``got`` is ``ticks`` rounded (``round``, or ``int`` where ``truncate``), except within ``tol`` of a
    rounding boundary, where either whole number beside it is right (the paths may differ by an ulp)."""
    assert len(got) == len(ticks), f"{what}: {len(got)} values, expected {len(ticks)}"
    flags = [truncate] * len(ticks) if isinstance(truncate, bool) else list(truncate)
    for i, (g, x, tr) in enumerate(zip(got, ticks, flags, strict=True)):
        x = float(x)
        boundary = float(round(x)) if tr else math.floor(x) + 0.5     # where int() / round() change value
        if abs(x - boundary) <= tol:
            ok = {int(boundary - tol), int(boundary + tol)} if tr else {math.floor(boundary), math.ceil(boundary)}
        else:
            ok = {int(x) if tr else round(x)}
        assert g in ok, f"{what}: at {i} got {g}, expected {' or '.join(map(str, sorted(ok)))} (from {x!r})"


def tied_rows(theta_desired: np.ndarray, theta: np.ndarray, lo: Sequence[float], hi: Sequence[float],
              tol: float = THETA_TOL_DEG) -> np.ndarray:
    """Postures (rows) where a constraint's on/off decision is a tie within ``tol`` degrees.

    A constraint flag compares θ* and θ with a limit and θ with θ*; rounding can flip it only where one
    of them is that close: θ* or θ next to a static limit (θ held by a coupling whose bound there is the
    limit itself), or θ moved off θ* by no more than ``tol``. Exactly on a limit is no tie (u = 0 or 1
    and the clamp select it, in every path); a path that lands an ulp beside it is one, so compare with
    the ties of both paths (``tied_rows(one) | tied_rows(other)``).
    """
    want, got = np.atleast_2d(theta_desired), np.atleast_2d(theta)
    moved = np.abs(got - want)
    tie = np.any((moved > 0.0) & (moved <= tol), axis=1)
    for angles in (want, got):
        for limit in (lo, hi):
            off = np.abs(angles - np.asarray(limit))
            tie |= np.any((off > 0.0) & (off <= tol), axis=1)
    return tie


def assert_active_agree(got: np.ndarray, want: np.ndarray, tied: np.ndarray, what: str = "active") -> None:
    """Constraint flags equal on every posture that is not a tie (``tied_rows``)."""
    differ = np.nonzero(np.any(np.atleast_2d(got) != np.atleast_2d(want), axis=1) & ~tied)[0]
    assert differ.size == 0, f"{what}: flags differ at row {int(differ[0])}, where no joint is near a tie"
