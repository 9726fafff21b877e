"""The calibration's frame on 1:1 Dynamixel servos, found again at every bring-up (docs/bus.md "Turns").

A 1:1 (linear or coupled) servo turns with its joint, so its calibrated range may lie at negative
ticks, above one turn or across 0/4095. Such a servo runs in extended position mode, where every
goal up to ±256 turns is taken (Position Control Mode refuses a goal outside Min/Max Position Limit).
An X-series servo counts turns only since power-on or a Reboot, so after either its Present
Position can be a whole turn away from the calibration. ``find_frames`` reads each Present
Position, finds the one whole number of turns k that puts it inside the calibrated range widened by
``TURN_MARGIN`` on each side, and adds k turns to the servo's Homing Offset (EEPROM, torque off,
written only when k is not 0) so that Present and Goal Position are the calibration's ticks again.
A position that fits no turn, or a range so wide that a position could fit two, is refused in one
line that says to re-calibrate, before anything is written or moves.

Homing Offset rather than an offset kept in software: the servo then applies it to every path the
loop uses (sync writes, prepared goals, fast sync reads, the goal guard's clamp), so no path can
forget it; it is written only when the turn changed (after a power cycle that moved the count), and
a servo whose turn is right is never written at all.
"""
from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from controller.bus.base import TRANSIENT_ERRORS, Bus, BusError
from controller.bus.serialbus import SdkBus
from controller.bus.tables import OperatingMode, Reg
from controller.config.servos import ServoSpec, Transmission
from controller.errors import UserError

TURN_MARGIN = 1 / 8     # of a turn (45°) beyond each calibrated limit a powered-on shaft may rest
HOMING_LIMIT = 1_044_479   # the X series' Homing Offset range (±255 turns)
_ATTEMPTS = 3
_RECALIBRATE = "re-calibrate it (handctl calibrate)"


@dataclass(frozen=True)
class TurnFit:
    """One servo's frame at bring-up: what it read, the turns added, where it reads now."""

    servo_id: int
    present: int          # Present Position as read
    turns: int            # whole turns added to the Homing Offset (0: already in the calibration's frame)
    position: int         # Present Position now, in the calibration's frame
    homing: int           # the Homing Offset now in effect


def multi_turn_ids(specs: Sequence[ServoSpec], bus: Bus) -> list[int]:
    """The servos that run in extended position mode: 1:1 (linear, coupled) Dynamixel servos whose
    model has that mode and a Homing Offset."""
    if not isinstance(bus, SdkBus):
        return []
    out = []
    for spec in specs:
        model = bus.models.get(spec.id)
        if (spec.transmission is not Transmission.TENDON and model is not None
                and model.supports(OperatingMode.EXTENDED_POSITION) and model.table.has(Reg.HOMING_OFFSET)
                and model.table.operating_modes.get(OperatingMode.EXTENDED_POSITION) is not None):
            out.append(spec.id)
    return out


def play_modes(specs: Sequence[ServoSpec], bus: Bus) -> dict[int, OperatingMode]:
    """The operating mode play expects of each servo: extended position for ``multi_turn_ids``,
    position mode for every other one."""
    extended = set(multi_turn_ids(specs, bus))
    return {s.id: OperatingMode.EXTENDED_POSITION if s.id in extended else OperatingMode.POSITION for s in specs}


def margin_ticks(ticks_per_rev: float) -> int:
    return round(TURN_MARGIN * ticks_per_rev)


def range_problem(lo: int, hi: int, ticks_per_rev: float) -> str | None:
    """Why a calibrated range lets a position fit two turns (wider than one turn less the margins),
    or None."""
    margin = margin_ticks(ticks_per_rev)
    if hi - lo + 2 * margin < ticks_per_rev:
        return None
    return (f"calibrated range {lo}..{hi} ({hi - lo} ticks) is wider than one turn less the margins "
            f"({ticks_per_rev - 2 * margin:g} ticks), so a position could fit two turns")


