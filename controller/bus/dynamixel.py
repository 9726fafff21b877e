"""Dynamixel Protocol 2.0 driver on dynamixel-sdk 4.1.0.

Only the protocol hooks live here; the shared work is in ``serialbus.SdkBus``. On top of it:

- Fast Sync Read (0x8A): probed once at open (one request for every configured servo); used when
  every servo answers it, otherwise the driver falls back to the ordinary Sync Read for good. The
  reply is one status packet the servos fill in turn (no byte stuffing: its length is fixed by the
  request). The SDK's ``GroupSyncRead`` parser drops each servo's error byte and cannot say which
  servo is missing; here the packet from the SDK's ``rxPacket`` is cut per servo, each sub-reply's id
  is checked against the request order, and a short packet names the first servo that did not answer.
- The alert bit (0x80) of a status packet means "read Hardware Error Status": done only then.
- Reboot waits (bounded) until the servo answers a ping again.
"""
from __future__ import annotations

import copy
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import serial
from dynamixel_sdk import PortHandler
from dynamixel_sdk import robotis_def as rd

from controller.bus.base import BusError, CorruptReply, PortVanished, ReplyTimeout, ServoInfo, ServoMissing, Unsupported
from controller.bus.dxlcrc import PrebuiltPacketHandler
from controller.bus.sdkport import QuietPortMixin
from controller.bus.sdktypes import Data, DynamixelPacketHandler
from controller.bus.serialbus import SdkBus
from controller.bus.state import BlockSink
from controller.bus.tables import Reg, ServoModel

ERRBIT_ALERT = 0x80
_COMMAND_ERRORS = {
    1: "result fail (the instruction could not be processed)",
    2: "instruction error",
    3: "CRC error",
    4: "data range error (value out of range)",
    5: "data length error",
    6: "data limit error (value beyond a limit register)",
    7: "access error (read-only, or an EEPROM register while torque is on)",
}
SDK_BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000,
                  1152000, 2000000, 2500000, 3000000, 3500000, 4000000)


PWM_FULL = 885   # X series: PWM Limit's range is 0..885 (100 %), e-manual


class DynamixelPort(QuietPortMixin, PortHandler):
    """dynamixel_sdk.PortHandler with select-based waits and honest deadlines (see sdkport)."""


