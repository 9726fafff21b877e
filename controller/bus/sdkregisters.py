"""Register access of ``SdkBus``: one register read or written through its codec, EEPROM
registers with the model's lock opened around the write, and one register sync-written to many servos.
"""
from __future__ import annotations

from collections.abc import Mapping

from controller.bus.base import BusError, CorruptReply
from controller.bus.sdkcalls import SdkCalls
from controller.bus.sdkcore import OPEN_PING_ATTEMPTS
from controller.bus.tables import Area, Reg, ServoModel


class SdkRegisters(SdkCalls):
    """Reading and writing registers."""

    def read_register(self, servo_id: int, reg: Reg, model: ServoModel | None = None,
                      attempts: int = OPEN_PING_ATTEMPTS) -> int:
        """Read one register and decode it (signed where the register is). Not a realtime call: a
        lost or corrupt reply is asked for again, up to ``attempts`` tries in all."""
        return self._at_open(self._read_register_once, servo_id, reg, model, attempts=attempts)

    def _read_register_once(self, servo_id: int, reg: Reg, model: ServoModel | None) -> int:
        self._require_open()
        r = (model or self._model(servo_id)).table[reg]
        self.stats.transactions += 1
        data, result, error = self._sdk(self._ph.readTxRx, self._port, servo_id, r.address, r.size)
        if result != 0:
            raise self._fail(result, servo_id, f"read of {reg.value}")
        if len(data) != r.size:
            raise self._fail(result, servo_id, f"read of {reg.value} ({len(data)} of {r.size} bytes)", CorruptReply)
        problem = self._command_error(error)
        if problem:
            raise BusError(f"servo {servo_id}: read of {reg.value} refused: {problem}", servo_id=servo_id)
        return r.codec.decode(data)

    def write_register(self, servo_id: int, reg: Reg, value: int, reply: bool = True) -> None:
        """Write one register (encoded by its codec); a refused write raises BusError. A write whose
        acknowledgement is lost or corrupt is sent again (the same value: no harm if it had landed)."""
        if reply:
            self._at_open(self._write_register_once, servo_id, reg, value, True)
        else:
            self._write_register_once(servo_id, reg, value, False)

    def _write_register_once(self, servo_id: int, reg: Reg, value: int, reply: bool) -> None:
        self._require_open()
        r = self._model(servo_id).table[reg]
        if not r.writable:
            raise ValueError(f"{reg.value} is read-only")
        data = list(r.codec.encode(int(value)))
        self.stats.transactions += 1
        if not reply:
            result = self._sdk(self._ph.writeTxOnly, self._port, servo_id, r.address, r.size, data)
            if result != 0:
                raise self._fail(result, servo_id, f"write of {reg.value}")
            return
        result, error = self._sdk(self._ph.writeTxRx, self._port, servo_id, r.address, r.size, data)
        if result != 0:
            raise self._fail(result, servo_id, f"write of {reg.value}={value}")
        problem = self._command_error(error)
        if problem:
            self.stats.errors += 1
            raise BusError(f"servo {servo_id}: write of {reg.value}={value} refused: {problem}", servo_id=servo_id)

    def write_setting(self, servo_id: int, reg: Reg, value: int, reply: bool = True) -> None:
        """Write one register wherever it lives: an EEPROM one with the model's lock opened around the
        write (Feetech's), a RAM one as it is. Not for a servo whose torque is on (EEPROM refuses)."""
        r = self._model(servo_id).table[reg]
        if r.area is Area.EEPROM:
            self._eeprom_unlock(servo_id)
            try:
                self.write_register(servo_id, reg, value, reply=reply)
            finally:
                self._eeprom_lock(servo_id)
        else:
            self.write_register(servo_id, reg, value, reply=reply)

    def _sync_write(self, reg: Reg, values: Mapping[int, int]) -> None:
        """Sync-write one register to many servos (one broadcast packet, no replies)."""
        self._require_open()
        if not values:
            return
        r = self._model(next(iter(values))).table[reg]
        encode = r.codec.encode
        param: list[int] = []
        for sid, value in values.items():
            self._model(sid)
            param.append(sid)
            param.extend(encode(value))
        self.stats.transactions += 1
        result = self._sdk(self._ph.syncWriteTxOnly, self._port, r.address, r.size, param, len(param))
        if result != 0:
            raise self._fail(result, None, f"sync write of {reg.value}")