def turns_that_fit(present: int, lo: int, hi: int, ticks_per_rev: int) -> list[int]:
    """Every k with present + k·turn inside lo − margin .. hi + margin."""
    margin = margin_ticks(ticks_per_rev)
    first = -((present - (lo - margin)) // ticks_per_rev)      # ceil((lo − margin − present) / turn)
    ks = []
    k = first
    while present + k * ticks_per_rev <= hi + margin:
        ks.append(k)
        k += 1
    return ks


def _retried(call: Callable[[], int | None]) -> int | None:
    for attempt in range(_ATTEMPTS):
        try:
            return call()
        except TRANSIENT_ERRORS:
            if attempt + 1 == _ATTEMPTS:
                raise
    raise AssertionError("unreachable")


def _read(bus: SdkBus, sid: int, reg: Reg) -> int:
    value = _retried(lambda: int(bus.read_register(sid, reg)))
    assert value is not None
    return value


def find_frames(bus: Bus, ids: Sequence[int], limits: Mapping[int, tuple[int, int]], write_eeprom: bool = True,
                say: Callable[[str], None] | None = None) -> list[TurnFit]:
    """Put each listed servo's Present Position into its calibrated range ``limits[id]`` (see the
    module docstring). UserError (one line, nothing written) if a servo fits no turn or two, or
    needs an EEPROM write that ``write_eeprom`` forbids; BusError if the servo does not take it."""
    if not isinstance(bus, SdkBus) or not ids:
        return []
    plans: list[tuple[int, int, int, int, int]] = []     # sid, present, k, turn, homing
    for sid in ids:
        lo, hi = limits[sid]
        turn = round(bus.models[sid].info.ticks_per_rev)
        problem = range_problem(lo, hi, turn)
        if problem:
            raise UserError(f"servo {sid}: {problem}; {_RECALIBRATE} with a narrower range")
        present = _read(bus, sid, Reg.PRESENT_POSITION)
        ks = turns_that_fit(present, lo, hi, turn)
        if not ks:
            raise UserError(f"servo {sid}: Present Position {present} fits no turn of its calibrated range "
                            f"{lo}..{hi} (± {margin_ticks(turn)} ticks): the hand was taken apart or a horn "
                            f"slipped; {_RECALIBRATE}; nothing was moved")
        if len(ks) > 1:   # not reached while range_problem holds; kept for a hand-edited margin
            raise UserError(f"servo {sid}: Present Position {present} fits {len(ks)} turns of its calibrated range "
                            f"{lo}..{hi}; {_RECALIBRATE}; nothing was moved")
        homing = _read(bus, sid, Reg.HOMING_OFFSET)
        plans.append((sid, present, ks[0], turn, homing))
    moved = [p for p in plans if p[2] != 0]
    for sid, _present, k, turn, homing in moved:
        if abs(homing + k * turn) > HOMING_LIMIT:
            raise UserError(f"servo {sid}: its Homing Offset would be {homing + k * turn}, beyond ±{HOMING_LIMIT}; "
                            f"set it to 0 with the vendor's tool and {_RECALIBRATE}")
    if moved and not write_eeprom:
        sid, present, k, turn, _ = moved[0]
        raise UserError(f"servo {sid}: Present Position {present} is {k:+d} turn(s) away from its calibration, and "
                        f"bus.write_eeprom is false, so its Homing Offset was left as it is: let handctl write it "
                        f"(bus: {{write_eeprom: true}}) or set it with the vendor's tool")
    if moved:
        _retried(lambda: bus.set_torque([p[0] for p in moved], False))
    out = []
    for sid, present, k, turn, homing in plans:
        if k:
            _retried(functools.partial(bus.write_setting, sid, Reg.HOMING_OFFSET, homing + k * turn))
        now = _read(bus, sid, Reg.PRESENT_POSITION)
        lo, hi = limits[sid]
        margin = margin_ticks(turn)
        if not lo - margin <= now <= hi + margin:
            raise BusError(f"servo {sid}: Present Position reads {now} after setting its Homing Offset to "
                           f"{homing + k * turn}; expected {present + k * turn}", sid)
        out.append(TurnFit(sid, present, k, now, homing + k * turn))
        if k and say is not None:
            say(f"servo {sid}: Present Position {present} was {-k:+d} turn(s) from its calibration; Homing Offset set "
                f"to {homing + k * turn} (EEPROM, kept), it reads {now}")
    return out


def keep_after_reboot(bus: Bus, ids: Sequence[int], limits: Mapping[int, tuple[int, int]], write_eeprom: bool = True,
                      say: Callable[[str], None] | None = None) -> None:
    """Find a servo's frame again each time the loop reboots it (a Reboot restarts the turn count,
    so the loop's hold at the present position would otherwise be a turn away); a servo that no
    longer fits its range stops the run as a bus fault."""
    if not isinstance(bus, SdkBus) or not ids:
        return
    watched = frozenset(ids)

    def again(sid: int) -> None:
        if sid not in watched:
            return
        try:
            find_frames(bus, [sid], limits, write_eeprom, say)
        except UserError as err:
            raise BusError(f"after its reboot, {err}", sid) from None

    bus.after_reboot.append(again)
