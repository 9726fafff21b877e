"""Finding each tendon servo's zero and limits on the hand itself (`handctl calibrate`).

Automatic (ORCA's approach, adapted to a spring-return tendon hand): one servo at a time, the
others limp, the servo runs in current-based position mode (Dynamixel) or position mode with a
torque limit (Feetech) and reels its tendon in slowly until the joints it crosses sit on their
flexion hard stops and it stalls. It then stops pushing (goal = present), and the position is read
again once the tendon has relaxed: that is the flexion stop. A stall far short of the travel the
routing predicts is no proof of a hard stop (the joint springs may simply balance the force limit),
so every stall is checked with the next force level: if it moves the servo no further, that was
the stop; if the top level still stalls short of the routing's travel, the joint is reported as
blocked. No stall within the whole
expected travel (plus slack allowance) means the tendon is slack, broken or off its pulley.
From the stop and the routing: ``zero = stop − ticks(Σ r·θmax)``, the extension limit
``zero + ticks(Σ r·θmin)`` minus a margin, and the flexion limit at the stop itself.

Manual (servos without current control): torque off; the user turns each pulley by hand — all
tendons just taut with the hand open (zero), then each one to its flexion stop — and presses Enter.

Long routines report through a ``CalibrationReporter`` (a terminal, a GUI or a test can drive it).

Stopping: ``check_stop`` is called before and after every pause (a stop signal raises there, never
in the middle of a write), and the switch into current-based position mode and the restore at the
end run with the stop signals blocked (``controller.play.ending.critical``), in a ``finally`` that a
second signal cannot skip. ``restored`` / ``restore_problem`` say afterwards whether every servo was
read back limp and in position mode.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from controller.bus.base import Bus, BusError, PortVanished, ServoState, Unsupported
from controller.bus.tables import OperatingMode
from controller.play.ending import critical
from controller.transmission.calibration_file import Calibration, ServoCalibration
from controller.transmission.mapping import ServoSpec, TendonMapping


@dataclass(frozen=True)
class CalEvent:
    kind: str                   # servo | progress | found | problem | note | done
    message: str
    servo_id: int | None = None
    fraction: float | None = None   # progress of the current servo, 0..1


class CalibrationReporter(Protocol):
    def event(self, event: CalEvent) -> None: ...

    def prompt(self, message: str) -> str:
        """Show ``message`` and wait for the user (Enter returns ''); manual mode only."""


@dataclass
class AutoOptions:
    speed_ticks_s: float = 300.0            # reel-in speed ("slowly": ~0.46 rad/s of shaft)
    return_speed_ticks_s: float = 1500.0    # paying out, unloaded
    force_levels_n: tuple[float, ...] = (8.0, 12.0, 18.0, 26.0, 36.0)   # tendon tension limits (N), tried in turn
    max_force_fraction: float = 0.9         # never above this share of the servo's stall torque
    sample_s: float = 0.01                  # one goal step and one read per sample
    stall_lag_ticks: int = 30               # goal ahead of present by this much ...
    stall_samples: int = 6                  # ... for this many samples, with no progress → stalled
    confirm_fraction: float = 0.03          # a stop is confirmed when the next force level moves it less than this
    early_fraction: float = 0.8             # a stall at the top force level counts only past this share of the travel
    slack_allowance: float = 0.5            # extra travel (share of the full range) before "no stop found"
    settle_s: float = 0.2                   # after releasing the push, before re-reading the stop
    margin_ticks: int = 20                  # extension-side margin beyond the routing's θmin
    read_attempts: int = 3


@dataclass
class ServoOutcome:
    servo_id: int
    channel: str
    ok: bool
    message: str
    calibration: ServoCalibration | None = None
    measured: dict[str, float] = field(default_factory=dict)
    bus_fault: bool = False      # failed on the bus, not on the hand


def limits_from_stop(direction: int, stop_ticks: int, reel_min: float, reel_max: float,
                     margin_ticks: int) -> ServoCalibration:
    """Zero and limits from the measured flexion stop and the routing's reel-in ticks from the open
    hand to the joints' extension (``reel_min``, negative) and flexion (``reel_max``) limits."""
    zero = stop_ticks - direction * reel_max
    ext = zero + direction * (reel_min - margin_ticks)
    lo, hi = sorted((round(ext), stop_ticks))
    return ServoCalibration(round(zero), lo, hi)


