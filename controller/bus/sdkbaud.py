"""Baud rates of ``SdkBus``: the rates the models support, finding the servos at another rate,
and switching every servo and the port to a new one, first servo alone.
"""
from __future__ import annotations

import time

import serial

from controller.bus.base import BusError, ServoMissing
from controller.bus.sdkcore import format_ids
from controller.bus.sdkidentify import SdkIdentify
from controller.bus.tables import Reg
from controller.errors import UserError


class SdkBaud(SdkIdentify):
    """Baud rate discovery and change."""

    def candidate_baud_rates(self) -> list[int]:
        """Rates the configured (or any known) models of this protocol support that the SDK can open."""
        models = list(self._wanted_models.values()) or self.registry.of_protocol(self.protocol)
        rates = {r for m in models for r in m.baud_rates if r in self.sdk_baud_rates}
        return sorted(rates, reverse=True)

    def _set_port_baud(self, baud: int) -> None:
        with self._lock:
            self._port.is_using = False
            try:
                ok = self._port.setBaudRate(baud)
            except (OSError, serial.SerialException) as err:
                raise self._port_error(err) from err
            if not ok:
                raise UserError(f"cannot set {self.port_name} to {baud} baud")
        self.baud = baud

    def _find_baud(self) -> None:
        """Find the rate the first configured servo answers at; switch all of them to the wanted rate."""
        target = self.baud
        probe = self.ids[0]
        if self._ping_model(probe) is not None or self._ping_model(probe) is not None:
            return
        for rate in self.candidate_baud_rates():
            if rate == target:
                continue
            self._set_port_baud(rate)
            if self._ping_model(probe) is not None:
                break
        else:
            self._set_port_baud(target)
            return  # nobody answers anywhere: identification names the missing servos
        found = self.baud
        if not self.configure:
            self._set_port_baud(target)
            raise UserError(f"the servos on {self.port_name} answer at {found} baud, not {target}; "
                            f"use --baud {found} (or let handctl switch them: configure on)")
        self._identify_all()
        self.change_baud(target)
        self._note(f"servo {format_ids(self.ids)}: baud rate was {found}; set to {target} (EEPROM, kept)")

    def change_baud(self, baud: int) -> None:
        """Switch every servo (EEPROM, torque off) and then the port to ``baud``.

        The first servo goes alone and must answer at the new rate before any other is touched: an
        adapter that cannot run that rate then strands one servo, not the hand (recover it by scanning
        with ``handctl scan --baud all`` from an adapter that can, or with the vendor's tool)."""
        self._require_open()
        if baud not in self.sdk_baud_rates:
            raise UserError(f"baud {baud} is not supported by the {self.protocol} SDK")
        if baud == self.baud:
            return
        codes: dict[int, int] = {}
        for sid in self.ids:
            model = self._model(sid)
            code = model.table.baud_code(baud)
            if baud not in model.baud_rates or code is None:
                raise UserError(f"servo {sid} ({model.name}) cannot run at {baud} baud")
            codes[sid] = code
        torque = self.torque_enabled(self.ids)
        on = [i for i in self.ids if torque[i]]
        if on:
            raise BusError(f"servo {format_ids(on)}: torque is on; the baud rate is an EEPROM register and can only "
                           f"be changed with torque off", servo_id=on[0])
        old = self.baud
        first, rest = self.ids[0], self.ids[1:]
        for group in ((first,), rest):
            if not group:
                continue
            self._set_port_baud(old)
            for sid in group:
                self._eeprom_unlock(sid)
                self.write_register(sid, Reg.BAUD_RATE, codes[sid])   # answered at the old rate
            time.sleep(0.005)
            self._set_port_baud(baud)
            silent = [sid for sid in group if self._ping_model(sid) is None and self._ping_model(sid) is None]
            if silent:
                raise ServoMissing(f"servo {format_ids(silent)} did not answer at the new baud {baud} after the switch "
                                   f"from {old}; it keeps the new rate: find it with `handctl scan --baud all`",
                                   servo_id=silent[0])
            for sid in group:
                self._eeprom_lock(sid)
