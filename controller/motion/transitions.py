"""Smooth transitions between two postures that respect the hand's constraints at every instant.

A transition moves the joint angles θ (degrees, the hand's channel order) from one feasible posture to
another. It is planned in θ: a straight line from start to end, traversed with a time scaling ``w(s)``
that starts and ends at rest (minimum-jerk by default, or one of the paper's curve families that
``controller.motion.families`` marks as a transition's time scaling), and
lasting just long enough that no joint exceeds a fraction of its maximum speed
(``hand.max_speed_dps``).

The hand's feasible set is not convex in general (coupling bounds are piecewise-linear functions of a
neighbour's angle; a promotion zone makes a bound convex, and the region under a convex bound is not
convex), so a straight line between two feasible postures can leave it. The planner checks the path
against ``hand.constraints`` — exactly, at every point where a coupling table bends along it (see
``critical_fractions``) — and where it leaves the set it plans through a feasible via-posture
(the constraint projection of the worst sample), recursively, each piece again from rest to rest. If
that does not converge within a few levels, the last resort is the projected line: each sample is
projected onto the constraints (``constraints.apply`` is continuous, so the path stays continuous) and
the duration is stretched so the projected path still honours the speed limit.

The via-postures come from ``constraints.apply``, which moves an infeasible posture onto the set by
the model's block semantics; each via is therefore feasible, and each straight piece to it is checked
again, so a finished plan is feasible throughout.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from controller.motion.families import FAMILIES, TransitionForm
from controller.names import CHANNEL_INDEX


def _minjerk(s: float, k: float) -> float:
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _minjerk_many(s: np.ndarray, k: float) -> np.ndarray:
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _minjerk_peak(k: float) -> float:
    return 1.875


# Minimum jerk, a transition's own shape, then every curve family that can time one.
SCALINGS: dict[str, TransitionForm] = {
    "minjerk": TransitionForm(_minjerk, _minjerk_many, _minjerk_peak),
    **{f.name: f.transition for f in FAMILIES.values() if isinstance(f.transition, TransitionForm)},
}
SHAPES: tuple[str, ...] = tuple(SCALINGS)
CURVED: tuple[str, ...] = tuple(name for name, form in SCALINGS.items() if form.curved)   # take k
DEFAULT_SHAPE = "minjerk"
DEFAULT_SPEED = 0.5          # fraction of each joint's max speed reached at the profile's peak
DEFAULT_CURVATURE = 3.0      # k of the exp/log time scalings
MIN_DURATION_S = 0.2         # a move is never shorter than this, however small
CHECK_POINTS = 257           # samples along a path checked against the constraints
FEASIBLE_TOL_DEG = 1e-6      # a sample is feasible when projection moves it by at most this
MAX_VIA_DEPTH = 4            # at most 2**4 pieces before falling back to projection


class ConstraintSet(Protocol):
    """What the planner needs from ``hand.constraints``."""

    def apply(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class TooFast(ValueError):
    """A requested transition duration would drive a joint faster than the hand allows."""


# --------------------------------------------------------------------------------------------------
# Time scalings w(s): [0, 1] -> [0, 1], w(0) = 0, w(1) = 1, monotone.

@dataclass(frozen=True)
class TimeScaling:
    """How a move progresses along its path over normalized time ``s``."""

    shape: str = DEFAULT_SHAPE
    k: float = DEFAULT_CURVATURE

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"unknown transition shape {self.shape!r}; expected one of {', '.join(SHAPES)}")
        if not (self.k > 0.0 and math.isfinite(self.k)):
            raise ValueError("transition curvature k must be a positive number")

    def w(self, s: float) -> float:
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        return SCALINGS[self.shape].w(s, self.k)

    def w_many(self, s: np.ndarray) -> np.ndarray:
        return SCALINGS[self.shape].w_many(np.clip(s, 0.0, 1.0), self.k)

    @property
    def peak_rate(self) -> float:
        """max dw/ds over [0, 1]: peak speed of a move relative to its average speed."""
        return SCALINGS[self.shape].peak_rate(self.k)


@dataclass(frozen=True)
class TransitionSettings:
    """How transitions are shaped and timed (a sequence file's ``transition:`` mapping)."""

    scaling: TimeScaling = field(default_factory=TimeScaling)
    speed: float = DEFAULT_SPEED          # fraction of max joint speed, (0, 1]
    duration: float | None = None         # fixed duration (s); must not exceed the hand's max speed

    def __post_init__(self) -> None:
        if not (0.0 < self.speed <= 1.0):
            raise ValueError("transition speed must be a fraction of the max joint speed in (0, 1]")
        if self.duration is not None and not (self.duration > 0.0 and math.isfinite(self.duration)):
            raise ValueError("transition duration must be a positive number of seconds")


# --------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Move:
    """One rest-to-rest move along the straight line ``start -> end`` in θ."""

    start: np.ndarray
    end: np.ndarray
    duration: float
    scaling: TimeScaling
    projected: bool = False               # samples are projected onto the constraints (last resort)
    constraints: ConstraintSet | None = None   # needed when projected

    def theta_at(self, t: float) -> list[float]:
        w = self.scaling.w(t / self.duration)
        if self.projected:
            return self.theta_many(np.array([t]))[0].tolist()
        return [a + w * (b - a) for a, b in zip(self.start.tolist(), self.end.tolist(), strict=False)]

    def theta_many(self, ts: np.ndarray) -> np.ndarray:
        w = self.scaling.w_many(np.asarray(ts, dtype=float) / self.duration)
        theta = self.start[None, :] + w[:, None] * (self.end - self.start)[None, :]
        if self.projected and self.constraints is not None:
            theta = np.asarray(self.constraints.apply(theta)[0], dtype=float)
        return theta


@dataclass(frozen=True)
class Transition:
    """A planned transition: one or more moves laid end to end (more when it needed via-postures)."""

    moves: tuple[Move, ...]
    starts: tuple[float, ...]
    duration: float

    @property
    def vias(self) -> int:
        return len(self.moves) - 1

    @property
    def projected(self) -> bool:
        return any(m.projected for m in self.moves)

    def theta_at(self, t: float) -> list[float]:
        i = max(0, min(len(self.moves) - 1, bisect_right(self.starts, t) - 1))
        return self.moves[i].theta_at(min(max(t - self.starts[i], 0.0), self.moves[i].duration))

    def theta_many(self, ts: np.ndarray) -> np.ndarray:
        ts = np.asarray(ts, dtype=float)
        out = np.empty((ts.shape[0], self.moves[0].start.shape[0]))
        idx = np.clip(np.searchsorted(np.asarray(self.starts), ts, side="right") - 1, 0, len(self.moves) - 1)
        for i, move in enumerate(self.moves):
            mask = idx == i
            if mask.any():
                local = np.clip(ts[mask] - self.starts[i], 0.0, move.duration)
                out[mask] = move.theta_many(local)
        return out


# --------------------------------------------------------------------------------------------------

def infeasibility(constraints: ConstraintSet, theta: np.ndarray) -> np.ndarray:
    """Per row of ``theta`` (N, 15): how far (deg, max over joints) projection moves it; 0 = feasible."""
    out = np.asarray(constraints.apply(theta)[0], dtype=float)
    return np.max(np.abs(out - theta), axis=1)


def speed_limited_duration(path_rate_deg: np.ndarray, max_speed_dps: np.ndarray, scaling: TimeScaling,
                           speed: float = 1.0) -> float:
    """Shortest duration for a move whose path changes by ``path_rate_deg`` per unit s (per joint, max
    over the path) so that no joint's peak speed exceeds ``speed`` × its max speed."""
    per_joint = np.abs(path_rate_deg) / (speed * np.asarray(max_speed_dps, dtype=float))
    return float(scaling.peak_rate * np.max(per_joint)) if per_joint.size else 0.0


def _line(a: np.ndarray, b: np.ndarray, n: int = CHECK_POINTS) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return a[None, :] + s[:, None] * (b - a)[None, :]


def critical_fractions(constraints: ConstraintSet, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Fractions s ∈ (0, 1) of the line ``a → b`` where a coupling table's breakpoint is crossed.

    Static limits are linear and every coupling bound is piecewise linear in another joint's angle,
    which changes linearly along the line; so between two consecutive such fractions every
    constraint's slack is linear in s and is smallest at an end. Checking the line at its ends and at
    these fractions is therefore exact, not a sampling."""
    out: list[float] = []
    for spec in getattr(constraints, "couplings", ()):
        o = constraints.channel_index[spec.by] if hasattr(constraints, "channel_index") else CHANNEL_INDEX[spec.by]
        d = b[o] - a[o]
        if d == 0.0:
            continue
        for table in (spec.lo, spec.hi):
            if table is None:
                continue
            for x in table.xs:
                s = (x - a[o]) / d
                if 0.0 < s < 1.0:
                    out.append(s)
    return np.unique(np.array(out, dtype=float))


def _check_path(constraints: ConstraintSet, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Postures on the line ``a → b`` that decide its feasibility: an even grid plus the exact
    critical fractions (see :func:`critical_fractions`)."""
    s = np.union1d(np.linspace(0.0, 1.0, CHECK_POINTS), critical_fractions(constraints, a, b))
    return a[None, :] + s[:, None] * (b - a)[None, :]


def _pieces(a: np.ndarray, b: np.ndarray, constraints: ConstraintSet | None, depth: int
            ) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """Split ``a -> b`` into straight feasible pieces; ``(start, end, projected)`` each."""
    if constraints is None:
        return [(a, b, False)]
    path = _check_path(constraints, a, b)
    bad = infeasibility(constraints, path)
    worst = int(np.argmax(bad))
    if bad[worst] <= FEASIBLE_TOL_DEG:
        return [(a, b, False)]
    via = np.asarray(constraints.apply(path[worst:worst + 1])[0], dtype=float)[0]
    no_progress = min(np.max(np.abs(via - a)), np.max(np.abs(via - b))) < 1e-3
    if depth <= 0 or no_progress:
        return [(a, b, True)]
    return _pieces(a, via, constraints, depth - 1) + _pieces(via, b, constraints, depth - 1)


def _path_rate(a: np.ndarray, b: np.ndarray, projected: bool, constraints: ConstraintSet | None) -> np.ndarray:
    """Max |dθ/ds| per joint along the piece (exact for a line, finite differences if projected)."""
    if not projected or constraints is None:
        return np.abs(b - a)
    path = np.asarray(constraints.apply(_line(a, b, 4 * CHECK_POINTS))[0], dtype=float)
    return np.max(np.abs(np.diff(path, axis=0)), axis=0) * (4 * CHECK_POINTS - 1)


def plan_transition(start: Sequence[float] | np.ndarray, end: Sequence[float] | np.ndarray,
                    max_speed_dps: Sequence[float] | np.ndarray, constraints: ConstraintSet | None,
                    settings: TransitionSettings | None = None) -> Transition:
    """Plan a smooth, feasible, speed-limited transition from posture ``start`` to ``end`` (θ, deg).

    Raises ``TooFast`` if ``settings.duration`` is shorter than the hand's max joint speeds allow.
    """
    settings = settings or TransitionSettings()
    a = np.asarray(start, dtype=float).copy()
    b = np.asarray(end, dtype=float).copy()
    vmax = np.asarray(max_speed_dps, dtype=float)
    pieces = _pieces(a, b, constraints, MAX_VIA_DEPTH)
    rates = [_path_rate(p, q, proj, constraints) for p, q, proj in pieces]
    scaling = settings.scaling
    fastest = [speed_limited_duration(r, vmax, scaling, 1.0) for r in rates]
    if settings.duration is not None:
        needed = sum(fastest)
        if settings.duration + 1e-9 < needed:
            worst = int(np.argmax(np.max(np.stack(rates) / vmax, axis=0)))
            raise TooFast(f"a {settings.duration:g} s transition is too fast for this hand "
                          f"(joint {worst} would exceed its max speed); it needs at least {needed:.3g} s")
        # Share the fixed duration among the pieces in proportion to what each needs at full speed.
        durations = ([settings.duration * f / needed for f in fastest] if needed > 0.0
                     else [settings.duration / len(pieces)] * len(pieces))
    else:
        durations = [max(MIN_DURATION_S, f / settings.speed) for f in fastest]
    moves = tuple(Move(p, q, d, scaling, proj, constraints if proj else None)
                  for (p, q, proj), d in zip(pieces, durations, strict=False))
    starts: list[float] = []
    t = 0.0
    for m in moves:
        starts.append(t)
        t += m.duration
    return Transition(moves, tuple(starts), t)