class _Travel:
    """Per servo, the routing's reel-in ticks from the open hand to the extension and flexion limits."""

    def __init__(self, mapping: TendonMapping, theta_min_deg: Sequence[float], theta_max_deg: Sequence[float]) -> None:
        at_min = mapping.reel_in_ticks([float(x) for x in theta_min_deg])
        at_max = mapping.reel_in_ticks([float(x) for x in theta_max_deg])
        self.ext = dict(zip(mapping.ids, at_min, strict=False))
        self.flex = dict(zip(mapping.ids, at_max, strict=False))


@dataclass(frozen=True)
class _StopSearch:
    """One servo's reel-in to its flexion stop: where it started, the routing's travel and the force levels."""

    spec: ServoSpec
    start: int                   # position when torque went on
    flex: float                  # routing's reel-in ticks from the open hand to flexion
    full: float                  # ... from extension to flexion
    limit_travel: float          # no stall within this: the tendon is slack, broken or off its pulley
    confirm: float               # the next level moving a stall less than this confirms the stop
    levels: tuple[float, ...]    # force levels as fractions of the stall torque


@dataclass(frozen=True)
class _Stopped:
    """The reel-in reached the stop; ``candidate``: the lower-force stall it confirmed (position, level)."""

    candidate: tuple[int, int] | None


class BusSession:
    """What every automatic calibrator shares: paced pauses that take stop signals, the switch into a
    force-limited mode, and putting every servo back (limp, position mode, full force, read back)."""

    def __init__(self, bus: Bus, mapping: TendonMapping, reporter: CalibrationReporter,
                 sleep: Callable[[float], None] = time.sleep,
                 check_stop: Callable[[], None] | None = None) -> None:
        self.bus = bus
        self.mapping = mapping
        self.reporter = reporter
        check = check_stop or (lambda: None)

        def paced(seconds: float) -> None:   # every pause is a place to stop (never mid-write)
            check()
            sleep(seconds)
            check()

        self.sleep = paced
        self.restored = False                # every servo read back limp and in position mode
        self.restore_problem: str | None = None

    def _read_states(self, ids: Sequence[int], attempts: int, pause_s: float) -> dict[int, ServoState]:
        """The servos' states, a lost or corrupt reply asked for again (``attempts`` tries in all, a
        single lost reply must not spoil a calibration); a vanished port is not asked again."""
        for attempt in range(attempts):
            try:
                return self.bus.read_states(list(ids))
            except PortVanished:
                raise
            except BusError:
                if attempt + 1 == attempts:
                    raise
                self.sleep(pause_s)
        raise AssertionError("unreachable")

    def _full_force(self, ids: Sequence[int]) -> None:
        """The force limit play expects, after the calibration."""
        self.bus.set_torque_limit({sid: 1.0 for sid in ids})

    # -- setup and teardown --------------------------------------------------------------------------
    def _force_mode(self, ids: Sequence[int], mode: OperatingMode) -> bool:
        """Current-based position where the servos have it; else position mode with a torque limit."""
        try:
            self.bus.set_operating_mode(ids, mode)
            return True
        except Unsupported as err:
            self.reporter.event(CalEvent("note", f"no current-based position mode ({err}); using position mode "
                                                  f"with a torque limit"))
            return False

    def _restore(self, ids: Sequence[int], mode_set: bool, position_mode: OperatingMode) -> None:
        """Every servo limp, back in position mode with its full force limit, then read back."""
        everyone = list(self.mapping.ids)
        try:
            self.bus.set_torque(everyone, False)
            if mode_set:
                self.bus.set_operating_mode(ids, position_mode)
            self._full_force(ids)
            self.restore_problem = self._check_restored(everyone, ids if mode_set else [], position_mode)
        except PortVanished:
            self.restore_problem = "could not restore position mode / full torque: the port vanished"
            self.restored = False
            return      # the caller says it, once
        except BusError as err:
            self.restore_problem = f"could not restore position mode / full torque: {err}"
            self._restore_each(ids if mode_set else [], position_mode)
        self.restored = self.restore_problem is None
        if self.restore_problem is not None:
            self.reporter.event(CalEvent("problem", self.restore_problem))

    def _restore_each(self, ids: Sequence[int], position_mode: OperatingMode) -> None:
        """After a failed restore: each servo on its own, so one off the bus does not keep the others
        torqued or in current-based mode."""
        for sid in self.mapping.ids:
            try:
                self.bus.set_torque([sid], False)
                if sid in ids:
                    self.bus.set_operating_mode([sid], position_mode)
                    self._full_force([sid])
            except PortVanished:
                return
            except BusError:
                continue   # this servo is not answering: the next one

    def _check_restored(self, everyone: list[int], ids: Sequence[int], position_mode: OperatingMode) -> str | None:
        """None if every servo reads back limp and every switched one in position mode."""
        torqued = [sid for sid, on in self.bus.torque_enabled(everyone).items() if on]
        if torqued:
            return f"servo {', '.join(map(str, torqued))} still torqued after the calibration"
        read = getattr(self.bus, "read_register", None)
        models = getattr(self.bus, "models", None)
        if read is None or not isinstance(models, dict):
            return None
        from controller.bus.tables import Reg

        wrong = []
        for sid in ids:
            code = models[sid].table.operating_modes.get(position_mode)
            if code is not None and read(sid, Reg.OPERATING_MODE) != code:
                wrong.append(sid)
        if wrong:
            return f"servo {', '.join(map(str, wrong))} not back in position mode after the calibration"
        return None

    def _limp(self, sid: int) -> None:
        try:
            self.bus.set_torque([sid], False)
        except PortVanished:
            return          # the vanished port is reported once, by the caller
        except BusError as err:
            self.reporter.event(CalEvent("note", f"servo {sid}: torque off failed: {err}", sid))


