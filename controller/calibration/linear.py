"""Calibrating 1:1 (linear, ORCA-style) servos on the hand: `handctl calibrate` on an ORCA hand.

ORCA's routine (orca-core 0.12.0, docs/hands.md), step by step: the hand config's
``calibration_sequence`` lists groups of joints (ORCA's: each thumb joint alone, then the four
abductions, the four MCPs, the four PIPs, the wrist). Every servo is limp and in current-based
position mode; a group's servos get the calibration current and torque, and are driven together,
first to their flex stops, then to their extend stops: each sample puts the goal ``step`` ahead of
the present position, and a servo is at its stop when its last ``num_stable`` positions lie within
``threshold`` of the first of them. Its torque is then released for a moment and the relaxed
position read: that is the limit (the tendon's stretch under the push is not joint travel). From
the two limits: ``ratio = (hi − lo) / (rom_hi − rom_lo)`` motor radians per joint degree, and the
calibration entry (``linear_entry``). The group goes back to 0° and limp. A servo that finds no stop
within ``travel_bound`` × its nominal ``travel_deg`` (two turns without one) is abandoned: its
tendon is slack, broken or off its spool.

Stopping, the mode switch and the restore are ``BusSession``'s (procedure.py): every ending leaves
every servo limp, in the mode play runs it in (extended position on Dynamixel X, so no switch to
position mode restarts its turn count), with its goal current back at its current limit.
"""
from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from controller.bus.base import BusError, PortVanished
from controller.bus.serialbus import SdkBus
from controller.bus.tables import OperatingMode
from controller.calibration.procedure import BusSession, CalEvent, ServoOutcome
from controller.config.calibration import CalibrationGroup
from controller.config.servos import ServoSpec
from controller.play.ending import critical
from controller.play.frame import multi_turn_ids, range_problem
from controller.transmission.calibration_file import linear_entry


class Drive(enum.Enum):
    FLEX = "flex"
    EXTEND = "extend"


@dataclass
class LinearOptions:
    current_ma: float = 300.0        # ORCA's default calibration current (Dynamixel)
    step_rad: float = 0.15           # ORCA's calibration_step_size: the goal this far ahead of present
    sample_s: float = 0.01           # one goal write and one read per sample
    num_stable: int = 10             # ORCA's calibration_num_stable
    threshold_rad: float = 0.01      # ORCA's calibration_threshold
    release_s: float = 0.05          # torque off this long before the relaxed position is read
    travel_bound: float = 1.5        # no stop within this many nominal travels: never stalls
    turns_bound: float = 2.0         # without a nominal travel: this many turns (ORCA's slack check)
    min_travel_rad: float = 0.05     # ORCA's MIN_MOTOR_TRAVEL_RAD: a shorter span is no measurement
    travel_margin: float = 0.25      # measured travel off the nominal by more than this: said
    return_s: float = 1.0            # at most this long back to 0° after a group
    read_attempts: int = 3           # tries of a state read before its bus error counts


def calibration_groups(sequence: Sequence[CalibrationGroup], specs: Sequence[ServoSpec],
                       ids: Sequence[int]) -> list[list[ServoSpec]]:
    """The hand config's ``calibration_sequence`` (groups of channels, checked by the config) as groups
    of the selected servos; servos it does not name follow, one group each, in the config's order."""
    by_channel = {s.channel: s for s in specs}
    wanted = set(ids)
    groups: list[list[ServoSpec]] = []
    named: set[int] = set()
    for group in sequence:
        members = [by_channel[c] for c in group.channels]
        named.update(s.id for s in members)
        members = [s for s in members if s.id in wanted]
        if members:
            groups.append(members)
    groups += [[s] for s in specs if s.id in wanted and s.id not in named]
    return groups


