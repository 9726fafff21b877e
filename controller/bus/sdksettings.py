"""Servo settings of ``SdkBus``: torque, operating mode, profile velocity, position limits and
return delay; EEPROM writes refused up front while torque is on.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from controller.bus.base import BusError, ServoAlarm, Unsupported
from controller.bus.sdkcore import BROADCAST_ID
from controller.bus.sdkgoals import SdkGoals
from controller.bus.tables import OperatingMode, Reg


class SdkSettings(SdkGoals):
    """Torque and the servos' settings."""

    def _write_eeprom(self, ids: Iterable[int], reg: Reg, values: Mapping[int, int] | int) -> None:
        """EEPROM writes, refused up front for a servo whose torque is on (the firmware would refuse)."""
        ids = list(ids)
        torque = self.torque_enabled(ids)
        on = [i for i in ids if torque[i]]
        if on:
            raise BusError(f"servo {', '.join(map(str, on))}: torque is on; {reg.value} is an EEPROM register and can "
                           f"only be written with torque off (use `with bus.torque_disabled(ids):`)",
                           servo_id=on[0])
        for sid in ids:
            value = values[sid] if isinstance(values, Mapping) else values
            self.write_setting(sid, reg, value)

    def set_torque(self, ids: Sequence[int], on: bool) -> None:
        """Torque on/off in one sync write, then confirmed servo by servo (a silent servo is named)."""
        ids = list(ids)
        if not ids:
            return
        value = 1 if on else 0
        self._sync_write(Reg.TORQUE_ENABLE, {i: value for i in ids})
        state = self.torque_enabled(ids)
        wrong = [i for i in ids if state[i] != on]
        for sid in wrong:  # one direct write with a reply, then a last check
            self.write_register(sid, Reg.TORQUE_ENABLE, value)
        if wrong:
            still = [i for i, s in self.torque_enabled(wrong).items() if s != on]
            if still:
                failure = ServoAlarm if on else BusError
                raise failure(f"servo {', '.join(map(str, still))}: torque stays {'off' if on else 'on'} "
                              f"after writing it {'on' if on else 'off'}", servo_id=still[0])

    def torque_off_broadcast(self) -> None:
        """Torque off for every servo on the line at this baud, known or not: one broadcast WRITE
        (no replies). The way to make a hand limp when some servos are unknown or silent."""
        self._require_open()
        addresses = {m.table[Reg.TORQUE_ENABLE].address for m in self.registry.of_protocol(self.protocol)}
        for address in sorted(addresses):
            self.stats.transactions += 1
            result = self._sdk(self._ph.writeTxOnly, self._port, BROADCAST_ID, address, 1, [0])
            if result != 0:
                raise self._fail(result, None, "broadcast torque off")

    def set_operating_mode(self, ids: Sequence[int], mode: object) -> None:
        mode = OperatingMode(mode)
        values: dict[int, int] = {}
        for sid in ids:
            model = self._model(sid)
            if not model.supports(mode):
                modes = ", ".join(m.value for m in model.table.operating_modes)
                raise Unsupported(f"servo {sid}: {model.name} has no {mode.value} mode (it has: {modes})",
                                  servo_id=sid)
            code = model.table.operating_modes[mode]
            if code is not None:
                values[sid] = code
        if not values:
            return
        current = {sid: self.read_register(sid, Reg.OPERATING_MODE) for sid in values}
        changed = {sid: v for sid, v in values.items() if current[sid] != v}
        if changed:
            self._write_eeprom(changed, Reg.OPERATING_MODE, changed)

    def set_profile_velocity(self, velocities: Mapping[int, float]) -> None:
        raw: dict[int, int] = {}
        for sid, v in velocities.items():
            model = self._model(sid)
            if v < 0:
                raise ValueError(f"servo {sid}: profile velocity must be >= 0 ticks/s, got {v}")
            units = round(v / model.velocity_ticks_per_s)
            if v > 0 and units == 0:
                units = 1  # 0 would mean "as fast as possible"
            _lo, hi = model.table[Reg.PROFILE_VELOCITY].codec.value_range
            raw[sid] = min(units, hi)
        self._sync_write(Reg.PROFILE_VELOCITY, raw)

    def set_position_limits(self, limits: Mapping[int, tuple[int, int]]) -> None:
        for sid, (lo, hi) in limits.items():
            model = self._model(sid)
            rmin, rmax = model.info.position_range
            if not (rmin <= lo < hi <= rmax):
                raise ValueError(f"servo {sid}: position limits {lo}..{hi} must satisfy {rmin} <= min < max <= {rmax}")
        self._write_eeprom(limits, Reg.MIN_POSITION_LIMIT, {i: lo for i, (lo, _) in limits.items()})
        self._write_eeprom(limits, Reg.MAX_POSITION_LIMIT, {i: hi for i, (_, hi) in limits.items()})

    def get_position_limits(self, ids: Sequence[int]) -> dict[int, tuple[int, int]]:
        return {sid: (self.read_register(sid, Reg.MIN_POSITION_LIMIT), self.read_register(sid, Reg.MAX_POSITION_LIMIT))
                for sid in ids}

    def set_return_delay(self, ids: Sequence[int], microseconds: float) -> None:
        if microseconds < 0:
            raise ValueError(f"return delay must be >= 0 us, got {microseconds}")
        values = {}
        for sid in ids:
            model = self._model(sid)
            units = round(microseconds / model.table.units.return_delay_us)
            if units > 254:
                raise ValueError(f"return delay {microseconds} us is above the maximum "
                                 f"{254 * model.table.units.return_delay_us:g} us")
            values[sid] = units
        self._write_eeprom(ids, Reg.RETURN_DELAY, values)