class AutoCalibrator(BusSession):
    """Drives each servo to its flexion stop under a force limit (see the module docstring)."""

    def __init__(self, bus: Bus, mapping: TendonMapping, theta_min_deg: Sequence[float],
                 theta_max_deg: Sequence[float], reporter: CalibrationReporter,
                 options: AutoOptions | None = None, sleep: Callable[[float], None] = time.sleep,
                 clock: Callable[[], float] = time.monotonic,
                 check_stop: Callable[[], None] | None = None) -> None:
        super().__init__(bus, mapping, reporter, sleep, check_stop)
        self.travel = _Travel(mapping, theta_min_deg, theta_max_deg)
        self.options = options or AutoOptions()
        self.clock = clock

    def run(self, ids: Sequence[int] | None = None) -> list[ServoOutcome]:
        ids = list(ids) if ids is not None else list(self.mapping.ids)
        specs = {s.id: s for s in self.mapping.specs}
        self.restored, self.restore_problem = False, None
        outcomes: list[ServoOutcome] = []
        mode_set = False
        try:
            with critical():   # the mode switch is whole or not begun; the finally restores it either way
                self.bus.set_torque(list(self.mapping.ids), False)   # every servo limp: one tendon at a time
                mode_set = True   # (set_operating_mode may have switched some servos before failing)
                mode_set = self._force_mode(ids, OperatingMode.CURRENT_POSITION)
            for n, sid in enumerate(ids, start=1):
                spec = specs[sid]
                self.reporter.event(CalEvent("servo", f"servo {sid} ({spec.channel}) [{n}/{len(ids)}]: "
                                                      f"reeling in to the flexion stop", sid, 0.0))
                try:
                    outcome = self._one(spec)
                except PortVanished:
                    raise           # nothing more can reach any servo: stop the whole run
                except BusError as err:
                    outcome = ServoOutcome(sid, spec.channel, False, f"bus error: {err}")
                finally:
                    self._limp(sid)
                self.reporter.event(CalEvent("found" if outcome.ok else "problem", outcome.message, sid, 1.0))
                outcomes.append(outcome)
        finally:
            with critical():   # a second signal cannot cut the restore short
                self._restore(ids, mode_set, OperatingMode.POSITION)
        return outcomes

    # -- one servo ---------------------------------------------------------------------------------------
    def _one(self, spec: ServoSpec) -> ServoOutcome:
        search = self._start_search(spec)
        found = self._find_stop(search)
        if isinstance(found, ServoOutcome):
            return found
        return self._measure_stop(search, found.candidate)

    def _start_search(self, spec: ServoSpec) -> _StopSearch:
        """The servo's travel from the routing and its force levels; then torque on at the lowest
        level, holding where it stands."""
        o = self.options
        sid = spec.id
        flex = self.travel.flex[sid]
        full = flex - self.travel.ext[sid]
        levels = self._force_fractions(spec)
        start = self._state(sid).position
        self.bus.set_torque_limit({sid: levels[0]})
        self.bus.write_goals({sid: start})
        self.bus.set_torque([sid], True)
        return _StopSearch(spec, start, flex, full, full * (1.0 + o.slack_allowance),
                           max(15.0, o.confirm_fraction * flex), tuple(levels))

    def _find_stop(self, s: _StopSearch) -> ServoOutcome | _Stopped:
        """Reel in; each stall is tried again with the next force level until more force moves it no
        further (the stop). A failure is its outcome, the servo already paid out to its start."""
        o, sid, d = self.options, s.spec.id, s.spec.direction
        level = 0
        candidate: tuple[int, int] | None = None    # (position, level) of a stall to confirm with more force
        goal = float(s.start)
        while True:
            present = self._reel_in(s.spec, s.start, goal, s.limit_travel, s.flex)
            if present is None:
                self._return(sid, s.start)
                return ServoOutcome(sid, s.spec.channel, False,
                                    f"servo {sid} ({s.spec.channel}): no hard stop within {s.limit_travel:.0f} ticks "
                                    f"(the routing expects {s.full:.0f} from extension to flexion): tendon slack, "
                                    f"broken or off its pulley", measured={"start": s.start})
            moved = (present - s.start) * d
            if candidate is not None and (present - candidate[0]) * d < s.confirm:
                return _Stopped(candidate)   # more force moved it no further: a hard stop, not a spring balance
            if level + 1 >= len(s.levels):
                if moved >= o.early_fraction * s.flex:
                    self.reporter.event(CalEvent("note", f"servo {sid}: stalled at {moved:.0f} of {s.flex:.0f} "
                                                          f"ticks at the highest force level; taking it as the stop",
                                                 sid))
                    return _Stopped(candidate)
                return self._blocked(s, moved, present)
            candidate = (present, level)
            level += 1
            self.reporter.event(CalEvent("note", f"servo {sid}: stalled at {moved:.0f} of {s.flex:.0f} ticks; "
                                                  f"checking with {o.force_levels_n[level]:g} N", sid))
            self.bus.set_torque_limit({sid: s.levels[level]})
            goal = float(present)

    def _blocked(self, s: _StopSearch, moved: float, present: int) -> ServoOutcome:
        """A stall short of the routing's travel even at the top force level: paid out, reported."""
        sid = s.spec.id
        self._return(sid, s.start)
        return ServoOutcome(sid, s.spec.channel, False,
                            f"servo {sid} ({s.spec.channel}): stalled after {moved:.0f} ticks, "
                            f"{100 * moved / s.flex:.0f}% of the {s.flex:.0f} the routing expects, even at "
                            f"{self.options.force_levels_n[len(s.levels) - 1]:g} N: blocked joint, wrong routing or "
                            f"springs stronger than the force limit", measured={"start": s.start, "stall": present})

    def _measure_stop(self, s: _StopSearch, candidate: tuple[int, int] | None) -> ServoOutcome:
        """On the stop: read it pushed (this force) and released (the lower force, goal back at the stop),
        and extrapolate to a relaxed tendon: the difference is tendon stretch, not joint travel."""
        o, sid, d, flex = self.options, s.spec.id, s.spec.direction, s.flex
        pushed = self._read_settled(sid)
        if candidate is not None:
            self.bus.set_torque_limit({sid: s.levels[candidate[1]]})
            self.bus.write_goals({sid: candidate[0]})
        else:
            self.bus.write_goals({sid: pushed[0]})
        released = self._read_settled(sid)
        stop = self._relaxed(pushed, released, s.levels[0], max(s.confirm, 0.1 * flex))
        cal = limits_from_stop(d, stop, self.travel.ext[sid], flex, o.margin_ticks)
        self._return(sid, cal.zero_ticks)
        travel = (stop - s.start) * d
        return ServoOutcome(sid, s.spec.channel, True,
                            f"servo {sid} ({s.spec.channel}): flexion stop at {stop} (pushed {pushed[0]}, released "
                            f"{released[0]}), zero {cal.zero_ticks}, limits {cal.min_ticks}..{cal.max_ticks}",
                            cal, {"start": s.start, "pushed": pushed[0], "released": released[0], "stop": stop,
                                  "travel": travel, "expected_flex": flex})

    def _state(self, sid: int) -> ServoState:
        """One servo's state, retried a few times (``_read_states``)."""
        return self._read_states([sid], self.options.read_attempts, self.options.sample_s)[sid]

    def _force_fractions(self, spec: ServoSpec) -> list[float]:
        """The tension levels as fractions of this servo's stall torque (its model's table)."""
        from controller.bus.tables import default_registry

        stall_nm = default_registry().model(spec.model).info.stall_torque_nm   # UserError if unknown
        if not stall_nm:
            raise Unsupported(f"servo {spec.id}: no stall torque known for model {spec.model}; "
                              f"use --manual", spec.id)
        out = []
        for tension in self.options.force_levels_n:
            fraction = tension * spec.pulley_radius_mm / 1000.0 / stall_nm
            if fraction > self.options.max_force_fraction:
                break
            out.append(round(fraction, 3))
        if not out:
            raise Unsupported(f"servo {spec.id}: even {self.options.force_levels_n[0]:g} N needs more than "
                              f"{self.options.max_force_fraction:.0%} of its stall torque", spec.id)
        return out

    def _reel_in(self, spec: ServoSpec, start: int, goal: float, limit_travel: float, flex: float) -> int | None:
        """Advance the goal slowly until the servo stalls (its position) or the travel runs out (None)."""
        o = self.options
        sid, d = spec.id, spec.direction
        step = o.speed_ticks_s * o.sample_s
        history: list[int] = []
        while True:
            goal += d * step
            if (goal - start) * d > limit_travel:
                return None
            self.bus.write_goals({sid: round(goal)})
            self.sleep(o.sample_s)
            present = self._state(sid).position
            history.append(present)
            self.reporter.event(CalEvent("progress", f"servo {sid}: {abs(present - start)} ticks", sid,
                                         min(1.0, abs(present - start) / max(flex, 1.0))))
            if self._stalled(goal, present, history, d):
                return present

    def _read_settled(self, sid: int) -> tuple[int, float]:
        """(position, |load|) once the servo has settled."""
        self.sleep(self.options.settle_s)
        state = self._state(sid)
        return state.position, abs(state.load or 0.0)

    @staticmethod
    def _relaxed(pushed: tuple[int, float], released: tuple[int, float], just_taut: float, bound: float) -> int:
        """The stop with a just-taut tendon (load ``just_taut``), on the straight line through the
        (position, load) readings pushed and released: the difference between them is tendon stretch."""
        (p1, l1), (p0, l0) = pushed, released
        if l1 - l0 < 0.02 or l0 <= just_taut:
            return p0
        relaxed = p0 - (p1 - p0) / (l1 - l0) * (l0 - just_taut)
        if abs(relaxed - p0) > bound:   # implausible stretch (noisy loads): keep the released reading
            return p0
        return round(relaxed)

    def _stalled(self, goal: float, present: int, history: list[int], d: int) -> bool:
        o = self.options
        if (goal - present) * d < o.stall_lag_ticks or len(history) < o.stall_samples:
            return False
        recent = history[-o.stall_samples:]
        return (recent[-1] - recent[0]) * d < 3

    def _return(self, sid: int, target: int) -> None:
        """Pay the tendon back out to ``target`` at the return speed, then go limp."""
        o = self.options
        present = self._state(sid).position
        steps = max(1, math.ceil(abs(present - target) / (o.return_speed_ticks_s * o.sample_s)))
        for k in range(1, steps + 1):
            self.bus.write_goals({sid: round(present + (target - present) * k / steps)})
            self.sleep(o.sample_s)


