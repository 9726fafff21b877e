"""Finding the servos of ``SdkBus``: ping and identify them (the model each one reports against
the configured one), scans, and the settings every bus needs (replies to every instruction, no
return delay).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

from controller.bus.base import BusError, ServoInfo, ServoMissing
from controller.bus.sdkcore import OPEN_PING_ATTEMPTS, format_ids
from controller.bus.sdksettings import SdkSettings
from controller.bus.tables import Reg
from controller.errors import UserError


class SdkIdentify(SdkSettings):
    """Identifying and setting up servos."""

    def _identify_all(self) -> None:
        missing = self.add_servos(self.ids, required=True)
        assert not missing

    def add_servos(self, ids: Sequence[int], models: Mapping[int, str] | None = None,
                   required: bool = True) -> list[int]:
        """Ping and identify ``ids`` and add them to this bus. A silent servo raises BusError
        (``ServoMissing``) when ``required``, else it is left out and returned in the list."""
        self._require_open()
        ids = self._check_ids(ids)
        wanted = dict(self._wanted_models)
        for sid, name in (models or {}).items():
            wanted[sid] = self.registry.model(name)
        missing: list[int] = []
        for sid in ids:
            number = None
            for _ in range(OPEN_PING_ATTEMPTS):  # not realtime: a slow first answer is no fault
                number = self._ping_model(sid)
                if number is not None:
                    break
            if number is None:
                missing.append(sid)
                continue
            model = self._identify(sid, number)
            want = wanted.get(sid)
            if want is not None and (model is None or model.name != want.name):
                seen = model.name if model else "an unknown model"
                raise UserError(f"servo {sid} answers as {seen} ({self.model_number_text(sid, number, model)}), "
                                f"but the configuration says {want.name}")
            if model is None:
                raise UserError(f"servo {sid} has {self.model_number_text(sid, number, None)}, which handctl has "
                                f"no control table for; known: "
                                f"{', '.join(m.name for m in self.registry.of_protocol(self.protocol))}")
            self.models[sid] = model
        if missing and required:
            raise ServoMissing(f"servo {format_ids(missing)} did not answer a ping on {self.port_name} "
                               f"at {self.baud} baud", servo_id=missing[0])
        series = {m.table.series for m in self.models.values()}
        if len(series) > 1:
            raise UserError(f"one bus cannot mix servo series {', '.join(sorted(series))}")
        found = [sid for sid in ids if sid not in missing]
        self.ids = tuple(dict.fromkeys(self.ids + tuple(found)))
        self._id_set = frozenset(self.ids)
        self._decoders.clear()
        self._goal_encoders.clear()
        self._goal_plans.clear()
        self._goal_generation += 1
        return missing

    def _configure_servos(self) -> None:
        """Return Delay Time ``return_delay_us`` and replies to every instruction (only where they differ)."""
        level_set: list[int] = []
        delay_set: dict[float, list[int]] = {}
        delay_kept: list[int] = []
        for sid in self.ids:
            table = self.models[sid].table
            if table.has(Reg.STATUS_RETURN_LEVEL):
                level = self.read_register(sid, Reg.STATUS_RETURN_LEVEL)
                if level != self.reply_all_level:
                    self.write_setting(sid, Reg.STATUS_RETURN_LEVEL, self.reply_all_level, reply=False)
                    level_set.append(sid)
            delay = self.read_register(sid, Reg.RETURN_DELAY)
            wanted = self.return_delay_units(sid)
            if delay != wanted:
                if self.read_register(sid, Reg.TORQUE_ENABLE):
                    delay_kept.append(sid)
                else:
                    self.write_setting(sid, Reg.RETURN_DELAY, wanted)
                    delay_set.setdefault(delay * table.units.return_delay_us, []).append(sid)
        if level_set:
            self._note(f"servo {format_ids(level_set)}: Status Return Level set to {self.reply_all_level} "
                       f"(reply to every instruction)")
        for us, sids in delay_set.items():
            self._note(f"servo {format_ids(sids)}: Return Delay Time was {us:g} us; set to {self.return_delay_us:g} "
                       f"us (EEPROM, kept; bus.return_delay_us)")
        if delay_kept:
            self._note(f"servo {format_ids(delay_kept)}: Return Delay Time is not {self.return_delay_us:g} us but "
                       f"torque is on, so it was left as is; turn torque off (handctl torque off) and open the bus "
                       f"again")

    def return_delay_units(self, servo_id: int) -> int:
        """``return_delay_us`` in the servo's Return Delay Time units (2 us on both vendors' tables)."""
        return round(self.return_delay_us / self._model(servo_id).table.units.return_delay_us)

    def ping(self, servo_id: int) -> ServoInfo | None:
        self._require_open()
        number = self._ping_model(servo_id)
        if number is None:
            return None
        model = self._identify(servo_id, number)
        firmware = None
        if model is not None and model.table.has(Reg.FIRMWARE_VERSION):
            try:
                firmware = self.read_register(servo_id, Reg.FIRMWARE_VERSION, model=model)
            except BusError:
                firmware = None
        return ServoInfo(id=servo_id, model_number=model.info.model_number if model else number,
                         model_name=model.name if model else f"unknown ({number})", firmware=firmware)

    def scan(self, ids: Sequence[int] | None = None) -> list[ServoInfo]:
        self._require_open()
        found = []
        for sid in (range(0, self.max_id + 1) if ids is None else ids):
            info = self.ping(sid)
            if info is not None:
                found.append(info)
        return found
