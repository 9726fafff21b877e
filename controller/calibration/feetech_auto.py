"""Automatic calibration without a torque limit: HopeJr's SCS0009 (no current sensing, no torque limit
register, no extended mode) and any Feetech hand with 1:1 or coupled servos (`handctl calibrate`).

One servo at a time, every other servo limp. The servo holds its present position, then its goal
moves in small steps (``step_ticks`` per ``sample_s``) toward one end, never more than ``max_lead``
ticks ahead of the present position, so the push a position loop makes of that error stays small.
After every step the position and load are read. An end is:

* a **stop**: the load climbs steeply (``steep_load_per_tick``) and keeps climbing, in single-tick
  steps, up to ``max_load`` (the force bound), or the shaft stops following under load (the goal
  ``max_lead`` ahead for ``stall_samples`` samples with at least ``blocked_load``: a shaft that is
  merely late, a reply that is stale, is no stop). The stop is
  the climb (tendon or link stretch against the stop) extrapolated back to ``taut_load``, a tendon
  just taut, so how hard the servo pushed does not move it. A climb that levels off again was slack
  being taken up, not a stop: the search goes on.
* **slack** (toward extension only): the load falls below ``slack_load`` for ``slack_samples``
  samples: a one-way tendon has gone slack, the joints rest on their extension stops.

As soon as an end is found (or ``max_load`` is read, or the drive's time runs out) the goal is put
back at the stop (or the present position): the servo never pushes above ``max_load`` for longer than
one sample.
A drive is bounded in time (its travel bound at the step speed, plus ``time_margin_s``) and in
travel (the servo's position range; a tendon servo also 1.5 × the travel its routing expects).

What is measured, by transmission (the hand config's ``transmission:``):

* ``linear`` (1:1) and ``coupled`` (one servo, several joints with fixed weights): the flexion and
  the extension end; the two are the servo's limits over the first joint's range, its ratio the
  span over that range (``linear_entry``, as ORCA's routine and the mapping use it).
* ``tendon`` (a flexor of a spring-return finger): the flexion stop; the open hand (zero) is the stop
  less the routing's reel-in to the joints' flexion limits, each joint at the limit its moment arm
  pulls it to (a flexor pair's radial flexor pulls the abduction toward the thumb); the extension
  limit is the routing's, plus a margin.

Every ending leaves every servo limp (``BusSession._restore``); SCS servos have no mode or torque
limit to put back, servos that do (STS) get their full torque limit back.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from controller.bus.base import Bus, BusError, PortVanished
from controller.bus.tables import OperatingMode
from controller.calibration.procedure import BusSession, CalEvent, CalibrationReporter, ServoOutcome
from controller.config.servos import ServoSpec, Transmission
from controller.play.ending import critical
from controller.transmission.calibration_file import ServoCalibration, linear_entry
from controller.transmission.mapping import TendonMapping

DEG = math.pi / 180.0


@dataclass
class StepOptions:
    step_ticks: float = 3.0            # goal step per sample (300 ticks/s at 10 ms)
    sample_s: float = 0.01             # one goal write and one read per sample
    max_lead: int = 12                 # the goal is never further than this ahead of the present position
    max_load: float = 0.6              # force bound: share of rated torque; never pushed above for > 1 sample
    steep_load_per_tick: float = 0.004  # a load rising faster than this per tick of travel: against a stop
    stall_samples: int = 5             # the goal max_lead ahead this many samples ...
    blocked_load: float = 0.3          # ... with at least this load: the shaft is blocked (not merely late)
    taut_load: float = 0.1             # a tendon just taut: the load a stop is extrapolated back to
    slack_load: float = 0.03           # below this the tendon is slack ...
    slack_samples: int = 2             # ... for this many samples
    min_span_ticks: int = 20           # a linear/coupled servo's ends closer than this: it did not move
    travel_bound: float = 1.5          # a tendon servo: no stop within this × its routing's travel
    time_margin_s: float = 2.0         # a drive's time bound: its travel bound at the step speed, plus this
    margin_ticks: int = 20             # tendon servos: the extension limit this far beyond the routing's
    travel_margin: float = 0.25        # a tendon's measured travel off its routing's by more: said
    read_attempts: int = 3

    @property
    def speed_ticks_s(self) -> float:
        return self.step_ticks / self.sample_s


@dataclass(frozen=True)
class _Sample:
    goal: int
    position: int
    load: float          # |load|, share of rated torque (0 where the model reports none)
    has_load: bool = True


@dataclass(frozen=True)
class _End:
    position: int        # the end (stop or slack point), ticks
    how: str             # "stop", "blocked" or "slack"
    peak_load: float


def box_reel_ticks(spec: ServoSpec, lo_deg: dict[str, float], hi_deg: dict[str, float]) -> tuple[float, float]:
    """A tendon servo's reel-in ticks from the open hand, least and most over the joints' ranges: each
    joint at the limit its moment arm lengthens (least) or shortens (most) the tendon by."""
    least = most = 0.0
    for joint, arm in spec.routing:
        a, b = arm * lo_deg[joint] * DEG, arm * hi_deg[joint] * DEG
        least += min(a, b)
        most += max(a, b)
    k = spec.ticks_per_rev / (2 * math.pi) / spec.pulley_radius_mm
    return least * k, most * k


class StepCalibrator(BusSession):
    """The automatic calibration of the module docstring, one servo after the other."""

    options: StepOptions

    def __init__(self, bus: Bus, mapping: TendonMapping, reporter: CalibrationReporter,
                 theta_min_deg: Sequence[float], theta_max_deg: Sequence[float], channels: Sequence[str],
                 options: StepOptions | None = None, check_stop: Callable[[], None] | None = None) -> None:
        super().__init__(bus, mapping, reporter, check_stop=check_stop)
        self.options = options or StepOptions()
        self.lo_deg = dict(zip(channels, (float(x) for x in theta_min_deg), strict=True))
        self.hi_deg = dict(zip(channels, (float(x) for x in theta_max_deg), strict=True))

    def run(self, ids: Sequence[int]) -> list[ServoOutcome]:
        specs = {s.id: s for s in self.mapping.specs}
        self.restored, self.restore_problem = False, None
        outcomes: list[ServoOutcome] = []
        try:
            with critical():
                self.bus.set_torque(list(self.mapping.ids), False)
            for n, sid in enumerate(ids, start=1):
                spec = specs[sid]
                what = ("to its flexion stop" if spec.transmission is Transmission.TENDON
                        else "to its flexion, then its extension end")
                self.reporter.event(CalEvent("servo", f"servo {sid} ({spec.channel}) [{n}/{len(ids)}]: small steps "
                                                      f"{what}", sid, 0.0))
                try:
                    outcome = self._one(spec)
                except PortVanished:
                    raise
                except BusError as err:
                    outcome = ServoOutcome(sid, spec.channel, False, f"servo {sid} ({spec.channel}): bus error: {err}",
                                           bus_fault=True)
                finally:
                    self._limp(sid)
                self.reporter.event(CalEvent("found" if outcome.ok else "problem", outcome.message, sid, 1.0))
                outcomes.append(outcome)
        finally:
            with critical():
                self._restore(list(ids), False, OperatingMode.POSITION)
        return outcomes

    def _full_force(self, ids: Sequence[int]) -> None:
        """Full torque limit back where the model has the register (STS); an SCS has none to restore."""
        from controller.bus.tables import Reg

        models = getattr(self.bus, "models", None)
        with_limit = [sid for sid in ids if isinstance(models, dict) and sid in models
                      and models[sid].table.has(Reg.TORQUE_LIMIT)]
        if with_limit:
            self.bus.set_torque_limit({sid: 1.0 for sid in with_limit})

    # -- one servo -----------------------------------------------------------------------------------
    def _one(self, spec: ServoSpec) -> ServoOutcome:
        sid = spec.id
        start = self._sample(sid, 0)
        self.bus.write_goals({sid: start.position})
        self.bus.set_torque([sid], True)
        flex = self._drive(spec, spec.direction, start.position, toward_extension=False)
        if isinstance(flex, str):
            return ServoOutcome(sid, spec.channel, False, flex, measured={"start": start.position})
        if spec.transmission is Transmission.TENDON:
            return self._tendon_outcome(spec, start.position, flex)
        ext = self._drive(spec, -spec.direction, flex.position, toward_extension=True)
        if isinstance(ext, str):
            return ServoOutcome(sid, spec.channel, False, ext, measured={"start": start.position,
                                                                         "flex": flex.position})
        return self._linear_outcome(spec, flex, ext)

    def _bounds(self, spec: ServoSpec, sign: int, origin: int) -> tuple[int, float]:
        """The farthest goal of a drive (the servo's position range; a tendon: its routing's travel too)
        and its time bound."""
        o = self.options
        lo, hi = _position_range(self.bus, spec)
        far = hi if sign > 0 else lo
        if spec.transmission is Transmission.TENDON:
            least, most = box_reel_ticks(spec, self.lo_deg, self.hi_deg)
            bound = round(origin + sign * o.travel_bound * (most - least))
            far = min(far, bound) if sign > 0 else max(far, bound)
        return far, abs(far - origin) / o.speed_ticks_s + o.time_margin_s

    def _drive(self, spec: ServoSpec, sign: int, origin: int, toward_extension: bool) -> _End | str:
        """Small goal steps toward one end; the end found, or why not (one line)."""
        o, sid = self.options, spec.id
        far, seconds = self._bounds(spec, sign, origin)
        side = "extension" if toward_extension else "flexion"
        deadline = time.monotonic() + seconds
        first = self._sample(sid, origin)
        history: list[_Sample] = [first]
        goal = float(origin)
        lagging = slack = 0
        steep_from: int | None = None      # index in history where the present climb began
        refine = False                     # backed off a climb met in a coarse step: single ticks from here
        while True:
            present = history[-1]
            climbing = steep_from is not None
            step = 1.0 if climbing or refine else o.step_ticks
            nxt = goal + sign * step
            if (nxt - present.position) * sign > o.max_lead:
                nxt = present.position + sign * o.max_lead
            if (nxt - far) * sign > 0:
                self._hold(sid, present.position)
                return (f"servo {sid} ({spec.channel}): no {side} stop before {far} (the end of its search, "
                        f"{abs(far - origin)} ticks from {origin}): the joint's range does not fit the servo's "
                        f"travel (re-mount the horn) or the tendon is slack, broken or off its pulley")
            if (nxt - goal) * sign > 0:
                goal = nxt
            self.bus.write_goals({sid: round(goal)})
            self.sleep(o.sample_s)
            s = self._sample(sid, round(goal))
            history.append(s)
            self.reporter.event(CalEvent("progress", f"servo {sid}: {side} at {s.position}, load {s.load:.2f}", sid,
                                         None))
            if s.load >= o.max_load and (steep_from is not None or s.load > history[0].load):
                if not refine and step > 1.0:     # the whole climb in one coarse step: back off, then
                    refine = True                 # come again a tick at a time to sample it
                    goal = float(history[-2].position)
                    self._hold(sid, history[-2].position)
                    self.sleep(o.sample_s)
                    history.append(self._sample(sid, history[-2].position))
                    steep_from = None
                    continue
                stop = self._stop_at(self._climb(history, sign), o.taut_load)
                self._hold(sid, stop)         # back off to the stop itself: the push ends at once
                return _End(stop, "stop", s.load)
            prev = history[-2]
            moved = (s.position - prev.position) * sign
            rise = s.load - prev.load
            if (moved > 0 and rise / moved >= o.steep_load_per_tick) or (moved <= 0 and rise >= o.steep_load_per_tick):
                if steep_from is None:
                    steep_from = len(history) - 2
            elif steep_from is not None and moved > 0 and rise / moved < 0.25 * o.steep_load_per_tick:
                steep_from = None           # the climb levelled off: slack taken up, not a stop
            behind = (goal - s.position) * sign >= o.max_lead - 0.5
            lagging = lagging + 1 if behind and (s.load >= o.blocked_load or not s.has_load) else 0
            if lagging >= o.stall_samples:
                self._hold(sid, s.position)
                return _End(s.position, "blocked", s.load)
            slack = slack + 1 if toward_extension and s.has_load and s.load < o.slack_load else 0
            if slack >= o.slack_samples:
                self._hold(sid, s.position)
                return _End(history[-1 - o.slack_samples].position, "slack", s.load)
            if time.monotonic() > deadline:
                self._hold(sid, s.position)
                return (f"servo {sid} ({spec.channel}): no {side} stop within {seconds:.1f} s (the drive's time "
                        f"bound): the shaft is not following its goal")

    def _climb(self, history: list[_Sample], sign: int) -> list[_Sample]:
        """The climb that ended the drive, read back from its end: the trailing readings each with more
        load than the one before, at least a quarter of ``steep_load_per_tick`` per tick moved. A reading
        the same as the one before it (a reply from before the servo moved) says nothing: left out."""
        flat = 0.25 * self.options.steep_load_per_tick
        pts = [history[0]]
        for s in history[1:]:
            if (s.position, s.load) != (pts[-1].position, pts[-1].load):
                pts.append(s)
        i = len(pts) - 1
        while i > 0:
            moved = (pts[i].position - pts[i - 1].position) * sign
            if pts[i].load - pts[i - 1].load < flat * max(moved, 1):
                break
            i -= 1
        return pts[i + 1:] or pts[-1:]

    @staticmethod
    def _stop_at(climb: list[_Sample], taut: float) -> int:
        """The stop: the climb against it (position against load, readings where the shaft had reached
        its goal) extrapolated back to ``taut``, the load of a tendon just taut; at most 40 ticks back."""
        fit = [s for s in climb if abs(s.goal - s.position) <= 1] or climb
        first = climb[0].position
        n = len(fit)
        mean_l = sum(s.load for s in fit) / n
        mean_p = sum(s.position for s in fit) / n
        var = sum((s.load - mean_l) ** 2 for s in fit)
        if n < 2 or var <= 1e-12:
            return first              # a stiff link: the first reading against the stop is the stop
        slope = sum((s.load - mean_l) * (s.position - mean_p) for s in fit) / var   # ticks per unit load
        at_taut = mean_p + slope * (taut - mean_l)
        sign = 1 if climb[-1].position >= first else -1
        lo, hi = sorted((first - sign * 40, climb[-1].position))
        return round(min(max(at_taut, lo), hi))

    def _hold(self, sid: int, position: int) -> None:
        self.bus.write_goals({sid: position})

    def _sample(self, sid: int, goal: int) -> _Sample:
        st = self._read_states([sid], self.options.read_attempts, self.options.sample_s)[sid]
        return _Sample(goal, st.position, abs(st.load or 0.0), st.load is not None)

    # -- outcomes ------------------------------------------------------------------------------------
    def _linear_outcome(self, spec: ServoSpec, flex: _End, ext: _End) -> ServoOutcome:
        o, sid = self.options, spec.id
        lo, hi = sorted((flex.position, ext.position))
        measured = {"flex": float(flex.position), "extend": float(ext.position)}
        if hi - lo < o.min_span_ticks:
            return ServoOutcome(sid, spec.channel, False,
                                f"servo {sid} ({spec.channel}): its ends are {hi - lo} ticks apart, fewer than "
                                f"{o.min_span_ticks}: the joint did not move (blocked, or no link)", None, measured)
        scale = 2 * math.pi / spec.ticks_per_rev
        rom = spec.range_deg
        ratio = (hi - lo) * scale / (rom[1] - rom[0])
        cal = linear_entry(lo * scale, hi * scale, ratio, rom, spec.inverted, scale)
        return ServoOutcome(sid, spec.channel, True,
                            f"servo {sid} ({spec.channel}): flexion {flex.how} at {flex.position}, extension "
                            f"{ext.how} at {ext.position}, limits {cal.min_ticks}..{cal.max_ticks}, zero "
                            f"{cal.zero_ticks}", cal, measured)

    def _tendon_outcome(self, spec: ServoSpec, start: int, flex: _End) -> ServoOutcome:
        o, sid, d = self.options, spec.id, spec.direction
        least, most = box_reel_ticks(spec, self.lo_deg, self.hi_deg)
        zero = round(flex.position - d * most)
        ext = round(zero + d * (least - o.margin_ticks))
        lo, hi = sorted((ext, flex.position))
        measured = {"start": float(start), "stop": float(flex.position), "expected_flex": most}
        span_lo, span_hi = _position_range(self.bus, spec)
        if not (span_lo <= lo and hi <= span_hi):
            return ServoOutcome(sid, spec.channel, False,
                                f"servo {sid} ({spec.channel}): flexion stop at {flex.position}, so its range "
                                f"{lo}..{hi} would leave the servo's {span_lo}..{span_hi}: re-mount the horn or "
                                f"check the routing", None, measured)
        self._return(sid, zero)
        cal = ServoCalibration(zero, lo, hi)
        return ServoOutcome(sid, spec.channel, True,
                            f"servo {sid} ({spec.channel}): flexion {flex.how} at {flex.position}, zero {zero} (the "
                            f"routing's {most:.0f} ticks back), limits {lo}..{hi}", cal, measured)

    def _return(self, sid: int, target: int) -> None:
        """Back to ``target`` (the open hand) at twice the step speed, before going limp."""
        o = self.options
        present = self._sample(sid, target).position
        steps = max(1, math.ceil(abs(present - target) / (2 * o.step_ticks)))
        for k in range(1, steps + 1):
            self.bus.write_goals({sid: round(present + (target - present) * k / steps)})
            self.sleep(o.sample_s)


def _position_range(bus: object, spec: ServoSpec) -> tuple[int, int]:
    """The model's Goal Position range (SCS0009: 0..1023)."""
    models = getattr(bus, "models", None)
    if isinstance(models, dict) and spec.id in models:
        lo, hi = models[spec.id].info.position_range
        return int(lo), int(hi)
    from controller.bus.tables import default_registry

    lo, hi = default_registry().model(spec.model).info.position_range
    return int(lo), int(hi)


def uses_step_calibration(specs: Sequence[ServoSpec], protocol: str) -> bool:
    """Whether `handctl calibrate` takes this module's routine: a Feetech hand with a servo that has
    no torque limit register (SCS0009), or with 1:1 or coupled servos."""
    if protocol != "feetech":
        return False
    from controller.bus.tables import Reg, default_registry

    registry = default_registry()
    return any(s.transmission is not Transmission.TENDON or not registry.model(s.model).table.has(Reg.TORQUE_LIMIT)
               for s in specs)