class ManualCalibrator:
    """Torque off; the user sets each position by turning pulleys by hand and confirms with Enter."""

    def __init__(self, bus: Bus, mapping: TendonMapping, theta_min_deg: Sequence[float],
                 theta_max_deg: Sequence[float], reporter: CalibrationReporter, margin_ticks: int = 20) -> None:
        self.bus = bus
        self.mapping = mapping
        self.travel = _Travel(mapping, theta_min_deg, theta_max_deg)
        self.reporter = reporter
        self.margin_ticks = margin_ticks

    def run(self, ids: Sequence[int] | None = None) -> list[ServoOutcome]:
        ids = list(ids) if ids is not None else list(self.mapping.ids)
        specs = {s.id: s for s in self.mapping.specs}
        self.bus.set_torque(list(self.mapping.ids), False)
        self.reporter.prompt("Torque is off. Hold the hand open (every joint straight) and turn each pulley by hand "
                             "until its tendon is just taut. Press Enter when done.")
        zeros = {sid: s.position for sid, s in self.bus.read_states(ids).items()}
        outcomes = []
        for sid in ids:
            spec = specs[sid]
            answer = self.reporter.prompt(f"Servo {sid} ({spec.channel}): turn its pulley until the joints its "
                                          f"tendon crosses reach their flexion stops, then press Enter "
                                          f"(s + Enter: skip this servo).")
            if answer.strip().lower().startswith("s"):
                outcomes.append(ServoOutcome(sid, spec.channel, False, f"servo {sid} ({spec.channel}): skipped"))
                continue
            stop = self.bus.read_states([sid])[sid].position
            outcomes.append(self._judge(spec, zeros[sid], stop))
            self.reporter.event(CalEvent("found" if outcomes[-1].ok else "problem", outcomes[-1].message, sid, 1.0))
        return outcomes

    def _judge(self, spec: ServoSpec, zero: int, stop: int) -> ServoOutcome:
        d = spec.direction
        flex = self.travel.flex[spec.id]
        measured = (stop - zero) * d
        if measured < 0.5 * flex or measured > 1.5 * flex:
            return ServoOutcome(spec.id, spec.channel, False,
                                f"servo {spec.id} ({spec.channel}): the flexion stop is {measured:.0f} ticks from the "
                                f"open hand but the routing expects {flex:.0f}: check the tendon and its routing",
                                measured={"zero": zero, "stop": stop})
        ext = zero + d * (self.travel.ext[spec.id] - self.margin_ticks)
        lo, hi = sorted((round(ext), stop))
        cal = ServoCalibration(zero, lo, hi)
        note = "" if abs(measured - flex) <= 0.15 * flex else f" (travel {measured:.0f}, routing expects {flex:.0f})"
        return ServoOutcome(spec.id, spec.channel, True,
                            f"servo {spec.id} ({spec.channel}): zero {zero}, limits {lo}..{hi}{note}", cal,
                            {"zero": zero, "stop": stop})


def merged_calibration(old: Calibration | None, outcomes: Sequence[ServoOutcome], method: str,
                       hand_name: str | None) -> tuple[Calibration | None, list[int]]:
    """The new file's content: measured servos replace old entries; failed ones keep the old values.

    Returns (calibration or None if a failed servo has no old entry to keep, ids that kept old values).
    """
    servos = dict(old.servos) if old is not None else {}
    kept: list[int] = []
    for o in outcomes:
        if o.ok and o.calibration is not None:
            servos[o.servo_id] = o.calibration
        elif o.servo_id in servos:
            kept.append(o.servo_id)
        else:
            return None, kept
    return Calibration(servos, method=method, hand=hand_name), kept
