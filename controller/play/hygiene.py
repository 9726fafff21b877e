"""Servo modes at open: what a hand needs from every servo before a run, put back or refused.

A calibration that was killed (SIGKILL cannot be caught) leaves servos in current-based (or, for a
servo without current control, extended) position mode with a reduced force limit: the goal
current, Feetech's torque limit, or the PWM Limit of a Dynamixel without current control (ORCA's
XC430 wrist; EEPROM, so kept across power-up); a vendor tool may have changed the status return
level. Those are every register a calibration writes besides goals and torque (it leaves the
current limit, the position limits, the drive mode and the return delay alone). ``check_servo_modes``
reads every servo's operating mode, its force limit and its status return level and restores what
the hand expects — position mode (extended position for a 1:1 Dynamixel servo, whose calibrated
range may lie outside one turn: controller/play/frame.py), the full force limit, replies to every
instruction — with torque
off for the EEPROM writes and one line per change. With ``bus: {write_eeprom: false}`` in the hand
config an EEPROM change is refused instead, with the fix. ``play``, ``session`` and ``calibrate``
run it when they open the bus (``controller.play.target.target_bus``), ``handctl torque off`` once
the servos are limp.
"""
from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

from controller.bus.base import TRANSIENT_ERRORS, Bus, BusError
from controller.bus.dynamixel import PWM_FULL
from controller.bus.serialbus import SdkBus
from controller.bus.tables import Area, ControlTable, OperatingMode, Reg
from controller.errors import UserError
from controller.play.ending import critical

MODE_NAMES = {
    OperatingMode.POSITION: "position",
    OperatingMode.CURRENT_POSITION: "current-based position",
    OperatingMode.EXTENDED_POSITION: "extended position",
    OperatingMode.VELOCITY: "velocity",
    OperatingMode.CURRENT: "current",
    OperatingMode.PWM: "PWM",
    OperatingMode.STEP: "step",
}
_READ_ATTEMPTS = 3
T = TypeVar("T")
_EEPROM_FIX = ("set it with the vendor's tool, or let handctl write it (bus: {write_eeprom: true} in the hand "
               "config, the default)")


@dataclass(frozen=True)
class ModeFix:
    """One servo register that differed from what the hand expects."""

    servo_id: int
    reg: Reg
    found: int
    wanted: int
    eeprom: bool
    text: str            # "servo 3 was in current-based position mode (5), set back to position mode (3)"
    mode: OperatingMode = OperatingMode.POSITION    # the mode an OPERATING_MODE fix sets


def check_servo_modes(bus: Bus, ids: Sequence[int] | None = None, write_eeprom: bool = True,
                      say: Callable[[str], None] | None = None,
                      modes: Mapping[int, OperatingMode] | None = None) -> list[ModeFix]:
    """Restore every listed servo's operating mode, force limit and status return level (see the
    module docstring); ``say`` gets one line per change. ``modes``: the mode play expects of a servo
    where it is not position mode (1:1 servos run in extended position, controller/play/frame.py).
    A bus without registers (a dry run) has nothing to check. UserError if an EEPROM change is
    needed but ``write_eeprom`` is off."""
    if not isinstance(bus, SdkBus):     # a dry run or an emulated line without registers
        return []
    ids = list(ids) if ids is not None else list(bus.ids)
    wanted = modes or {}
    fixes = [fix for sid in ids for fix in _differences(bus, sid, wanted.get(sid, OperatingMode.POSITION))]
    if not fixes:
        return []
    eeprom = [f for f in fixes if f.eeprom]
    if eeprom and not write_eeprom:
        first = eeprom[0]
        raise UserError(f"{first.text.replace(', set back to', '; handctl needs')}, and bus.write_eeprom is false, "
                        f"so it was left as it is: {_EEPROM_FIX}")
    with critical():   # a stop signal waits until the modes are whole again
        _apply(bus, fixes)
    for fix in fixes:
        if say is not None:
            say(fix.text)
    return fixes