class DynamixelBus(SdkBus):
    """Dynamixel X-series servos on one Protocol 2.0 bus."""

    _ph: DynamixelPacketHandler

    protocol = "dynamixel"
    rx_corrupt_code = rd.COMM_RX_CORRUPT
    max_id = 252
    reply_all_level = 2
    sdk_baud_rates = SDK_BAUD_RATES

    def __init__(self, *args: Any, fast_read: bool | None = None, **kwargs: Any) -> None:
        """``fast_read``: None = probe at open and use it if every servo answers; True = require it;
        False = never use it."""
        super().__init__(*args, **kwargs)
        self.fast_read_requested = fast_read
        self.fast_read = False

    # ------------------------------------------------------------------ hooks
    def _make_port(self, name: str) -> DynamixelPort:
        return DynamixelPort(name)

    def _make_packet_handler(self) -> DynamixelPacketHandler:
        return PrebuiltPacketHandler()

    def _result_error(self, result: int) -> type[BusError]:
        if result == rd.COMM_RX_TIMEOUT:
            return ReplyTimeout
        if result == rd.COMM_RX_CORRUPT:
            return CorruptReply
        return BusError

    def _command_error(self, status_error: int) -> str | None:
        number = status_error & ~ERRBIT_ALERT
        if not number:
            return None
        return _COMMAND_ERRORS.get(number, f"error {number}")

    def _ping_model(self, servo_id: int) -> int | None:
        self.stats.transactions += 1
        number, result, _error = self._sdk(self._ph.ping, self._port, servo_id)
        if result == rd.COMM_SUCCESS:
            return int(number)
        if result == rd.COMM_RX_TIMEOUT:
            return None
        raise self._fail(result, servo_id, "ping")

    def _identify(self, servo_id: int, model_number: int) -> ServoModel | None:
        return self.registry.by_number(self.protocol, model_number)

    def _alarm_bits(self, servo_id: int, status_error: int) -> int:
        if not status_error & ERRBIT_ALERT:
            return 0
        return self.read_register(servo_id, Reg.HARDWARE_ERROR, attempts=1)   # inside a realtime read

    def _after_open(self) -> None:
        if self.fast_read_requested is False:
            return
        if not self.probe_fast_read() and self.fast_read_requested:
            probe = self._probe_error
            failure = type(probe) if probe is not None and not isinstance(probe, PortVanished) else BusError
            raise failure(f"fast sync read (0x8A) was required but failed: {probe}",
                          probe.servo_id if probe is not None else None)

    def probe_fast_read(self) -> bool:
        """Ask every configured servo for its state with one Fast Sync Read; use 0x8A from now on if
        they all answer, the ordinary Sync Read if not. The failure of a probe is a capability answer,
        not a bus fault, so it is not counted in ``stats``."""
        self._require_open()
        dec = self._decoders_for(None)[self.ids[0]]
        saved = copy.deepcopy(self.stats)
        try:
            self._fast_sync_read_blocks(self.ids, dec.start, dec.length)
        except BusError as err:
            self._probe_error: BusError | None = err
            self.fast_read = False
            self.stats = saved
            return False
        self._probe_error = None
        self.fast_read = True
        return True

    # ------------------------------------------------------------------ sync read
    def _sync_read_each(self, ids: Sequence[int], start: int, length: int,
                        while_waiting: Callable[[], None] | None, on_reply: BlockSink) -> None:
        if self.fast_read:
            try:
                buffer, parts = self._fast_sync_read_blocks(ids, start, length, while_waiting)
            except BusError as err:
                # the parts before the one that spoiled the packet passed their CRCs: hand them on
                checked = getattr(err, "checked_parts", None)
                if checked is not None:
                    buffer, good = checked
                    for sid, offset, error in good:
                        if not error & ~ERRBIT_ALERT:
                            on_reply(sid, buffer, offset, error)
                raise
            for sid, (offset, error) in zip(ids, parts, strict=True):     # the one packet, in place
                on_reply(sid, buffer, offset, error)
            return
        ph, port = self._ph, self._port
        out = self._read_each_reply(lambda: ph.syncReadTx(port, start, length, list(ids), len(ids), False),
                                    ids, start, length, while_waiting, on_reply)
        for sid, (_, error) in zip(ids, out, strict=True):
            problem = self._command_error(error)
            if problem:
                self.stats.errors += 1
                raise BusError(f"servo {sid}: sync read refused: {problem}", servo_id=sid)

    def _fast_sync_read_blocks(self, ids: Sequence[int], start: int, length: int,
                               while_waiting: Callable[[], None] | None = None,
                               ) -> tuple[bytes, list[tuple[int, int]]]:
        """One Fast Sync Read: a single status packet with every servo's (error, id, data, crc) block;
        returned whole, with the offset of each servo's data in it."""
        ph, port = self._ph, self._port
        with self._lock:
            port.is_using = False
            try:
                result = ph.syncReadTx(port, start, length, list(ids), len(ids), True)
                packet: Data = []
                if result == rd.COMM_SUCCESS:
                    if while_waiting is not None:
                        self._wait_work(while_waiting)
                    packet, result = ph.rx_fast_sync(port, 8 + len(ids) * (4 + length))
            except (OSError, serial.SerialException) as err:
                raise self._port_error(err) from err
            finally:
                port.is_using = False
        complete = result == rd.COMM_SUCCESS
        if complete and packet[4] != rd.BROADCAST_ID:
            # A servo without 0x8A answers with its own (error) status packet.
            raise self._fail(rd.COMM_RX_CORRUPT, packet[4], "fast sync read (answered alone, not as one packet)",
                             CorruptReply)
        buffer = packet if type(packet) is bytes else bytes(packet)
        # first part: header(4) id(1) len(2) inst(1), then per servo error, id, data, crc(2)
        n, stride = len(ids), length + 4
        if complete and len(buffer) == 8 + n * stride and buffer[9::stride] == bytes(ids):
            errors = buffer[8::stride]          # every part in place: one slice each, no per-servo loop
            out = list(zip(range(10, 10 + n * stride, stride), errors, strict=True))
        else:
            out = []
            index = 8
            size = len(buffer)
            for sid in ids:
                end = index + 2 + length
                if end + 2 > size or buffer[index + 1] != sid:
                    break
                out.append((index + 2, buffer[index]))
                index = end + 2
            if not complete or len(out) < n:
                culprit, failure, why = self._fast_read_culprit(packet, ids, length)
                # the rest of the packet (garbage on the line pushes its tail past the length the
                # SDK reads), until the line is quiet: then there are no late bytes to drain either
                # (nothing at all came: the whole reply may still be late, for the drain to catch)
                heard = port.heard_at is not None
                if heard and not port.gap_ended:
                    with self._lock:
                        buffer += port.take_rest(port.gap_ms, max(4.0 * port.gap_ms, port.remaining_ms() + port.gap_ms))
                failed = self._fail(result if not complete else rd.COMM_RX_CORRUPT, culprit,
                                    f"fast sync read of {length} bytes at {start}{why}", failure, drain=not heard)
                failed.checked_parts = (buffer, self._fast_read_checked(buffer, ids, length))  # type: ignore[attr-defined]
                try:
                    raise failed
                finally:   # this frame must not keep its own exception: with the loop's GC off, that
                    del failed   # cycle (error → traceback → frame → error) would never be freed
            errors = bytes(error for _, error in out)
        if errors.count(0) != n:
            for sid, (_, error) in zip(ids, out, strict=True):
                if error & ~ERRBIT_ALERT:
                    self.stats.errors += 1
                    raise BusError(f"servo {sid}: fast sync read refused: {self._command_error(error)}",
                                   servo_id=sid)
        return buffer, out

    def _fast_read_checked(self, buffer: bytes, ids: Sequence[int], length: int) -> list[tuple[int, int, int]]:
        """The parts of a spoiled Fast Sync Read packet that are still sound: ``(id, data offset,
        error)``. Each part's CRC covers the packet up to its data, so the CRC state before a part
        is a function of the previous part's two CRC bytes alone: a part is checked from the last
        sound part's CRC bytes (that passes across garbage on the line between them) or from the
        two bytes just before it (that passes right after a lost part whose successor was sound).
        Only a part right behind a lost or garbled one fails both. Parts are looked for in request
        order; where the next part is not at a whole-part step (garbage, a cut part), the search
        moves on byte by byte to the next place that holds a later servo's id."""
        update = self._ph.updateCRC
        stride = length + 4
        order = {sid: i for i, sid in enumerate(ids)}
        good: list[tuple[int, int, int]] = []
        last = -1                       # request place of the last part found
        anchor: int | None = None       # the last sound part's stored CRC (None: the header is the anchor)
        header_ok = len(buffer) >= 8 and buffer[:5] == b"\xff\xff\xfd\x00\xfe"
        index = 8
        while index + stride <= len(buffer):
            place = order.get(buffer[index + 1], -1)
            if place <= last:
                index += 1
                continue
            end = index + 2 + length
            stored = buffer[end] | (buffer[end + 1] << 8)
            if anchor is None:
                sound = header_ok and update(update(0, buffer, 8), buffer[8:end], end - 8) == stored if index > 8 \
                    else header_ok and update(0, buffer, end) == stored
                if index > 8 and not sound:
                    sound = self._chained(buffer, index, end, stored)
            else:
                state = update(anchor, bytes((anchor & 0xFF, anchor >> 8)), 2)
                sound = update(state, buffer[index:end], end - index) == stored or \
                    self._chained(buffer, index, end, stored)
            if not sound:
                index += 1
                continue
            good.append((ids[place], index + 2, buffer[index]))
            last, anchor = place, stored
            index += stride
        return good

    def _chained(self, buffer: bytes, index: int, end: int, stored: int) -> bool:
        """Whether the part at ``index`` checks from the two CRC bytes just before it."""
        if index < 10:
            return False
        update = self._ph.updateCRC
        before = buffer[index - 2] | (buffer[index - 1] << 8)
        state = update(before, buffer[index - 2:index], 2)
        return update(state, buffer[index:end], end - index) == stored

    def _fast_read_culprit(self, packet: Data, ids: Sequence[int],
                           length: int) -> tuple[int | None, type[BusError], str]:
        """Which servo spoiled a fast-read packet, and how: (id, error class, detail).

        A part that carries a later servo's id is the hole a silent servo left (timeout); a part whose
        CRC fails (each part's CRC covers the packet up to the end of that part's data) was garbled
        or cut short (corrupt); a packet that ends before a part is that part missing (timeout)."""
        index = 8
        for sid in ids:
            end = index + 2 + length
            if end + 2 > len(packet):
                return sid, ReplyTimeout, ""
            found = packet[index + 1]
            if found != sid and found in ids[ids.index(sid) + 1:]:
                return sid, ReplyTimeout, f" (servo {found} answered in its place)"
            crc = packet[end] | (packet[end + 1] << 8)
            if found != sid or self._ph.updateCRC(0, packet, end) != crc:
                return sid, CorruptReply, ""
            index = end + 2
        return None, CorruptReply, ""

    # ------------------------------------------------------------------ scan, reboot, current
    def scan(self, ids: Sequence[int] | None = None) -> list[ServoInfo]:
        """Unicast pings of ``ids``; with no ids, one broadcast ping (every servo answers in its slot)."""
        self._require_open()
        if ids is not None:
            return super().scan(ids)
        self.stats.transactions += 1
        found, result = self._sdk(self._ph.broadcastPing, self._port)
        if result not in (rd.COMM_SUCCESS, rd.COMM_RX_TIMEOUT):
            raise self._fail(result, None, "broadcast ping")
        out = []
        for sid in sorted(found):
            number, firmware = found[sid]
            model = self._identify(sid, number)
            out.append(ServoInfo(id=sid, model_number=number, model_name=model.name if model else f"unknown ({number})",
                                 firmware=firmware))
        return out

    def reboot(self, servo_id: int, wait_s: float = 2.0) -> None:
        """Reboot (clears Hardware Error Status; torque comes back off) and wait until it answers."""
        self._require_open()
        self._model(servo_id)
        self.stats.transactions += 1
        result, _error = self._sdk(self._ph.reboot, self._port, servo_id)
        if result != rd.COMM_SUCCESS:
            raise self._fail(result, servo_id, "reboot")
        deadline = time.monotonic() + wait_s
        while True:
            if self._ping_model(servo_id) is not None:
                break
            if time.monotonic() > deadline:
                raise ServoMissing(f"servo {servo_id}: no answer within {wait_s:g} s after reboot", servo_id)
            time.sleep(0.01)
        for hook in self.after_reboot:   # a Reboot restarts the turn count: the frame is found again
            hook(servo_id)

    def set_goal_current(self, currents_ma: Mapping[int, float]) -> None:
        raw = {}
        for sid, ma in currents_ma.items():
            model = self._model(sid)
            unit = model.info.current_unit_ma
            if unit is None:
                raise Unsupported(f"servo {sid}: {model.name} has no current control", sid)
            if ma < 0:
                raise ValueError(f"servo {sid}: goal current must be >= 0 mA, got {ma}")
            raw[sid] = round(ma / unit)
        self._sync_write(Reg.GOAL_CURRENT, raw)

    def set_torque_limit(self, fractions: Mapping[int, float]) -> None:
        """As a goal current: fraction x the model's stall current (effective in current_position mode);
        on a model without current control (XC430) as its PWM Limit (EEPROM: torque must be off)."""
        currents = {}
        for sid, f in fractions.items():
            model = self._model(sid)
            if not 0.0 <= f <= 1.0:
                raise ValueError(f"servo {sid}: torque limit must be within 0..1, got {f}")
            if not model.table.has(Reg.GOAL_CURRENT) and model.table.has(Reg.PWM_LIMIT):
                self._write_eeprom([sid], Reg.PWM_LIMIT, round(f * PWM_FULL))
                continue
            if model.info.stall_current_ma is None:
                raise Unsupported(f"servo {sid}: {model.name} has no stall current in its table", sid)
            currents[sid] = f * model.info.stall_current_ma
        if currents:
            self.set_goal_current(currents)
