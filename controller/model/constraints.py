"""Joint-angle constraints: static limits and coupling bounds, applied to desired angles θ*.

The constraint set (docs/design.md §2, paper §3.1, §3.3):

* static limits ``θ_min ≤ θ_j ≤ θ_max`` per joint (eq. (1) plus the config's extension range);
* coupling bounds ``lo(θ_o) ≤ θ_j ≤ hi(θ_o)``: piecewise-linear tables of another joint's angle
  (intra-finger limits such as index.mcp by index.pip, inter-finger promotion/inhibition such as
  index.mcp by middle.mcp).

``apply`` turns desired angles θ* into feasible ones. The result is the unique fixed point

    θ_j = clamp(θ*_j, L_j(θ), H_j(θ))   for every joint j,

where L_j / H_j are the largest lower / smallest upper bound on j at posture θ ("block" semantics:
each joint gets as close to its target as the *actual* angles of the joints it depends on allow).
It is computed by Gauss-Seidel sweeps over the joints in channel order (only joints that read a
joint that changed are evaluated again) until nothing is left to evaluate or no joint moves by more
than 1e-12°; after the 2nd and 4th sweeps every mutually bound pair is solved exactly on its current
linear pieces, which saves the geometric tail of the sweeps around such loops. The loader guarantees
this is well defined and unique: every joint's bounds leave it room
for every posture (checked exactly, tables being piecewise linear), and the dependency graph is a
contraction: the product of the steepest slopes around every cycle (index → middle → index, ...)
is at most ``MAX_CYCLE_GAIN`` < 1, which makes the map a contraction in a weighted max-norm, so the
fixed point exists, is unique and is Lipschitz in θ* (``lipschitz_bound``), and any sweep order
converges to it (Bertsekas & Tsitsiklis, asynchronous iterations of max-norm contractions).

Hence: the output satisfies every constraint; a feasible input is returned unchanged (the first
sweep changes nothing); it is deterministic and idempotent (the output is feasible, to the 1e-12°
the solve stops at); and it is continuous. ``apply`` (numpy, (N, 15)) and ``apply_tick`` (plain
floats, one posture) do the same arithmetic in the same order and return the same bits.

``mode: drag`` on a coupling: before the block solve, when the target θ*_j violates the coupling
at the other joint's target θ*_o, the other joint's target is moved just far enough that θ*_j
becomes allowed (an enslaved neighbour is dragged along) — up to the end of its static range; the
block solve then resolves whatever remains. Drag steps run once each, in config order, on the
targets. Drag needs a table that is strictly monotone over the other joint's range (so the inverse
is continuous); a feasible input is still returned unchanged.

``active``: constraint c is reported active at a posture when it moved a joint away from its
target: a static limit when θ*_j was beyond it and θ_j sits on it, a coupling when θ_j sits on its
bound (within ``ACTIVE_TOL``) short of the target, or when its drag step moved the other joint.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from controller.config.couplings import MODES
from controller.errors import UserError
from controller.model import tickcode
from controller.model.pwlinear import PiecewiseLinear
from controller.names import CHANNELS

MAX_CYCLE_GAIN = 0.9       # product of the steepest slopes around any dependency cycle (< 1 needed)
ACTIVE_TOL = 1e-9          # degrees: a joint this close to a bound it was pushed onto counts as on it
_CONVERGED = 1e-13         # degrees: the sweep cap is sized to reach this from the worst start
_SETTLED = 1e-12           # degrees: a sweep that moves no joint more than this ends the solve
_PAIR_STEP_AFTER = (1, 3)  # sweeps (0-based) after which 2-cycles are solved exactly on their pieces


@dataclass(frozen=True)
class CouplingSpec:
    """One coupling entry of a hand config: ``lo(θ_by) ≤ θ_joint ≤ hi(θ_by)``."""

    joint: str
    by: str
    lo: PiecewiseLinear | None
    hi: PiecewiseLinear | None
    mode: str = "block"
    name: str = ""
    line: int | None = None

    def display_name(self) -> str:
        if self.name:
            return self.name
        if self.lo is not None and self.hi is not None:
            return f"g({self.by})<={self.joint}<=f({self.by})"
        if self.hi is not None:
            return f"{self.joint}<=f({self.by})"
        return f"{self.joint}>=g({self.by})"


@dataclass(frozen=True)
class _Bound:
    """One side of a coupling as the solver sees it: a bound on ``joint`` that depends on ``other``."""

    joint: int
    other: int
    upper: bool
    table: PiecewiseLinear
    constraint: int          # index into Constraints.names
    cheap: float             # hi: the table's minimum over other's range (below it never binds); lo: maximum


@dataclass(frozen=True)
class _Drag:
    joint: int
    other: int
    upper: bool
    table: PiecewiseLinear
    inverse: PiecewiseLinear
    raise_other: bool
    constraint: int


class Constraints:
    """Static limits and coupling bounds; ``apply`` (vectorized) and ``apply_tick`` (scalar)."""

    def __init__(self, theta_min_deg: Sequence[float], theta_max_deg: Sequence[float],
                 couplings: Sequence[CouplingSpec] = (), source: str | None = None,
                 channels: Sequence[str] = CHANNELS) -> None:
        self.channels: tuple[str, ...] = tuple(channels)
        self.channel_index: dict[str, int] = {c: i for i, c in enumerate(self.channels)}
        n = len(self.channels)
        if len(theta_min_deg) != n or len(theta_max_deg) != n:
            raise ValueError(f"expected {n} static limits per side")
        self.source = source
        self.theta_min = tuple(float(v) for v in theta_min_deg)
        self.theta_max = tuple(float(v) for v in theta_max_deg)
        for ch, lo, hi in zip(self.channels, self.theta_min, self.theta_max, strict=False):
            if not lo <= hi:
                raise UserError(f"{ch}: static range [{lo:g}, {hi:g}] is empty", source)
        self.couplings: tuple[CouplingSpec, ...] = tuple(couplings)
        names: list[str] = []
        for ch in self.channels:
            names += [f"{ch}>=min", f"{ch}<=max"]
        self._first_coupling = len(names)
        for spec in self.couplings:
            names.append(spec.display_name())
        self.names: tuple[str, ...] = tuple(names)
        self._index = {name: i for i, name in enumerate(names)}

        self._check_names()
        self._bounds = self._make_bounds()
        self._check_room()
        self._drags = self._make_drags()
        self.cycle_gain, weights = self._check_contraction()
        self.lipschitz_bound, self.max_sweeps = self._convergence(weights)
        self._build_tick_plan()
        self._smin_arr = np.array(self.theta_min)
        self._smax_arr = np.array(self.theta_max)

    # ------------------------------------------------------------------ validation at load time
    def _error(self, spec: CouplingSpec, message: str) -> UserError:
        return UserError(f"coupling {spec.display_name()!r}: {message}", self.source, spec.line)

    def _check_names(self) -> None:
        seen: dict[str, CouplingSpec] = {}
        for spec in self.couplings:
            for ch in (spec.joint, spec.by):
                if ch not in self.channel_index:
                    raise self._error(spec, f"unknown joint {ch!r}; expected one of: {', '.join(self.channels)}")
            if spec.joint == spec.by:
                raise self._error(spec, "a joint cannot be bounded by itself")
            if spec.lo is None and spec.hi is None:
                raise self._error(spec, "needs a lo: or hi: table (or both)")
            if spec.mode not in MODES:
                raise self._error(spec, f"mode must be one of {', '.join(MODES)}; got {spec.mode!r}")
            name = spec.display_name()
            if name in seen or name in self.names[: self._first_coupling]:
                raise self._error(spec, "duplicate constraint name; give one of them a distinct name:")
            seen[name] = spec

    def _make_bounds(self) -> list[_Bound]:
        bounds = []
        for k, spec in enumerate(self.couplings):
            j, o = self.channel_index[spec.joint], self.channel_index[spec.by]
            olo, ohi = self.theta_min[o], self.theta_max[o]
            c = self._first_coupling + k
            if spec.lo is not None:
                bounds.append(_Bound(j, o, False, spec.lo, c, spec.lo.max_on(olo, ohi)))
            if spec.hi is not None:
                bounds.append(_Bound(j, o, True, spec.hi, c, spec.hi.min_on(olo, ohi)))
        return bounds

    def _describe(self, b: _Bound) -> str:
        return f"{'hi' if b.upper else 'lo'} of {self.names[b.constraint]!r}"

    def _check_room(self) -> None:
        """Every joint keeps a non-empty range for every posture of the joints its bounds read."""
        for _spec_idx, spec in enumerate(self.couplings):
            if spec.lo is None or spec.hi is None:
                continue
            o = self.channel_index[spec.by]
            for x in sorted(set(spec.lo.knots_on(self.theta_min[o], self.theta_max[o])
                                + spec.hi.knots_on(self.theta_min[o], self.theta_max[o]))):
                if spec.lo(x) > spec.hi(x):
                    raise self._error(spec, f"lo {spec.lo(x):g} exceeds hi {spec.hi(x):g} at {spec.by} = {x:g}")
        by_joint: dict[int, list[_Bound]] = {}
        for b in self._bounds:
            by_joint.setdefault(b.joint, []).append(b)
        for j, bounds in by_joint.items():
            jlo, jhi = self.theta_min[j], self.theta_max[j]
            for b in bounds:
                spec = self.couplings[b.constraint - self._first_coupling]
                olo, ohi = self.theta_min[b.other], self.theta_max[b.other]
                if b.upper and b.table.min_on(olo, ohi) < jlo:
                    x = b.table.argmin_on(olo, ohi)
                    raise self._error(spec, f"hi {b.table(x):g} at {spec.by} = {x:g} is below {self.channels[j]}'s "
                                            f"static minimum {jlo:g}: no room left in the joint's range")
                if not b.upper and b.table.max_on(olo, ohi) > jhi:
                    x = b.table.argmax_on(olo, ohi)
                    raise self._error(spec, f"lo {b.table(x):g} at {spec.by} = {x:g} is above {self.channels[j]}'s "
                                            f"static maximum {jhi:g}: no room left in the joint's range")
            lows = [b for b in bounds if not b.upper]
            highs = [b for b in bounds if b.upper]
            for lb in lows:
                for hb in highs:
                    self._check_pair(j, lb, hb)

    def _check_pair(self, j: int, lb: _Bound, hb: _Bound) -> None:
        """A lo and a hi on the same joint never cross; the error goes to the later of the two entries."""
        lspec = self.couplings[lb.constraint - self._first_coupling]
        hspec = self.couplings[hb.constraint - self._first_coupling]
        later = lspec if lb.constraint > hb.constraint else hspec
        if lb.other == hb.other:
            o = lb.other
            olo, ohi = self.theta_min[o], self.theta_max[o]
            for x in sorted(set(lb.table.knots_on(olo, ohi) + hb.table.knots_on(olo, ohi))):
                if lb.table(x) > hb.table(x):
                    raise self._error(later, f"at {self.channels[o]} = {x:g} the hi {hb.table(x):g} of "
                                             f"{hspec.display_name()!r} is below the lo {lb.table(x):g} of "
                                             f"{lspec.display_name()!r}: {self.channels[j]} would have no feasible angle")
            return
        llo, lhi = self.theta_min[lb.other], self.theta_max[lb.other]
        hlo, hhi = self.theta_min[hb.other], self.theta_max[hb.other]
        if lb.table.max_on(llo, lhi) > hb.table.min_on(hlo, hhi):
            xl, xh = lb.table.argmax_on(llo, lhi), hb.table.argmin_on(hlo, hhi)
            raise self._error(later, f"the hi {hb.table(xh):g} of {hspec.display_name()!r} at {self.channels[hb.other]} "
                                     f"= {xh:g} is below the lo {lb.table(xl):g} of {lspec.display_name()!r} at "
                                     f"{self.channels[lb.other]} = {xl:g}: {self.channels[j]} would have no feasible angle "
                                     f"in that posture")

    def _make_drags(self) -> list[_Drag]:
        drags = []
        for b in self._bounds:
            spec = self.couplings[b.constraint - self._first_coupling]
            if spec.mode != "drag":
                continue
            olo, ohi = self.theta_min[b.other], self.theta_max[b.other]
            direction = b.table.direction_on(olo, ohi)
            if direction == 0:
                raise self._error(spec, f"mode drag needs its {'hi' if b.upper else 'lo'} table to be strictly "
                                        f"increasing or decreasing over {spec.by}'s whole range [{olo:g}, {ohi:g}] "
                                        f"(a flat part or a turn would make the dragged joint jump); extend or "
                                        f"tilt the table, or use mode: block")
            drags.append(_Drag(b.joint, b.other, b.upper, b.table, b.table.inverse_on(olo, ohi),
                               raise_other=(b.upper == (direction > 0)), constraint=b.constraint))
        return drags

    def _check_contraction(self) -> tuple[float, list[float]]:
        """Max cycle gain of the slope graph (max-times algebra) and weights for its max-norm."""
        n = len(self.channels)
        slope = [[0.0] * n for _ in range(n)]
        culprit: dict[tuple[int, int], _Bound] = {}
        for b in self._bounds:
            s = b.table.max_abs_slope_on(self.theta_min[b.other], self.theta_max[b.other])
            if s > slope[b.joint][b.other]:
                slope[b.joint][b.other] = s
                culprit[(b.joint, b.other)] = b
        gain, cycle = _max_cycle_gain(slope)
        if gain > MAX_CYCLE_GAIN:
            parts = [self._describe(culprit[(cycle[i], cycle[(i + 1) % len(cycle)])]) for i in range(len(cycle))]
            first = culprit[(cycle[0], cycle[1 % len(cycle)])]
            spec = self.couplings[first.constraint - self._first_coupling]
            loop = " -> ".join(self.channels[j] for j in [*cycle, cycle[0]])
            raise self._error(spec, f"the coupling loop {loop} has a slope product of {gain:.3g} "
                                    f"({'; '.join(parts)}); it must be at most {MAX_CYCLE_GAIN:g} for the "
                                    f"constraints to have one continuous solution: make a table flatter")
        # weights w with max_o slope[j][o] w_o <= lam w_j: the Kleene star of slope / lam in max-times
        lam = 0.5 * (1.0 + gain)
        w = [1.0] * n
        for _ in range(n):
            w = [max([1.0] + [slope[j][o] / lam * w[o] for o in range(n) if slope[j][o] > 0]) for j in range(n)]
        return gain, w

    def _convergence(self, w: list[float]) -> tuple[float, int]:
        lam = 0.5 * (1.0 + self.cycle_gain)
        ratio = max(w) / min(w)
        block = ratio / (1.0 - lam)
        drag = 1.0
        for d in self._drags:
            drag *= max(1.0, d.inverse.max_abs_slope_on(d.inverse.xs[0], d.inverse.xs[-1]))
        span = max(hi - lo for lo, hi in zip(self.theta_min, self.theta_max, strict=False)) or 1.0
        sweeps = math.ceil(math.log(_CONVERGED / (span * ratio)) / math.log(lam)) + 2
        return block * drag, max(8, sweeps)

    # ------------------------------------------------------------------ solver plans
    def _build_tick_plan(self) -> None:
        n = len(self.channels)
        plan = []
        for j in range(n):
            lows = tuple((b.other, b.table.xs, b.table.ys, b.table.slopes, len(b.table.xs) - 1, b.cheap)
                         for b in self._bounds if b.joint == j and not b.upper)
            highs = tuple((b.other, b.table.xs, b.table.ys, b.table.slopes, len(b.table.xs) - 1, b.cheap)
                          for b in self._bounds if b.joint == j and b.upper)
            if lows or highs:
                plan.append((j, self.theta_min[j], self.theta_max[j], lows, highs))
        self._plan = tuple(plan)
        self._plan_joints = tuple(j for j, *_ in plan)
        self._bounds_of = {j: tuple(b for b in self._bounds if b.joint == j) for j, *_ in plan}
        self._plan_vec = tuple((j, [b for b in self._bounds_of[j] if not b.upper],
                                [b for b in self._bounds_of[j] if b.upper]) for j, *_ in plan)
        # per coupled joint, the targets its bounds can act on: below the largest ``cheap`` of its
        # lows or above the smallest of its highs (elsewhere no bound binds, at any posture)
        self._reach = tuple((max((b.cheap for b in lows), default=-math.inf),
                             min((b.cheap for b in highs), default=math.inf)) for _, lows, highs in self._plan_vec)
        deps = {j: {b.other for b in bs} for j, bs in self._bounds_of.items()}
        self._coupled = frozenset(deps)
        self._dependents = {o: frozenset(j for j in deps if o in deps[j]) for o in range(n)}
        self._pairs = tuple((j, o) for j in sorted(deps) for o in sorted(deps[j])
                            if j < o and j in deps.get(o, set()))
        self._static = tuple(zip(self.theta_min, self.theta_max, strict=False))
        self._static_only = not self._coupled and not self._drags
        # the clamp and the first sweep as straight-line code (controller.model.tickcode): most ticks
        # end there, with no joint moved by a coupling
        self._clamp_settled: Callable[[Sequence[float]], tuple[list[float], int, float]] | None = None
        self._prepared = False            # the loop serves until GENERATE_AFTER calls or prepare_tick
        self._tick_calls = 0

    def prepare_tick(self) -> None:
        """Write the tick path's clamp and first sweep now (``tickcode.GENERATE_AFTER``)."""
        self._clamp_settled = tickcode.clamp_settled_fn(self.theta_min, self.theta_max, [
            tickcode.SweepJoint(j, lo, hi,
                                tuple(tickcode.TableBound(o, xs, ys, sl, cheap) for o, xs, ys, sl, _, cheap in lows),
                                tuple(tickcode.TableBound(o, xs, ys, sl, cheap) for o, xs, ys, sl, _, cheap in highs))
            for j, lo, hi, lows, highs in self._plan])
        self._prepared = True

    # ------------------------------------------------------------------ scalar tick path
    def apply_tick(self, theta: Sequence[float]) -> tuple[list[float], tuple[str, ...]]:
        """One posture (15 degrees) → (feasible posture, names of the active constraints)."""
        if self._drags or not self._prepared:
            if not self._drags:
                self._tick_calls += 1
                if self._tick_calls >= tickcode.GENERATE_AFTER:
                    self.prepare_tick()
            return self.apply_tick_loop(theta)
        # the clamp and the first sweep up to the first joint it moves, as straight-line code; the
        # loop's first sweep goes on after that joint (those before it were evaluated, unmoved)
        assert self._clamp_settled is not None
        want, passed, new = self._clamp_settled(theta)
        if type(theta) is not list:
            theta = list(theta)
        if passed == len(self._plan):                    # no coupling moves a joint: what the loop returns
            return want, (() if want == theta else self._active_tick(theta, want, want, []))
        th = list(want)
        j = self._plan[passed][0]
        old = th[j]
        th[j] = new
        stale = set(self._coupled).difference(self._plan_joints[:passed + 1])
        stale.update(self._dependents[j])
        moved = new - old if new > old else old - new
        rest = self._sweep_tick(want, th, stale, passed + 1)
        self._sweeps(want, th, stale, first=moved if moved > rest else rest)
        if th == theta:
            return th, ()
        return th, self._active_tick(theta, want, th, [])

    def apply_tick_loop(self, theta: Sequence[float]) -> tuple[list[float], tuple[str, ...]]:
        """``apply_tick`` without its straight-line first steps (the reference they follow)."""
        if type(theta) is not list:
            theta = list(theta)
        if len(theta) != len(self._static):
            raise ValueError(f"expected {len(self._static)} angles, got {len(theta)}")
        want = [lo if v < lo else (hi if v > hi else v) for v, lo, hi in zip(theta, self.theta_min, self.theta_max, strict=False)]
        total = sum(want)
        if total != total:
            raise ValueError("theta contains NaN")
        if self._static_only:                            # nothing couples the joints: the clamp is all
            return want, (() if want == theta else self._active_tick(theta, want, want, []))
        drag_active: list[int] = []
        for d in self._drags:
            self._drag_tick(d, want, drag_active)
        th = list(want)
        self._sweeps(want, th, set(self._coupled))
        if not drag_active and th == theta:
            return th, ()
        return th, self._active_tick(theta, want, th, drag_active)

    def _sweeps(self, want: list[float], th: list[float], stale: set[int], first: float | None = None) -> None:
        """Gauss-Seidel sweeps in place until settled (with the 2-cycle steps after the 2nd and 4th);
        ``first``: the first sweep is done already and moved a joint by this much."""
        for sweep in range(self.max_sweeps):
            if sweep == 0 and first is not None:
                if first <= _SETTLED:                    # (stale was not empty: it held the joints after)
                    break
            elif not stale or self._sweep_tick(want, th, stale) <= _SETTLED:
                break
            if sweep in _PAIR_STEP_AFTER and self._pairs:
                self._pair_step_tick(want, th, stale)

    def _sweep_tick(self, want: list[float], th: list[float], stale: set[int], start: int = 0) -> float:
        """One Gauss-Seidel sweep over the coupled joints, in place; returns the largest change.

        Only joints in ``stale`` (some joint they read changed since they were last evaluated) are
        evaluated: the others would compute the same value again, so the result is that of a full
        sweep, without the confirming sweep a full sweep needs.
        """
        bis = bisect_right
        biggest = 0.0
        dependents = self._dependents
        for j, lo, hi, lows, highs in (self._plan[start:] if start else self._plan):
            if j not in stale:
                continue
            stale.discard(j)
            v = want[j]
            for o, xs, ys, sl, last, cheap in lows:
                if v >= cheap:          # the target is above this bound anywhere: it cannot bind
                    continue
                x = th[o]
                k = bis(xs, x) - 1
                y = ys[0] if k < 0 else (ys[last] if k >= last else sl[k] * (x - xs[k]) + ys[k])
                if y > lo:
                    lo = y
            for o, xs, ys, sl, last, cheap in highs:
                if v <= cheap:
                    continue
                x = th[o]
                k = bis(xs, x) - 1
                y = ys[0] if k < 0 else (ys[last] if k >= last else sl[k] * (x - xs[k]) + ys[k])
                if y < hi:
                    hi = y
            new = lo if v < lo else v
            if new > hi:
                new = hi
            old = th[j]
            if new != old:
                th[j] = new
                stale.update(dependents[j])
                delta = new - old if new > old else old - new
                if delta > biggest:
                    biggest = delta
        return biggest

    def _pair_step_tick(self, want: list[float], th: list[float], stale: set[int]) -> None:
        """Jump to the exact solution of every 2-cycle (j bound by o, o bound by j) on its current pieces.

        The sweeps converge geometrically around such a loop (by the product of the two slopes per
        sweep); solving the two linear equations lands on the fixed point at once. Any start point
        converges to the same unique fixed point, so this only saves sweeps; it runs at most twice.
        """
        for j, o in self._pairs:
            sj, rj = self._affine_tick(j, o, want, th)
            so, ro = self._affine_tick(o, j, want, th)
            if sj == 0.0 or so == 0.0:
                continue
            dj = (rj + sj * ro) / (1.0 - sj * so)
            do = ro + so * dj
            x = th[j] + dj
            lo, hi = self._static[j]
            th[j] = lo if x < lo else (hi if x > hi else x)
            x = th[o] + do
            lo, hi = self._static[o]
            th[o] = lo if x < lo else (hi if x > hi else x)
            stale.update((j, o), self._dependents[j], self._dependents[o])

    def _affine_tick(self, j: int, partner: int, want: list[float], th: list[float]) -> tuple[float, float]:
        """Slope of j's next value in the partner's angle, and the step j's next value takes."""
        v = want[j]
        lo, hi = self._static[j]
        lo_b = hi_b = None
        for b in self._bounds_of[j]:
            y = b.table(th[b.other])
            if b.upper:
                if y < hi:
                    hi, hi_b = y, b
            elif y > lo:
                lo, lo_b = y, b
        if v > hi:
            new, bound = hi, hi_b
        elif v < lo:
            new, bound = lo, lo_b
        else:
            return 0.0, v - th[j]
        slope = bound.table.slope_at(th[partner]) if bound is not None and bound.other == partner else 0.0
        return slope, new - th[j]

    def _drag_tick(self, d: _Drag, want: list[float], active: list[int]) -> None:
        v, x = want[d.joint], want[d.other]
        bound = d.table(x)
        if (v > bound) if d.upper else (v < bound):
            target = d.inverse(v)
            if (target > x) if d.raise_other else (target < x):
                want[d.other] = target
                active.append(d.constraint)

    def _active_tick(self, theta: Sequence[float], want: list[float], th: list[float],
                     drag_active: list[int]) -> tuple[str, ...]:
        hit = set(drag_active)
        bounds_of = self._bounds_of
        for j, (t, v, w) in enumerate(zip(th, theta, want, strict=False)):
            if t == v and t == w:
                continue                                 # untouched joint: nothing acted on it
            lo, hi = self._static[j]
            if v > hi and t >= hi:
                hit.add(2 * j + 1)
            elif v < lo and t <= lo:
                hit.add(2 * j)
            if w == t:
                continue
            for b in bounds_of.get(j, ()):
                if b.upper:
                    if w > t and t >= b.table(th[b.other]) - ACTIVE_TOL:
                        hit.add(b.constraint)
                elif w < t and t <= b.table(th[b.other]) + ACTIVE_TOL:
                    hit.add(b.constraint)
        return tuple(self.names[i] for i in sorted(hit))

    # ------------------------------------------------------------------ vectorized path
    def apply(self, theta: np.ndarray | Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
        """Postures (N, 15) degrees → (feasible postures (N, 15), active (N, len(names)) bool).

        Row by row the same arithmetic as ``apply_tick``, so the two paths agree bit for bit.
        """
        arr = np.asarray(theta, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != len(self.channels):
            raise ValueError(f"expected an array of shape (N, {len(self.channels)}), got {arr.shape}")
        th, active = self.apply_rows(np.ascontiguousarray(arr.T))
        return np.ascontiguousarray(th.T), active

    def apply_rows(self, orig: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``apply`` on postures laid out as rows, one per joint: (15, N) → ((15, N), (N, len(names)))."""
        if orig.ndim != 2 or orig.shape[0] != len(self.channels):
            raise ValueError(f"expected an array of shape ({len(self.channels)}, N), got {orig.shape}")
        if np.isnan(orig).any():
            raise ValueError("theta contains NaN")
        th = np.empty(orig.shape)
        active = np.empty((orig.shape[1], len(self.names)), dtype=bool)
        self.apply_rows_into(orig, th, active, np.empty(orig.shape))
        return th, active

    def apply_rows_into(self, orig: np.ndarray, th: np.ndarray, active: np.ndarray, want: np.ndarray) -> None:
        """``apply_rows`` of float rows ``orig`` (15, N) that hold no NaN (kinematics' output), which it only
        reads, into ``th`` (15, N) and ``active`` (N, len(names)), with ``want`` (15, N) to compute in:
        the render hands the same arrays to every block. The same values as ``apply_rows``."""
        if orig.shape[1] == 0:
            return
        # each joint's extremes (one read-only pass) say whether the clamp to the static ranges has
        # anything to do (a -0.0 on a bound of 0 aside, which the clamp may turn into +0.0) and which
        # joints' static limits can be active
        lo, hi = np.minimum.reduce(orig, axis=1), np.maximum.reduce(orig, axis=1)
        smin = self._smin_arr
        if not self._drags and bool(np.all((lo > smin) | ((lo == smin) & (smin != 0.0)))) \
                and bool(np.all(hi <= self._smax_arr)):
            want = orig                                  # only read from here on
        else:
            np.clip(orig, smin[:, None], self._smax_arr[:, None], out=want)
        active[...] = False
        for d in self._drags:
            self._drag_many(d, want, active)
        np.copyto(th, want)
        rows = np.arange(orig.shape[1])
        for sweep in range(self.max_sweeps):
            change = self._first_sweep_many(want, th) if sweep == 0 else self._sweep_many(want, th, rows)
            rows = rows[change > _SETTLED]
            if rows.size == 0:
                break
            if sweep in _PAIR_STEP_AFTER and self._pairs:
                self._pair_step_many(want, th, rows)
        self._active_many(orig, want, th, active, lo, hi)

    def _first_sweep_many(self, want: np.ndarray, th: np.ndarray) -> np.ndarray:
        """The first sweep over every posture (``th`` equal to ``want``), evaluating each joint's
        bounds only on the postures whose target they can reach (``_reach``, the tick path's
        ``cheap`` test): elsewhere the joint keeps its target, as the full formula would give."""
        change = np.zeros(th.shape[1])
        for (j, lows, highs), (below, above) in zip(self._plan_vec, self._reach, strict=True):
            w = want[j]
            idx = np.flatnonzero((w < below) | (w > above))
            if idx.size == 0:
                continue
            lo: np.ndarray | float = self.theta_min[j]
            hi: np.ndarray | float = self.theta_max[j]
            for b in lows:
                lo = np.maximum(lo, b.table.many(th[b.other, idx]))
            for b in highs:
                hi = np.minimum(hi, b.table.many(th[b.other, idx]))
            old = th[j, idx]
            new = np.minimum(np.maximum(w[idx], lo), hi)
            change[idx] = np.maximum(change[idx], np.abs(new - old))
            th[j, idx] = new
        return change

    def _sweep_many(self, want: np.ndarray, th: np.ndarray, rows: np.ndarray) -> np.ndarray:
        whole = rows.size == th.shape[1]
        sub = th if whole else th[:, rows]
        wsub = want if whole else want[:, rows]
        change = np.zeros(rows.size)
        for j, lows, highs in self._plan_vec:
            lo: np.ndarray | float = self.theta_min[j]
            hi: np.ndarray | float = self.theta_max[j]
            for b in lows:
                lo = np.maximum(lo, b.table.many(sub[b.other]))
            for b in highs:
                hi = np.minimum(hi, b.table.many(sub[b.other]))
            new = np.minimum(np.maximum(wsub[j], lo), hi)
            np.maximum(change, np.abs(new - sub[j]), out=change)
            sub[j] = new
        if not whole:
            th[:, rows] = sub
        return change

    def _pair_step_many(self, want: np.ndarray, th: np.ndarray, rows: np.ndarray) -> None:
        for j, o in self._pairs:
            sj, rj = self._affine_many(j, o, want, th, rows)
            so, ro = self._affine_many(o, j, want, th, rows)
            both = (sj != 0.0) & (so != 0.0)
            if not both.any():
                continue
            r = rows[both]
            sj, rj, so, ro = sj[both], rj[both], so[both], ro[both]
            dj = (rj + sj * ro) / (1.0 - sj * so)
            do = ro + so * dj
            th[j, r] = np.clip(th[j, r] + dj, self.theta_min[j], self.theta_max[j])
            th[o, r] = np.clip(th[o, r] + do, self.theta_min[o], self.theta_max[o])

    def _affine_many(self, j: int, partner: int, want: np.ndarray, th: np.ndarray,
                     rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = want[j, rows]
        lo = np.full(rows.size, self.theta_min[j])
        hi = np.full(rows.size, self.theta_max[j])
        lo_slope = np.zeros(rows.size)
        hi_slope = np.zeros(rows.size)
        for b in self._bounds_of[j]:
            x = th[b.other, rows]
            y = b.table.many(x)
            s = b.table.slopes_at(x) if b.other == partner else 0.0
            if b.upper:
                m = y < hi
                hi = np.where(m, y, hi)
                hi_slope = np.where(m, s, hi_slope)
            else:
                m = y > lo
                lo = np.where(m, y, lo)
                lo_slope = np.where(m, s, lo_slope)
        above, below = v > hi, v < lo
        slope = np.where(above, hi_slope, np.where(below, lo_slope, 0.0))
        new = np.where(above, hi, np.where(below, lo, v))
        return slope, new - th[j, rows]

    def _drag_many(self, d: _Drag, want: np.ndarray, active: np.ndarray) -> None:
        v, x = want[d.joint], want[d.other]
        bound = d.table.many(x)
        rows = np.nonzero(v > bound if d.upper else v < bound)[0]
        if rows.size == 0:
            return
        target = d.inverse.many(v[rows])
        old = x[rows]
        new = np.maximum(old, target) if d.raise_other else np.minimum(old, target)
        want[d.other, rows] = new
        active[rows[new != old], d.constraint] = True

    def _active_many(self, orig: np.ndarray, want: np.ndarray, th: np.ndarray, active: np.ndarray,
                     lo: np.ndarray, hi: np.ndarray) -> None:
        # the static limits: only the joints whose extremes (``lo``, ``hi`` of ``orig``) pass one
        for j in np.flatnonzero(hi > self._smax_arr).tolist():
            active[:, 2 * j + 1] |= (orig[j] > self.theta_max[j]) & (th[j] >= self.theta_max[j])
        for j in np.flatnonzero(lo < self._smin_arr).tolist():
            active[:, 2 * j] |= (orig[j] < self.theta_min[j]) & (th[j] <= self.theta_min[j])
        held: dict[tuple[int, bool], np.ndarray] = {}   # postures whose joint a bound held short, per side
        for b in self._bounds:
            key = (b.joint, b.upper)
            moved = held.get(key)
            if moved is None:
                moved = held[key] = np.flatnonzero(want[b.joint] > th[b.joint] if b.upper
                                                   else want[b.joint] < th[b.joint])
            if moved.size == 0:
                continue
            y = b.table.many(th[b.other, moved])
            t = th[b.joint, moved]
            on = t >= y - ACTIVE_TOL if b.upper else t <= y + ACTIVE_TOL
            active[moved[on], b.constraint] = True

    # ------------------------------------------------------------------ checks
    def violations(self, theta: Sequence[float], tol: float = 1e-6) -> list[tuple[str, str, float]]:
        """(constraint name, joint, amount in degrees) for every constraint a posture breaks by > tol."""
        th = [float(v) for v in theta]
        if len(th) != len(self.channels):
            raise ValueError(f"expected {len(self.channels)} angles, got {len(th)}")
        out = []
        for j, ch in enumerate(self.channels):
            if th[j] < self.theta_min[j] - tol or th[j] != th[j]:
                out.append((self.names[2 * j], ch, self.theta_min[j] - th[j]))
            if th[j] > self.theta_max[j] + tol:
                out.append((self.names[2 * j + 1], ch, th[j] - self.theta_max[j]))
        for b in self._bounds:
            y = b.table(th[b.other])
            amount = th[b.joint] - y if b.upper else y - th[b.joint]
            if amount > tol:
                out.append((self.names[b.constraint], self.channels[b.joint], amount))
        return out

    def is_feasible(self, theta: Sequence[float], tol: float = 1e-9) -> bool:
        return not self.violations(theta, tol)

    def index_of(self, name: str) -> int:
        """Column of constraint ``name`` in ``apply``'s active array."""
        return self._index[name]


def _max_cycle_gain(slope: list[list[float]]) -> tuple[float, list[int]]:
    """The largest product of edge weights around a simple cycle, and that cycle (joint indices).

    The graphs are tiny (15 joints, a few dozen edges), so simple cycles are enumerated directly
    (each found once, from its smallest joint).
    """
    n = len(slope)
    succ = [[o for o in range(n) if slope[j][o] > 0] for j in range(n)]
    best, best_cycle = 0.0, []

    def walk(start: int, node: int, gain: float, path: list[int], seen: set[int]) -> None:
        nonlocal best, best_cycle
        for nxt in succ[node]:
            g = gain * slope[node][nxt]
            if nxt == start:
                if g > best:
                    best, best_cycle = g, list(path)
            elif nxt > start and nxt not in seen:
                seen.add(nxt)
                path.append(nxt)
                walk(start, nxt, g, path, seen)
                path.pop()
                seen.discard(nxt)

    for s in range(n):
        walk(s, s, 1.0, [s], {s})
    return best, best_cycle