def _differences(bus: SdkBus, sid: int, mode: OperatingMode) -> list[ModeFix]:
    model = bus.models[sid]
    table = model.table
    out: list[ModeFix] = []
    position = table.operating_modes.get(mode)
    in_current_mode = False
    if position is not None and table.has(Reg.OPERATING_MODE):
        raw = _read(bus, sid, Reg.OPERATING_MODE)
        if raw != position:
            found = next((m for m, code in table.operating_modes.items() if code == raw), None)
            in_current_mode = found is OperatingMode.CURRENT_POSITION
            name = f"{MODE_NAMES[found]} mode" if found is not None else "an unknown mode"
            out.append(ModeFix(sid, Reg.OPERATING_MODE, raw, position, _in_eeprom(table, Reg.OPERATING_MODE),
                               f"servo {sid} was in {name} ({raw}), set back to {MODE_NAMES[mode]} mode ({position})",
                               mode))
    if table.has(Reg.GOAL_CURRENT) and table.has(Reg.CURRENT_LIMIT) and in_current_mode:
        # only current-based modes use the goal current; leave it at the limit, as at power-up
        goal, limit = _read(bus, sid, Reg.GOAL_CURRENT), _read(bus, sid, Reg.CURRENT_LIMIT)
        if goal < limit:
            unit = model.info.current_unit_ma or 1.0
            out.append(ModeFix(sid, Reg.GOAL_CURRENT, goal, limit, _in_eeprom(table, Reg.GOAL_CURRENT),
                               f"servo {sid}: goal current was {goal * unit:.0f} mA (a reduced force limit), set "
                               f"back to its current limit ({limit * unit:.0f} mA)"))
    if table.has(Reg.TORQUE_LIMIT) and table.has(Reg.MAX_TORQUE):
        limit, top = _read(bus, sid, Reg.TORQUE_LIMIT), _read(bus, sid, Reg.MAX_TORQUE)
        if limit < top:
            out.append(ModeFix(sid, Reg.TORQUE_LIMIT, limit, top, _in_eeprom(table, Reg.TORQUE_LIMIT),
                               f"servo {sid}: torque limit was {limit / 10:g} % (a reduced force limit), set back "
                               f"to its maximum torque ({top / 10:g} %)"))
    if table.has(Reg.PWM_LIMIT) and not table.has(Reg.GOAL_CURRENT):
        # no current control (XC430): calibration limits the force by the PWM Limit (EEPROM, kept)
        pwm = _read(bus, sid, Reg.PWM_LIMIT)
        if pwm < PWM_FULL:
            out.append(ModeFix(sid, Reg.PWM_LIMIT, pwm, PWM_FULL, _in_eeprom(table, Reg.PWM_LIMIT),
                               f"servo {sid}: PWM limit was {pwm} of {PWM_FULL} ({100 * pwm / PWM_FULL:.0f} %, a "
                               f"reduced force limit), set back to {PWM_FULL} (100 %)"))
    level = getattr(bus, "reply_all_level", None)
    if level is not None and table.has(Reg.STATUS_RETURN_LEVEL):
        found_level = _read(bus, sid, Reg.STATUS_RETURN_LEVEL)
        if found_level != level:
            out.append(ModeFix(sid, Reg.STATUS_RETURN_LEVEL, found_level, level,
                               _in_eeprom(table, Reg.STATUS_RETURN_LEVEL),
                               f"servo {sid}: status return level was {found_level}, set back to {level} "
                               f"(a reply to every instruction)"))
    return out


def _in_eeprom(table: ControlTable, reg: Reg) -> bool:
    return table[reg].area is Area.EEPROM


def _retried(call: Callable[[], T]) -> T:
    """One idempotent transaction, retried on a lost or corrupt reply (not realtime: a noisy line
    must still start)."""
    for attempt in range(_READ_ATTEMPTS):
        try:
            return call()
        except TRANSIENT_ERRORS:
            if attempt + 1 == _READ_ATTEMPTS:
                raise
    raise AssertionError("unreachable")


def _read(bus: SdkBus, sid: int, reg: Reg) -> int:
    return _retried(lambda: int(bus.read_register(sid, reg)))


def _write(bus: SdkBus, fix: ModeFix) -> None:
    if fix.reg is Reg.OPERATING_MODE:
        bus.set_operating_mode([fix.servo_id], fix.mode)
    else:
        bus.write_setting(fix.servo_id, fix.reg, fix.wanted)


def _apply(bus: SdkBus, fixes: Sequence[ModeFix]) -> None:
    """The writes: torque off for the servos whose EEPROM changes, then each register, then a check."""
    eeprom_ids = sorted({f.servo_id for f in fixes if f.eeprom})
    if eeprom_ids:
        _retried(lambda: bus.set_torque(eeprom_ids, False))
    for fix in fixes:
        _retried(functools.partial(_write, bus, fix))
    for fix in fixes:
        now = _read(bus, fix.servo_id, fix.reg)
        if now != fix.wanted:
            raise BusError(f"servo {fix.servo_id}: {fix.reg.value} reads {now} after writing {fix.wanted}",
                           fix.servo_id)


def return_delay_notes(bus: Bus, ids: Sequence[int]) -> list[str]:
    """With EEPROM writes off: one line naming the servos whose Return Delay Time is not the hand's
    ``bus.return_delay_us`` (left as it is; a longer one costs loop rate)."""
    if not isinstance(bus, SdkBus):
        return []
    slow: dict[float, list[int]] = {}
    for sid in ids:
        table = bus.models[sid].table
        if table.has(Reg.RETURN_DELAY):
            raw = _read(bus, sid, Reg.RETURN_DELAY)
            if raw != bus.return_delay_units(sid):
                slow.setdefault(raw * table.units.return_delay_us, []).append(sid)
    return [f"servo {', '.join(map(str, sids))}: Return Delay Time is {us:g} us, not {bus.return_delay_us:g} us "
            f"(bus.return_delay_us), left as it is (bus.write_eeprom is false); every reply waits that long"
            for us, sids in slow.items()]
