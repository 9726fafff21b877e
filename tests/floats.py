"""Tolerances for comparing floats computed by two paths, and the helpers that apply them.

Two paths (scalar ``math`` and vectorized numpy, a tick and a block of rows, one machine and another)
may round differently in the last bits: numpy picks its SIMD kernels for sin, cos, arcsin, exp… by the
CPU (SSE, AVX2, AVX-512, NEON), and each is within a few ulp of the true value, not equal to libm's.
The model's arithmetic is well conditioned (θ = 2·asin(sqrt(q)) keeps a few ulp of relative error down
to θ = 0; the constraints are continuous and Lipschitz), so such differences stay near 1e-14° for angles
up to 180° and 1e-16 for contractions in [0, 1]. The bounds here leave about four orders of magnitude
above that, and are still far below anything a change of the arithmetic moves.

Exact equality stays right where a value is selected, not computed (an end point written in a file,
a clamp to a limit, a feasible posture returned unchanged, the same path run twice).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

THETA_TOL_DEG = 1e-9   # joint angles, degrees
U_TOL = 1e-12          # contractions, 0..1
T_TOL_S = 1e-12        # times on a grid, seconds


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


def tied_rows(theta_desired: np.ndarray, theta: np.ndarray, lo: Sequence[float], hi: Sequence[float],
              tol: float = THETA_TOL_DEG) -> np.ndarray:
    """Postures (rows) where a constraint's on/off decision is a tie within ``tol`` degrees.

    A constraint flag compares θ* with a bound and θ with θ*; rounding can flip it only where one of
    them is that close: θ* next to a static limit, or θ moved off θ* by no more than ``tol``.
    """
    want, got = np.atleast_2d(theta_desired), np.atleast_2d(theta)
    moved = np.abs(got - want)
    tie = np.any((moved > 0.0) & (moved <= tol), axis=1)
    tie |= np.any(np.abs(want - np.asarray(lo)) <= tol, axis=1)
    tie |= np.any(np.abs(want - np.asarray(hi)) <= tol, axis=1)
    return tie


def assert_active_agree(got: np.ndarray, want: np.ndarray, tied: np.ndarray, what: str = "active") -> None:
    """Constraint flags equal on every posture that is not a tie (``tied_rows``)."""
    differ = np.nonzero(np.any(np.atleast_2d(got) != np.atleast_2d(want), axis=1) & ~tied)[0]
    assert differ.size == 0, f"{what}: flags differ at row {int(differ[0])}, where no joint is near a tie"
