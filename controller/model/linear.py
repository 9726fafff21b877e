"""Linear joints (u ∈ [0, 1] ↔ θ over the joint's range) and kinematics mixing them with tendon joints.

A linear joint has a range [θ_min, θ_max], a neutral angle θ_n inside it and the contraction u0 at
which it sits at θ_n (the open hand's u for an unwritten channel). The map is linear on each side
of the neutral, so that a portable gesture means the same thing on a chord-model joint and on a
linear one: u = 0 is full extension, u = u0 the neutral (0° unless configured), u = 1 full flexion
(or full abduction toward the little finger):

    u ≥ u0:  θ = θ_n + (u − u0) / (1 − u0) · (θ_max − θ_n)
    u < u0:  θ = θ_n − (u0 − u) / u0 · (θ_n − θ_min)

u is clamped to [0, 1]; u = 0 and u = 1 give θ_min and θ_max exactly. A neutral at a range end makes
that side constant and the neutral angle maps back to u0 (as a chord joint with θ_min = 0). Passive
joints use this map for their ``.u`` column only (their angle comes from their rule).

``MixedKinematics`` evaluates tendon joints with ``Kinematics`` (the exact chord model) and linear
joints here, with the same interface (vectorized ``(..., n)`` and a scalar tick path).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controller.model import tickcode
from controller.model.kinematics import JointGeometry, Kinematics, check_tick_values


@dataclass(frozen=True)
class LinearGeometry:
    """One linear joint: contraction at the neutral, neutral angle and range (degrees)."""

    u0: float
    neutral_deg: float
    theta_min_deg: float
    theta_max_deg: float

    def __post_init__(self) -> None:
        if not 0.0 < self.u0 < 1.0:
            raise ValueError("u0 must lie strictly between 0 and 1")
        if not self.theta_min_deg < self.theta_max_deg:
            raise ValueError("theta_min_deg must be below theta_max_deg")
        if not self.theta_min_deg <= self.neutral_deg <= self.theta_max_deg:
            raise ValueError("neutral_deg must lie within the range")

    @property
    def up(self) -> float:
        """Degrees per unit u above the neutral."""
        return (self.theta_max_deg - self.neutral_deg) / (1.0 - self.u0)

    @property
    def down(self) -> float:
        """Degrees per unit u below the neutral."""
        return (self.neutral_deg - self.theta_min_deg) / self.u0

    @property
    def inv_up(self) -> float:
        span = self.theta_max_deg - self.neutral_deg
        return (1.0 - self.u0) / span if span > 0 else 0.0

    @property
    def inv_down(self) -> float:
        span = self.neutral_deg - self.theta_min_deg
        return self.u0 / span if span > 0 else 0.0

    def theta(self, u: float) -> float:
        """θ (deg) at contraction u; the same arithmetic as the vectorized path."""
        return _theta(u, self.u0, self.neutral_deg, self.theta_min_deg, self.theta_max_deg, self.up, self.down)

    def u(self, theta: float) -> float:
        """u at angle θ (deg); the inverse of ``theta``."""
        return _u(theta, self.u0, self.neutral_deg, self.theta_min_deg, self.theta_max_deg,
                  self.inv_up, self.inv_down)


def _theta(u: float, u0: float, n: float, lo: float, hi: float, up: float, down: float) -> float:
    if u != u:
        raise ValueError("u contains NaN")
    if u >= 1.0:
        return hi
    if u <= 0.0:
        return lo
    th = n + (u - u0) * up if u >= u0 else n - (u0 - u) * down
    return lo if th < lo else hi if th > hi else th


def _u(theta: float, u0: float, n: float, lo: float, hi: float, inv_up: float, inv_down: float) -> float:
    if theta != theta:
        raise ValueError("theta contains NaN")
    if theta >= hi:
        return u0 if n >= hi else 1.0          # a neutral at the end: that side is constant, 0° gives u0
    if theta <= lo:
        return u0 if n <= lo else 0.0
    u = u0 + (theta - n) * inv_up if theta >= n else u0 - (n - theta) * inv_down
    return 0.0 if u < 0.0 else 1.0 if u > 1.0 else u


Geometry = JointGeometry | LinearGeometry


class MixedKinematics:
    """u ↔ θ for a hand with tendon and linear joints (channel order); the ``Kinematics`` interface."""

    def __init__(self, joints: Sequence[Geometry]) -> None:
        if not joints:
            raise ValueError("expected at least one joint")
        self.joints: tuple[Geometry, ...] = tuple(joints)
        self._chord = tuple(i for i, j in enumerate(joints) if isinstance(j, JointGeometry))
        self._lin = tuple(i for i, j in enumerate(joints) if isinstance(j, LinearGeometry))
        chord = [j for j in joints if isinstance(j, JointGeometry)]
        lin = [j for j in joints if isinstance(j, LinearGeometry)]
        self._inner = Kinematics(chord) if chord else None
        self._lin_geo = tuple(lin)
        col = lambda v: np.array(v, dtype=float)[:, None]  # noqa: E731  (k, 1): broadcasts along time
        self._u0 = col([j.u0 for j in lin])
        self._n = col([j.neutral_deg for j in lin])
        self._lo = col([j.theta_min_deg for j in lin])
        self._hi = col([j.theta_max_deg for j in lin])
        # slopes per side (0 where the neutral sits at that end: the side is constant)
        self._up = col([j.up for j in lin])
        self._down = col([j.down for j in lin])
        self._inv_up = col([j.inv_up for j in lin])
        self._inv_down = col([j.inv_down for j in lin])
        consts = [(j.u0, j.neutral_deg, j.theta_min_deg, j.theta_max_deg) for j in lin]
        self._tick = tuple((i, *c, j.up, j.down) for i, c, j in zip(self._lin, consts, lin, strict=False))
        self._tick_inv = tuple((i, *c, j.inv_up, j.inv_down) for i, c, j in zip(self._lin, consts, lin, strict=False))
        self._all_linear = not chord
        # the tick path as straight-line code (controller.model.tickcode), chord and linear joints alike
        chord_consts = iter(self._inner.tick_constants if self._inner is not None else ())
        plan: list[tickcode.Chord | tickcode.Linear] = []
        for j in joints:
            if isinstance(j, JointGeometry):
                plan.append(next(chord_consts))
            else:
                plan.append(tickcode.Linear(j.u0, j.neutral_deg, j.theta_min_deg, j.theta_max_deg, j.up, j.down,
                                              j.inv_up, j.inv_down))
        self._tick_plan = tuple(plan)
        self._tick_calls = 0
        self._theta_tick: tickcode.TickFn = self._first_theta_tick     # the loops until GENERATE_AFTER
        self._u_tick: tickcode.TickFn = self._first_u_tick

    # -- vectorized ---------------------------------------------------------------------------
    def theta_deg(self, u: np.ndarray | Sequence[float]) -> np.ndarray:
        """u (..., channels) → θ in degrees (..., channels)."""
        arr = self._shaped(u)
        rows = arr.reshape(-1, arr.shape[-1]).T
        return np.ascontiguousarray(self.theta_deg_rows(rows).T).reshape(arr.shape)

    def u_from_theta(self, theta_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """θ in degrees (..., channels) → u (..., channels); the exact inverse of ``theta_deg``."""
        arr = self._shaped(theta_deg)
        rows = arr.reshape(-1, arr.shape[-1]).T
        return np.ascontiguousarray(self.u_from_theta_rows(rows).T).reshape(arr.shape)

    def theta_deg_rows(self, u: np.ndarray) -> np.ndarray:
        """u (channels, M) → θ in degrees (channels, M), the same values as ``theta_deg`` on the transpose."""
        rows = self._check_rows(u, "u")
        out = np.empty(rows.shape, dtype=float)
        if self._inner is not None:
            out[list(self._chord)] = self._inner.theta_deg_rows(rows[list(self._chord)])
        if self._lin:
            x = np.clip(rows[list(self._lin)], 0.0, 1.0)
            u0, n, lo, hi = self._u0, self._n, self._lo, self._hi
            up = n + (x - u0) * self._up
            down = n - (u0 - x) * self._down
            th = np.where(x >= u0, up, down)
            th = np.where(x >= 1.0, hi, np.where(x <= 0.0, lo, th))
            out[list(self._lin)] = np.clip(th, lo, hi)
        return out

    def u_from_theta_rows(self, theta_deg: np.ndarray) -> np.ndarray:
        """θ in degrees (channels, M) → u (channels, M), the same values as ``u_from_theta`` on the transpose."""
        rows = self._check_rows(theta_deg, "theta")
        out = np.empty(rows.shape, dtype=float)
        if self._inner is not None:
            out[list(self._chord)] = self._inner.u_from_theta_rows(rows[list(self._chord)])
        if self._lin:
            u0, n, lo, hi = self._u0, self._n, self._lo, self._hi
            x = np.clip(rows[list(self._lin)], lo, hi)
            up = u0 + (x - n) * self._inv_up
            down = u0 - (n - x) * self._inv_down
            u = np.where(x >= n, up, down)
            top = np.where(n >= hi, u0, 1.0)
            bottom = np.where(n <= lo, u0, 0.0)
            u = np.where(x >= hi, top, np.where(x <= lo, bottom, u))
            out[list(self._lin)] = np.clip(u, 0.0, 1.0)
        return out

    def theta_rows_into(self, u: np.ndarray, out: np.ndarray, work: np.ndarray, mask: np.ndarray) -> None:
        """``theta_deg_rows`` into ``out`` (``Kinematics.theta_rows_into``'s interface; allocates)."""
        out[...] = self.theta_deg_rows(u)

    def u_rows_into(self, theta_deg: np.ndarray, out: np.ndarray, work: np.ndarray, mask: np.ndarray) -> None:
        """``u_from_theta_rows`` into ``out`` (``Kinematics.u_rows_into``'s interface; allocates)."""
        out[...] = self.u_from_theta_rows(theta_deg)

    def _check_rows(self, values: np.ndarray, what: str) -> np.ndarray:
        rows = np.asarray(values, dtype=float)
        if rows.ndim != 2 or rows.shape[0] != len(self.joints):
            raise ValueError(f"expected an array of shape ({len(self.joints)}, M), got {rows.shape}")
        if np.isnan(rows).any():
            raise ValueError(f"{what} contains NaN")
        return rows

    def _shaped(self, values: np.ndarray | Sequence[float]) -> np.ndarray:
        """``values`` as a (..., channels) float array (the rows path checks for NaN)."""
        arr = np.asarray(values, dtype=float)
        if arr.ndim == 0 or arr.shape[-1] != len(self.joints):
            raise ValueError(f"expected an array of shape (..., {len(self.joints)}), got {arr.shape}")
        return arr

    # -- scalar tick path ---------------------------------------------------------------------
    def theta_deg_tick(self, u: Sequence[float]) -> list[float]:
        """The tick path (generated code: the formulas of ``theta_deg_tick_loop``, joint by joint)."""
        return self._theta_tick(u)

    def u_from_theta_tick(self, theta: Sequence[float]) -> list[float]:
        """The tick path's inverse (generated code: the formulas of ``u_from_theta_tick_loop``)."""
        return self._u_tick(theta)

    def prepare_tick(self) -> None:
        """Write the tick path's code now, both directions (as ``Kinematics.prepare_tick``)."""
        self._theta_tick = tickcode.theta_tick_fn(self._tick_plan)
        self._u_tick = tickcode.u_tick_fn(self._tick_plan)

    def _first_theta_tick(self, u: Sequence[float]) -> list[float]:
        self._tick_calls += 1
        if self._tick_calls >= tickcode.GENERATE_AFTER:
            self.prepare_tick()
        return self.theta_deg_tick_loop(u)

    def _first_u_tick(self, theta: Sequence[float]) -> list[float]:
        self._tick_calls += 1
        if self._tick_calls >= tickcode.GENERATE_AFTER:
            self.prepare_tick()
        return self.u_from_theta_tick_loop(theta)

    def theta_deg_tick_loop(self, u: Sequence[float]) -> list[float]:
        check_tick_values(u, len(self.joints), "u")
        if self._all_linear:
            # _theta inlined (one comprehension, no calls): the same operations in the same order
            return [hi if v >= 1.0 else lo if v <= 0.0 else
                    (lo if (t := (n + (v - u0) * up if v >= u0 else n - (u0 - v) * down)) < lo else hi if t > hi else t)
                    for v, (_, u0, n, lo, hi, up, down) in zip(u, self._tick, strict=False)]
        out = [0.0] * len(self.joints)
        if self._inner is not None:
            for i, v in zip(self._chord, self._inner.theta_deg_tick([u[i] for i in self._chord]), strict=False):
                out[i] = v
        for i, *c in self._tick:
            out[i] = _theta(u[i], *c)
        return out

    def u_from_theta_tick_loop(self, theta: Sequence[float]) -> list[float]:
        check_tick_values(theta, len(self.joints), "theta")
        if self._all_linear:
            return [(u0 if n >= hi else 1.0) if x >= hi else (u0 if n <= lo else 0.0) if x <= lo else
                    (0.0 if (v := (u0 + (x - n) * iu if x >= n else u0 - (n - x) * idn)) < 0.0
                     else 1.0 if v > 1.0 else v)
                    for x, (_, u0, n, lo, hi, iu, idn) in zip(theta, self._tick_inv, strict=False)]
        out = [0.0] * len(self.joints)
        if self._inner is not None:
            for i, v in zip(self._chord, self._inner.u_from_theta_tick([theta[i] for i in self._chord]), strict=False):
                out[i] = v
        for i, *c in self._tick_inv:
            out[i] = _u(theta[i], *c)
        return out


def make_kinematics(joints: Sequence[Geometry]) -> Kinematics | MixedKinematics:
    """The plain chord-model ``Kinematics`` when every joint is a tendon joint (the default hand,
    bit-for-bit as before), else ``MixedKinematics``."""
    if all(isinstance(j, JointGeometry) for j in joints):
        return Kinematics([j for j in joints if isinstance(j, JointGeometry)])
    return MixedKinematics(joints)
