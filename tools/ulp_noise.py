"""A pytest plugin that plays a CPU we do not have: every libm and numpy transcendental is moved by −1, 0 or
+1 ulp, the same way each time for the same input (as a real kernel is deterministic), numpy's otherwise
than libm's.

numpy picks its SIMD kernels for sin, arcsin, exp, … by the CPU, and libm differs between platforms, each
within a few ulp of the true value. A test that passes here and under this plugin does not depend on
which of those kernels it got: that is the contract of issue 23 ("the README's test command passes on any
x86-64 CPU, with or without AVX-512, and on aarch64"), checked on one machine.

    PYTHONPATH=.:tools .venv/bin/python -m pytest -p ulp_noise -n 0 tests/model tests/motion ...

Exact results every faithful kernel keeps stay exact (asin(0) = 0, exp(0) = 1, cos(0) = 1, log(1) = 0,
1**p = 1, results 0 or ±1). ``np.interp`` moves too (compiled code a compiler may fuse into
multiply-adds). The patch is made when the plugin loads, before the code under test imports ``math``'s
functions by name. A failure under it in a test that compares one path with itself (the same call
twice) is a fault of the plugin; between two paths, of the test.
"""
from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

import numpy as np

_MIX = 0x9E3779B97F4A7C15
_MASK = (1 << 64) - 1
_SALT = 0x5DEECE66D     # numpy's kernels move otherwise than libm's: the two paths differ, as they do
MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "expm1", "log", "log1p", "log10",
        "log2", "pow", "sinh", "cosh", "tanh")
NUMPY = ("sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "exp", "expm1", "log", "log1p",
         "log10", "log2", "power", "sinh", "cosh", "tanh", "interp")


def _step(x: float) -> int:
    """−1, 0 or +1 from the bits of ``x``: the same input always moves the same way."""
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    return (((bits * _MIX) & _MASK) >> 61) % 3 - 1


def _keep(x: float, r: float) -> bool:
    return x == 0.0 or x == 1.0 or r == 0.0 or abs(r) == 1.0 or not math.isfinite(r)


def _math(f: Callable[..., float]) -> Callable[..., float]:
    def moved(x: float, *rest: float) -> float:
        r = f(x, *rest)
        step = _step(float(x))
        if step == 0 or _keep(float(x), r):
            return r
        return math.nextafter(r, math.inf if step > 0 else -math.inf)
    moved.__name__ = moved.__qualname__ = f.__name__
    return moved


def _steps(x: np.ndarray) -> np.ndarray:
    bits = np.array(x, dtype=np.float64).reshape(-1).view(np.uint64)
    with np.errstate(over="ignore"):
        mixed = ((bits ^ np.uint64(_SALT)) * np.uint64(_MIX)) >> np.uint64(61)
        return (mixed.astype(np.int64) % 3 - 1).reshape(np.shape(x))


def _numpy(f: Callable[..., Any]) -> Callable[..., Any]:
    interp = f is np.interp

    def moved(*args: Any, **kwargs: Any) -> Any:
        r = f(*args, **kwargs)
        arr = np.asarray(r)
        if arr.dtype != np.float64 or arr.size == 0:
            return r
        x = np.broadcast_to(np.asarray(args[0], dtype=np.float64), arr.shape)
        d = _steps(x)
        keep = (x == 0.0) | (x == 1.0) | (arr == 0.0) | (np.abs(arr) == 1.0) | ~np.isfinite(arr)
        if interp:          # a knot, or beyond the ends, is a table value in any build
            xp = np.asarray(args[1], dtype=np.float64)
            keep |= (x <= xp[0]) | (x >= xp[-1]) | np.isin(x, xp)
        new = np.where(keep | (d == 0), arr, np.nextafter(arr, np.where(d > 0, np.inf, -np.inf)))
        if isinstance(r, np.ndarray):
            r[...] = new
            return r
        return new[()] if np.ndim(r) == 0 else new
    return _Ufunc(f, moved)


class _Ufunc:
    """The moved call, with the original's other attributes (``.outer``, ``.reduce``, ``.nin`` …) unmoved."""

    def __init__(self, original: Callable[..., Any], call: Callable[..., Any]) -> None:
        self._original, self._call = original, call

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._call(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._original, name)


def _patch() -> None:
    for name in MATH:
        setattr(math, name, _math(getattr(math, name)))
    for name in NUMPY:
        setattr(np, name, _numpy(getattr(np, name)))


_patch()
