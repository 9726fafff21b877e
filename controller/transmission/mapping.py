"""Servo mapping: joint angles ↔ servo ticks, per servo by its transmission (docs/design.md §3, docs/hands.md).

The servos are the hand config's ``servos:`` section as ``ServoSpec`` (controller/config/servos.py).

Three transmissions (``transmission:`` per servo, default ``tendon``):

* ``tendon`` — the servo reels in one flexor tendon through a pulley (below);
* ``linear`` — 1:1, ORCA style: the servo turns with one joint, ``rad = lo + (θ − θ_lo)·ratio`` or
  ``lo + (θ_hi − θ)·ratio`` when ``inverted``, ``ticks = rad · tpr / 2π``, with ``lo`` the calibrated
  min_ticks in radians and ``ratio`` the calibrated ``ratio_rad_per_deg`` (else max−min over the
  joint's range); ``rounding: toward_zero`` truncates as ORCA's client does;
* ``coupled`` — one servo drives several joints with a fixed distribution ``θ_j = d_j·q``: the goal is
  the least-squares ``q = Σ d_j θ_j / Σ d_j²`` mapped as a linear servo over the first joint's range;
  feedback estimates every joint as ``d_j·q`` and ``unobservable()`` says what that cannot see.

Tendon servos: each servo reels in one flexor tendon. The tendon crosses one or more joints of one finger with a
moment arm r_sj (mm of excursion per rad of flexion), so its excursion from the open hand is
``e_s = Σ_j r_sj θ_j``. The pulley turns that into a shaft angle ``e_s / r_pulley``, and the
calibration into ticks: ``ticks = zero + direction · shaft · ticks_per_rev / 2π``.

Every stage is one forward/inverse object (``RoutingMap``, ``PulleyMap``, ``TickMap``) so the two
directions cannot drift apart; ``TendonMapping`` composes them and folds the constants into one
sparse matrix for the realtime tick (plain floats, no numpy). Feedback goes the other way: present
positions → excursions → joint angles, by forward substitution, because a finger's routing matrix is
lower-triangular (a tendon crosses its own joint and joints proximal to it). Clamping to the
calibrated limits is the last step before the wire (``clamp``).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from controller.config.servos import Rounding, ServoSpec, Transmission
from controller.errors import UserError
from controller.names import CHANNEL_INDEX, CHANNELS
from controller.transmission import tickcode
from controller.transmission.calibration_file import Calibration, ServoCalibration, travel_problem

DEG = math.pi / 180.0


class RoutingMap:
    """θ (deg, channel order) ↔ tendon excursion e (mm, one per servo): ``e_s = Σ_j r_sj θ_j``.

    Feedback solves for each servo's own joint: by forward substitution (proximal first) when every
    tendon crosses only its own joint and proximal joints that have their own servo (lower-triangular:
    the default hand); else by a precomputed inverse of the routing matrix (a differential pair such as
    two flexors that also abduct)."""

    def __init__(self, specs: Sequence[ServoSpec], channels: Sequence[str] = CHANNELS) -> None:
        self.specs = tuple(specs)
        self.channels = tuple(channels)
        index = CHANNEL_INDEX if self.channels == CHANNELS else {c: i for i, c in enumerate(self.channels)}
        self._index = index
        # rows of (channel index, mm per degree)
        self._rows = tuple(tuple((index[j], r * DEG) for j, r in s.routing) for s in self.specs)
        # forward substitution order: proximal joints first
        self._solve_order = tuple(sorted(range(len(self.specs)), key=lambda i: index[self.specs[i].channel]))
        self._own = tuple(index[s.channel] for s in self.specs)
        self._dense = self._dense_inverse()

    def _dense_inverse(self) -> tuple[tuple[tuple[int, ...], tuple[tuple[float, ...], ...]], ...] | None:
        """None when forward substitution is exact; else per coupled group (servo rows, own joints) the
        inverse of its square routing block."""
        own = {j: i for i, j in enumerate(self._own)}
        position = {i: k for k, i in enumerate(self._solve_order)}
        triangular = all(j == self._own[i] or j not in own or position[own[j]] < position[i]
                         for i, row in enumerate(self._rows) for j, _ in row)
        if triangular:
            return None
        import numpy as np

        n = len(self.specs)
        a = np.zeros((n, n))
        for i, row in enumerate(self._rows):
            for j, k in row:
                if j in own:
                    a[i, own[j]] = k
        try:
            inv = np.linalg.inv(a)
        except np.linalg.LinAlgError:
            raise UserError("the servos' routing matrix is singular: two tendons pull the same joints in the same "
                            "proportions, so feedback cannot tell the joints apart") from None
        return ((tuple(range(n)), tuple(tuple(float(x) for x in r) for r in inv)),)

    def forward(self, theta_deg: Sequence[float]) -> list[float]:
        return [sum(k * theta_deg[j] for j, k in row) for row in self._rows]

    def inverse(self, excursion_mm: Sequence[float], known: Sequence[float] | None = None) -> list[float]:
        """Joint angles from excursions; NaN for a channel no servo drives. ``known``: angles of joints
        other servos (linear/coupled) already give, used for the tendons that cross them."""
        theta = list(known) if known is not None else [math.nan] * len(self.channels)
        if self._dense is not None:
            owned = {j: i for i, j in enumerate(self._own)}
            rhs = []
            for i, row in enumerate(self._rows):
                rest = sum(k * theta[j] for j, k in row if j not in owned)
                rhs.append(excursion_mm[i] - rest)
            for rows, inv in self._dense:
                for r in rows:
                    theta[self._own[r]] = sum(c * rhs[q] for c, q in zip(inv[r], rows, strict=False))
            return theta
        for i in self._solve_order:
            own = self._own[i]
            rest = 0.0
            own_k = 0.0
            for j, k in self._rows[i]:
                if j == own:
                    own_k = k
                else:
                    rest += k * theta[j]
            theta[own] = (excursion_mm[i] - rest) / own_k
        return theta


class PulleyMap:
    """Excursion (mm) ↔ shaft angle from the open hand (rad): ``shaft = e / r_pulley``."""

    def __init__(self, specs: Sequence[ServoSpec]) -> None:
        self._radius = tuple(s.pulley_radius_mm for s in specs)

    def forward(self, excursion_mm: Sequence[float]) -> list[float]:
        return [e / r for e, r in zip(excursion_mm, self._radius, strict=False)]

    def inverse(self, shaft_rad: Sequence[float]) -> list[float]:
        return [a * r for a, r in zip(shaft_rad, self._radius, strict=False)]


class TickMap:
    """Shaft angle (rad) ↔ ticks (float, unrounded): ``ticks = zero + direction · shaft · tpr / 2π``."""

    def __init__(self, specs: Sequence[ServoSpec], calibration: Calibration) -> None:
        self._zero = tuple(float(calibration.servos[s.id].zero_ticks) for s in specs)
        self._scale = tuple(s.direction * s.ticks_per_rev / (2.0 * math.pi) for s in specs)

    def forward(self, shaft_rad: Sequence[float]) -> list[float]:
        return [z + k * a for a, z, k in zip(shaft_rad, self._zero, self._scale, strict=False)]

    def inverse(self, ticks: Sequence[float]) -> list[float]:
        return [(t - z) / k for t, z, k in zip(ticks, self._zero, self._scale, strict=False)]


@dataclass(frozen=True)
class LinearServo:
    """A linear or coupled servo's constants (ORCA's arithmetic, in its order)."""

    coeffs: tuple[tuple[int, float], ...]   # q = Σ c_j θ_j (linear: ((own, 1.0),), q = θ exactly)
    dist: tuple[tuple[int, float], ...]     # θ_j = d_j q (feedback)
    q_lo: float
    q_hi: float
    inverted: bool
    lo_rad: float
    ratio: float                            # motor rad per degree of q
    scale: float                            # rad per tick (2π / tpr)
    truncate: bool

    def q(self, theta_deg: Sequence[float]) -> float:
        if len(self.coeffs) == 1:
            return theta_deg[self.coeffs[0][0]]
        return sum(c * theta_deg[j] for j, c in self.coeffs)

    def ticks_float(self, theta_deg: Sequence[float]) -> float:
        q = self.q(theta_deg)
        d = ((self.q_hi - q) if self.inverted else (q - self.q_lo)) * self.ratio
        return (self.lo_rad + d) / self.scale

    def goal(self, theta_deg: Sequence[float]) -> int:
        x = self.ticks_float(theta_deg)
        return int(x) if self.truncate else round(x)

    def q_from_ticks(self, ticks: float) -> float:
        d = (ticks * self.scale - self.lo_rad) / self.ratio
        return self.q_hi - d if self.inverted else self.q_lo + d


class TendonMapping:
    """θ (deg) → goal ticks per servo and present ticks → estimated θ, for one hand and calibration.

    Tendon servos use the folded routing-pulley-tick constants; linear and coupled servos
    ``LinearServo`` (module docstring). The name stays from when every servo was a tendon servo."""

    def __init__(self, specs: Sequence[ServoSpec], calibration: Calibration,
                 channels: Sequence[str] = CHANNELS) -> None:
        missing = [s.id for s in specs if s.id not in calibration.servos]
        if missing:
            raise UserError(f"calibration has no entry for servo(s) {', '.join(map(str, missing))}; "
                            f"run `handctl calibrate` or add them", calibration.source)
        for s in specs:       # limits a bad file made too wide to bound anything
            problem = travel_problem(calibration.servos[s.id], s.ticks_per_rev)
            if problem:
                raise UserError(f"servo {s.id}: {problem}", calibration.source, calibration.lines.get(s.id))
        self.specs = tuple(specs)
        self.channels = tuple(channels)
        index = CHANNEL_INDEX if self.channels == CHANNELS else {c: i for i, c in enumerate(self.channels)}
        self._cindex = index
        self.ids = tuple(s.id for s in self.specs)
        self.calibration = calibration
        tendon = [s for s in self.specs if s.transmission is Transmission.TENDON]
        self._tendon_pos = tuple(i for i, s in enumerate(self.specs) if s.transmission is Transmission.TENDON)
        self.all_tendon = len(tendon) == len(self.specs)
        self.routing = RoutingMap(tendon, self.channels)
        self.pulley = PulleyMap(tendon)
        self.ticks = TickMap(tendon, calibration)
        cals: list[ServoCalibration] = [calibration.servos[i] for i in self.ids]
        self.min_ticks = tuple(c.min_ticks for c in cals)
        self.max_ticks = tuple(c.max_ticks for c in cals)
        self.zero_ticks = tuple(c.zero_ticks for c in cals)
        # Folded forward constants: ticks_s = zero_s + Σ_j K_sj θ_j (θ in degrees); () for linear servos.
        self._rows = tuple(
            tuple((index[j], r * DEG / s.pulley_radius_mm * s.direction * s.ticks_per_rev / (2 * math.pi))
                  for j, r in s.routing) if s.transmission is Transmission.TENDON else ()
            for s in self.specs)
        self._zero_f = tuple(float(z) for z in self.zero_ticks)
        self._index = {sid: i for i, sid in enumerate(self.ids)}
        self._linear: tuple[LinearServo | None, ...] = tuple(
            None if s.transmission is Transmission.TENDON else self._make_linear(s, c)
            for s, c in zip(self.specs, cals, strict=False))
        # one entry per servo for the tick path: tendon rows or ORCA's arithmetic
        self._plan = tuple((z, row, lin) for z, row, lin in zip(self._zero_f, self._rows, self._linear, strict=False))
        # every servo 1:1 (ORCA): one comprehension with LinearServo's arithmetic inlined
        # ((q_hi − θ)·r for an inverted servo is (θ − q_hi)·(−r) to the bit: one form for both)
        self._fast = None
        self._fast_truncates = False          # every 1:1 servo truncates (ORCA's client): no rounding choice
        if all(lin is not None and len(lin.coeffs) == 1 for lin in self._linear):
            self._fast = tuple((lin.coeffs[0][0], lin.q_hi if lin.inverted else lin.q_lo,
                                -lin.ratio if lin.inverted else lin.ratio, lin.lo_rad, lin.scale, lin.truncate)
                               for lin in self._linear if lin is not None)
            self._fast_truncates = all(lin.truncate for lin in self._linear if lin is not None)
        # the tick path as straight-line code, servo by servo (controller/transmission/tickcode.py)
        # now, not on first use: a mapping is built to play, and its first goals are a loop tick's
        self._goal_fn = tickcode.goal_ticks_fn(self._goal_plan())
        self._clamp_fn = tickcode.clamp_fn(tuple(zip(self.min_ticks, self.max_ticks, strict=True)))

    def _goal_plan(self) -> list[tickcode.TendonGoal | tickcode.LinearGoal | tickcode.FastGoal]:
        """Each servo's goal arithmetic, as ``goal_ticks_loop`` does it."""
        if self._fast is not None:
            return [tickcode.FastGoal(j, q0, r, lo, sc, tr)
                    for j, q0, r, lo, sc, tr in self._fast]
        return [tickcode.TendonGoal(z, row) if lin is None else
                tickcode.LinearGoal(lin.coeffs, lin.q_lo, lin.q_hi, lin.inverted, lin.lo_rad, lin.ratio, lin.scale,
                                    lin.truncate)
                for z, row, lin in self._plan]

    def _make_linear(self, s: ServoSpec, cal: ServoCalibration) -> LinearServo:
        scale = 2.0 * math.pi / s.ticks_per_rev
        lo_rad = cal.min_rad if cal.min_rad is not None else cal.min_ticks * scale
        q_lo, q_hi = s.range_deg
        if not q_hi > q_lo:
            raise UserError(f"servo {s.id} ({s.channel}): its joint has an empty range, so a linear servo cannot "
                            f"map it", self.calibration.source)
        ratio = cal.ratio_rad_per_deg if cal.ratio_rad_per_deg is not None \
            else (cal.max_ticks * scale - lo_rad) / (q_hi - q_lo)
        dist = tuple((self._cindex[j], d) for j, d in s.routing)
        norm = sum(d * d for _, d in dist)
        coeffs = dist if len(dist) == 1 and dist[0][1] == 1.0 else tuple((j, d / norm) for j, d in dist)
        return LinearServo(coeffs, dist, q_lo, q_hi, s.inverted, lo_rad, ratio, scale,
                           s.rounding is Rounding.TOWARD_ZERO)

    # -- forward: the tick path --------------------------------------------------------------
    def goal_ticks_float(self, theta_deg: Sequence[float]) -> list[float]:
        """Unrounded, unclamped ticks for joint angles (the composition of the maps)."""
        return [lin.ticks_float(theta_deg) if lin is not None else z + sum(k * theta_deg[j] for j, k in row)
                for z, row, lin in self._plan]

    def goal_ticks(self, theta_deg: Sequence[float]) -> list[int]:
        """Rounded ticks in servo order (not yet clamped; see ``clamp``): ``goal_ticks_loop`` as
        straight-line code, the same arithmetic."""
        return self._goal_fn(theta_deg)

    def goal_ticks_loop(self, theta_deg: Sequence[float]) -> list[int]:
        """``goal_ticks`` as loops over the servos (the reference the generated code follows)."""
        if self._fast is not None:
            if self._fast_truncates:
                return [int((lo + (theta_deg[j] - q0) * r) / sc) for j, q0, r, lo, sc, _ in self._fast]
            return [int(x) if tr else round(x) for j, q0, r, lo, sc, tr in self._fast
                    for x in ((lo + (theta_deg[j] - q0) * r) / sc,)]
        out = []
        for z, row, lin in self._plan:
            if lin is not None:
                out.append(lin.goal(theta_deg))
                continue
            acc = z
            for j, k in row:
                acc += k * theta_deg[j]
            out.append(round(acc))
        return out

    def clamp(self, ticks: Sequence[int]) -> tuple[list[int], int]:
        """Ticks forced into the calibrated [min, max] per servo, and how many had to be moved."""
        done = self._clamp_fn(ticks)
        return done if done is not None else self.clamp_loop(ticks)

    def clamp_loop(self, ticks: Sequence[int]) -> tuple[list[int], int]:
        """``clamp`` as a loop (the reference; also for a list of another length)."""
        out = [lo if t < lo else (hi if t > hi else t) for t, lo, hi in zip(ticks, self.min_ticks, self.max_ticks, strict=False)]
        if out == ticks:                      # the common case: every goal inside its limits
            return out, 0
        return out, sum(1 for a, b in zip(out, ticks, strict=False) if a != b)

    def limits(self) -> dict[int, tuple[int, int]]:
        """Each servo's calibrated (min, max) goal ticks, by servo id."""
        return {sid: (self.min_ticks[i], self.max_ticks[i]) for i, sid in enumerate(self.ids)}

    def within_limits(self, servo_id: int, ticks: int) -> bool:
        i = self._index[servo_id]
        return self.min_ticks[i] <= ticks <= self.max_ticks[i]

    # -- inverse: feedback --------------------------------------------------------------------
    def theta_from_ticks(self, ticks: Sequence[float]) -> list[float]:
        """Estimated joint angles (deg, channel order) from present ticks in servo order; NaN for joints
        no servo drives. Coupled servos' joints are estimates (``unobservable``)."""
        if self.all_tendon:
            return self.routing.inverse(self.pulley.inverse(self.ticks.inverse(ticks)))
        theta = [math.nan] * len(self.channels)
        for t, lin in zip(ticks, self._linear, strict=False):
            if lin is not None:
                q = lin.q_from_ticks(t)
                for j, d in lin.dist:
                    theta[j] = q if d == 1.0 else d * q
        if not self._tendon_pos:
            return theta
        tendon_ticks = [ticks[i] for i in self._tendon_pos]
        return self.routing.inverse(self.pulley.inverse(self.ticks.inverse(tendon_ticks)), theta)

    def theta_from_positions(self, positions: Mapping[int, float]) -> list[float]:
        """As ``theta_from_ticks`` from ``{servo id: ticks}``; NaN for joints of servos not in the map."""
        ticks = [positions.get(sid, math.nan) for sid in self.ids]
        return self.theta_from_ticks(ticks)

    def unobservable(self) -> list[str]:
        """What feedback cannot tell: one line per coupled servo."""
        out = []
        for s in self.specs:
            if s.transmission is Transmission.COUPLED:
                rest = ", ".join(f"θ {j} = {d:g}·q" for j, d in s.routing)
                out.append(f"servo {s.id} drives {', '.join(j for j, _ in s.routing)} together: feedback gives one "
                           f"position q and estimates {rest}; how they share it is not measured")
        return out

    def index_of(self, servo_id: int) -> int:
        return self._index[servo_id]

    def reel_in_ticks(self, theta_deg: Sequence[float]) -> list[float]:
        """Ticks each servo turns, in its reel-in sense, to go from the open hand to ``theta_deg``
        (routing and pulley only: needs no calibration, which is what calibration needs)."""
        out = []
        for s in self.specs:
            if s.transmission is Transmission.TENDON:
                e = sum(r * DEG * theta_deg[self._cindex[j]] for j, r in s.routing)
                out.append(e / s.pulley_radius_mm * s.ticks_per_rev / (2.0 * math.pi))
            else:
                out.append(math.nan)    # a linear servo's travel is what calibration measures
        return out

    def mm_per_tick(self, servo_id: int) -> float:
        """Tendon excursion per tick of one servo (linear/coupled: on its nominal spool)."""
        spec = self.specs[self._index[servo_id]]
        return 2.0 * math.pi * spec.pulley_radius_mm / spec.ticks_per_rev

    def channels_of(self, servo_id: int) -> tuple[int, ...]:
        """Channel indices of the joints the servo's tendon crosses (or drives)."""
        return tuple(self._cindex[j] for j, _ in self.specs[self._index[servo_id]].routing)

    def range_problems(self, theta_min_deg: Sequence[float], theta_max_deg: Sequence[float]) -> list[str]:
        """Servos whose calibrated ticks cannot reach the hand's joint range (goals there get clamped)."""
        problems = []
        at_min = self.goal_ticks_float(list(theta_min_deg))
        at_max = self.goal_ticks_float(list(theta_max_deg))
        for i, spec in enumerate(self.specs):
            if spec.transmission is not Transmission.TENDON:
                continue      # mapped over its range by construction
            # excursion is monotone in each joint (positive arms), so the extremes are at the range ends
            lo, hi = sorted((at_min[i], at_max[i]))
            if lo < self.min_ticks[i] - 0.5 or hi > self.max_ticks[i] + 0.5:
                problems.append(f"servo {spec.id} ({spec.channel}): the joint range needs ticks "
                                f"{lo:.0f}..{hi:.0f} but calibration allows {self.min_ticks[i]}..{self.max_ticks[i]}"
                                f"; goals outside are clamped")
        return problems