class LinearCalibrator(BusSession):
    """ORCA's hard-stop calibration of 1:1 servos, group by group (module docstring)."""

    options: LinearOptions
    pwm_ids: frozenset[int] = frozenset()   # servos without current control, limited by PWM (set per run)
    frame_ids: frozenset[int] = frozenset()  # servos whose turn bring-up finds again (controller/play/frame.py)

    def run_groups(self, groups: Sequence[Sequence[ServoSpec]], options: LinearOptions | None = None) -> list[ServoOutcome]:
        self.options = options or LinearOptions()
        ids = [s.id for g in groups for s in g]
        self.frame_ids = frozenset(multi_turn_ids([s for g in groups for s in g], self.bus))
        self.restored, self.restore_problem = False, None
        outcomes: list[ServoOutcome] = []
        mode_set = False
        try:
            with critical():   # the mode switch is whole or not begun; the finally restores it either way
                self.bus.set_torque(list(self.mapping.ids), False)
                mode_set = True
                self._set_modes(ids)
            for n, group in enumerate(groups, start=1):
                names = ", ".join(f"{s.id} ({s.channel})" for s in group)
                self.reporter.event(CalEvent("servo", f"group {n}/{len(groups)}: servo {names}: to the flex, "
                                                      f"then the extend stops", group[0].id, 0.0))
                try:
                    found = self._group(group)
                except PortVanished:
                    raise
                except BusError as err:
                    found = [ServoOutcome(s.id, s.channel, False, f"servo {s.id} ({s.channel}): bus error: {err}",
                                          bus_fault=True) for s in group]
                finally:
                    for s in group:
                        self._limp(s.id)
                for o in found:
                    self.reporter.event(CalEvent("found" if o.ok else "problem", o.message, o.servo_id, 1.0))
                outcomes += found
        finally:
            with critical():
                self._restore(ids, mode_set, self._play_mode([s for g in groups for s in g]))
        return outcomes

    def _play_mode(self, specs: Sequence[ServoSpec]) -> OperatingMode:
        """The mode play runs these servos in (extended position for 1:1 Dynamixel servos,
        controller/play/frame.py), so the next bring-up has no mode to switch: a switch to position
        mode would restart the turn count."""
        extended = set(multi_turn_ids(specs, self.bus))
        everyone = all(s.id in extended for s in specs)
        return OperatingMode.EXTENDED_POSITION if specs and everyone else OperatingMode.POSITION

    def _set_modes(self, ids: Sequence[int]) -> None:
        """Current-based position mode; a servo without current control (ORCA's XC430 wrist) goes to
        extended position mode, as ORCA puts its wrist, its force limited by its PWM Limit instead."""
        models = self.bus.models if isinstance(self.bus, SdkBus) else {}
        self.pwm_ids = frozenset(sid for sid in ids if sid in models
                                 and not models[sid].supports(OperatingMode.CURRENT_POSITION))
        current = [sid for sid in ids if sid not in self.pwm_ids]
        if current:
            self.bus.set_operating_mode(current, OperatingMode.CURRENT_POSITION)
        if self.pwm_ids:
            pwm = sorted(self.pwm_ids)
            self.bus.set_operating_mode(pwm, OperatingMode.EXTENDED_POSITION)
            self.reporter.event(CalEvent("note", f"servo {', '.join(map(str, pwm))}: no current control; extended "
                                                  f"position mode, the force limited by the PWM Limit"))

    def _force_limit(self, ids: Sequence[int]) -> None:
        """The calibration current; for a PWM-limited servo the same share of its stall torque."""
        from controller.bus.tables import default_registry

        current = {sid: self.options.current_ma for sid in ids if sid not in self.pwm_ids}
        if current:
            self.bus.set_goal_current(current)
        specs = {s.id: s for s in self.mapping.specs}
        shares = {}
        for sid in ids:
            if sid in self.pwm_ids:
                stall = default_registry().model(specs[sid].model).info.stall_current_ma or self.options.current_ma
                shares[sid] = min(1.0, self.options.current_ma / stall)
        if shares:
            self.bus.set_torque_limit(shares)     # PWM Limit, EEPROM: the group is limp here

    def _full_force(self, ids: Sequence[int]) -> None:
        """Goal current back at each servo's current limit (where play's start-up check wants it);
        a PWM-limited servo's PWM Limit back at 100 %."""
        from controller.bus.tables import Reg

        bus = self.bus
        pwm = [sid for sid in ids if sid in self.pwm_ids]
        if pwm:
            bus.set_torque_limit({sid: 1.0 for sid in pwm})
        limits = {}
        if isinstance(bus, SdkBus):      # a bus without registers has no limit to read
            for sid in ids:
                model = bus.models.get(sid)
                if model is not None and model.table.has(Reg.CURRENT_LIMIT):
                    limits[sid] = bus.read_register(sid, Reg.CURRENT_LIMIT) * (model.info.current_unit_ma or 1.0)
        if limits:
            self.bus.set_goal_current(limits)

    # -- one group -------------------------------------------------------------------------------------
    def _group(self, group: Sequence[ServoSpec]) -> list[ServoOutcome]:
        ids = [s.id for s in group]
        self._force_limit(ids)
        start = self._positions(ids)
        self.bus.write_goals(start)
        self.bus.set_torque(ids, True)
        stops: dict[int, dict[Drive, int]] = {sid: {} for sid in ids}
        problems: dict[int, str] = {}
        for drive in Drive:
            active = [s for s in group if s.id not in problems]
            for sid, found in self._drive(active, drive).items():
                if isinstance(found, str):
                    problems[sid] = found
                else:
                    stops[sid][drive] = found
        outcomes = [self._outcome(s, stops[s.id], problems.get(s.id)) for s in group]
        self._to_zero([out for out in outcomes if out.ok])
        return outcomes

    def _bound_ticks(self, spec: ServoSpec) -> float:
        o = self.options
        travel = math.radians(spec.travel_deg) * o.travel_bound if spec.travel_deg else 2 * math.pi * o.turns_bound
        return travel * spec.ticks_per_rev / (2 * math.pi)

    def _drive(self, group: Sequence[ServoSpec], drive: Drive) -> dict[int, int | str]:
        """Drive the servos toward one stop together; per servo its relaxed stop or why none was found."""
        o = self.options
        sign = {s.id: (1 if drive is Drive.FLEX else -1) * (-1 if s.inverted else 1) for s in group}
        ticks = {s.id: s.ticks_per_rev / (2 * math.pi) for s in group}
        start = self._positions(list(sign))
        history: dict[int, list[int]] = {sid: [] for sid in sign}
        out: dict[int, int | str] = {}
        active = set(sign)
        while active:
            present = self._positions(sorted(active))
            for spec in group:
                sid = spec.id
                if sid not in active:
                    continue
                h = history[sid]
                h.append(present[sid])
                recent = h[-o.num_stable:]
                if len(recent) == o.num_stable and all(abs(p - recent[0]) <= o.threshold_rad * ticks[sid]
                                                       for p in recent):
                    out[sid] = present[sid]
                elif abs(present[sid] - start[sid]) > self._bound_ticks(spec):
                    out[sid] = (f"servo {sid} ({spec.channel}): no {drive.value} stop within "
                                f"{abs(present[sid] - start[sid])} ticks (the bound: {self._bound_what(spec)}): "
                                f"tendon slack, broken or off its spool")
                    self._limp(sid)
            active -= set(out)
            if active:
                self.bus.write_goals({sid: round(present[sid] + sign[sid] * o.step_rad * ticks[sid])
                                      for sid in sorted(active)})
                self.sleep(o.sample_s)
        return self._released({sid: p for sid, p in out.items() if isinstance(p, int)}) | \
            {sid: p for sid, p in out.items() if isinstance(p, str)}

    def _bound_what(self, spec: ServoSpec) -> str:
        o = self.options
        if spec.travel_deg:
            return f"{o.travel_bound:g} x its {spec.travel_deg:g} deg travel"
        return f"{o.turns_bound:g} turns"

    def _released(self, stalled: dict[int, int]) -> dict[int, int | str]:
        """Torque off a moment, read the relaxed positions (the limits), then hold them again."""
        if not stalled:
            return {}
        ids = sorted(stalled)
        self.bus.set_torque(ids, False)
        self.sleep(self.options.release_s)
        relaxed = self._positions(ids)
        self.bus.write_goals(relaxed)
        self.bus.set_torque(ids, True)
        return dict(relaxed)

    def _outcome(self, spec: ServoSpec, stops: dict[Drive, int], problem: str | None) -> ServoOutcome:
        o = self.options
        sid = spec.id
        if problem is not None:
            return ServoOutcome(sid, spec.channel, False, problem)
        lo, hi = sorted((stops[Drive.FLEX], stops[Drive.EXTEND]))
        scale = 2 * math.pi / spec.ticks_per_rev
        span = (hi - lo) * scale
        measured = {"flex": float(stops[Drive.FLEX]), "extend": float(stops[Drive.EXTEND])}
        if span < o.min_travel_rad:
            return ServoOutcome(sid, spec.channel, False,
                                f"servo {sid} ({spec.channel}): its stops are {hi - lo} ticks apart, less than "
                                f"{o.min_travel_rad:g} rad: the joint did not move (blocked, or no tendon)", None,
                                measured)
        if sid in self.frame_ids:
            wide = range_problem(lo, hi, spec.ticks_per_rev)
            if wide:   # bring-up could not tell this servo's turn after a power cycle
                return ServoOutcome(sid, spec.channel, False, f"servo {sid} ({spec.channel}): stops {lo}..{hi}: "
                                    f"{wide}; check the horn and the tendon, then calibrate again", None, measured)
        rom = spec.range_deg
        ratio = span / (rom[1] - rom[0])
        cal = linear_entry(lo * scale, hi * scale, ratio, rom, spec.inverted, scale)
        travel = math.degrees(span)
        note = ""
        if spec.travel_deg and abs(travel - spec.travel_deg) > o.travel_margin * spec.travel_deg:
            note = f" (the config's nominal travel is {spec.travel_deg:g} deg: check the tendon)"
        return ServoOutcome(sid, spec.channel, True,
                            f"servo {sid} ({spec.channel}): stops {lo}..{hi}, travel {travel:.1f} deg, ratio "
                            f"{ratio:.6f} rad/deg, zero {cal.zero_ticks}{note}", cal, measured)

    def _to_zero(self, done: Sequence[ServoOutcome]) -> None:
        """The calibrated joints back to 0° (ORCA does the same), within ``return_s``."""
        goals = {o.servo_id: o.calibration.zero_ticks for o in done if o.calibration is not None}
        if not goals:
            return
        self.bus.write_goals(goals)
        waited = 0.0
        while waited < self.options.return_s:
            self.sleep(self.options.sample_s)
            waited += self.options.sample_s
            present = self._positions(sorted(goals))
            if all(abs(present[sid] - g) <= 3 for sid, g in goals.items()):
                return

    def _positions(self, ids: Sequence[int]) -> dict[int, int]:
        """Present positions, a lost reply asked for again (``_read_states``)."""
        states = self._read_states(ids, self.options.read_attempts, self.options.sample_s)
        return {sid: st.position for sid, st in states.items()}
