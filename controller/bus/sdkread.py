"""Sync reads of ``SdkBus``: the request, the caller's work while the replies are on the wire,
each reply checked and decoded as it arrives, and the states of the servos that answered when one
did not.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence

import serial

from controller.bus.base import ALL_STATE_FIELDS, BusError, PortVanished, ServoState, StateField
from controller.bus.sdkregisters import SdkRegisters
from controller.bus.state import BlockSink, StateDecoder
from controller.bus.tables import Reg


class SdkStateReads(SdkRegisters):
    """Sync reads of servo state."""

    def _read_each_reply(self, send_request: Callable[[], int], ids: Sequence[int], start: int,
                         length: int, while_waiting: Callable[[], None] | None,
                         on_reply: BlockSink) -> list[tuple[bytes, int]]:
        """A sync read whose replies come one status packet per servo, in request order: send the
        request (``send_request`` returns the SDK result), run ``while_waiting``, then take each
        servo's reply, handing it to ``on_reply`` as soon as it is checked. The first missing, short
        or corrupt reply raises BusError naming that servo; ``is_using`` is cleared either way.
        Returns ``(data, error byte)`` per servo."""
        port = self._port
        out: list[tuple[bytes, int]] = []
        failed: tuple[int, int | None] | None = None
        with self._lock:
            port.is_using = False
            try:
                result = send_request()
                if result != 0:  # COMM_SUCCESS in both SDKs
                    failed = (result, None)
                else:
                    if while_waiting is not None:
                        self._wait_work(while_waiting)
                    failed = self._take_replies(ids, length, out, on_reply)
            except (OSError, serial.SerialException) as err:
                raise self._port_error(err) from err
            finally:
                port.is_using = False
        if failed is not None:
            result, sid = failed
            raise self._fail(result, sid, f"sync read of {length} bytes at {start}")
        return out

    def _take_replies(self, ids: Sequence[int], length: int, out: list[tuple[bytes, int]],
                      on_reply: BlockSink) -> tuple[int, int] | None:
        """Take each servo's status packet of a sync read, in ``ids`` order, with the SDK's
        ``readRx``; append ``(data, error byte)`` to ``out`` (and hand it to ``on_reply``). Returns
        (SDK result, servo id) of the first missing, short or corrupt reply, or None. A driver may
        take them faster, as long as anything unexpected still goes through here."""
        ph, port = self._ph, self._port
        for sid in ids:
            data, result, error = ph.readRx(port, sid, length)
            if result != 0:
                return result, sid
            if len(data) != length:
                return self.rx_corrupt_code, sid
            block = bytes(data)
            out.append((block, error))
            on_reply(sid, block, 0, error)
        return None

    def _wait_work(self, work: Callable[[], None]) -> None:
        """Run the caller's ``work`` between a read request and its replies. The reply deadline was
        set when the request went out; it moves on by the time ``work`` took, so slow work can
        never turn into a timeout (the bytes wait in the kernel's buffer meanwhile).

        The CPU is yielded once first: a pty (and some USB-serial drivers) hands written bytes on
        from a kernel worker, which otherwise waits on this CPU until the work is done — measured
        on the emulator, the request then reached the servos 150 us late one time in ten."""
        port = self._port
        t0 = port.getCurrentTime()
        os.sched_yield()
        try:
            work()
        finally:
            port.packet_start_time += port.getCurrentTime() - t0

    def _sync_read_raw(self, ids: Sequence[int], start: int, length: int,
                       while_waiting: Callable[[], None] | None = None) -> list[tuple[bytes, int]]:
        """One sync read as ``(data, status error byte)`` per id in order, or BusError naming the servo."""
        out: list[tuple[bytes, int]] = []

        def keep(sid: int, buffer: bytes, offset: int, status: int) -> None:
            out.append((buffer[offset:offset + length], status))
        self._sync_read_each(ids, start, length, while_waiting, keep)
        return out

    def torque_enabled(self, ids: Sequence[int]) -> dict[int, bool]:
        """Torque Enable of each servo, in one sync read (BusError names a servo that does not answer)."""
        self._require_open()
        ids = list(ids)
        if not ids:
            return {}
        reg = self._model(ids[0]).table[Reg.TORQUE_ENABLE]
        for sid in ids:
            self._model(sid)
        self.stats.transactions += 1
        replies = self._at_open(self._sync_read_raw, ids, reg.address, reg.size)
        return {sid: bool(data[0]) for sid, (data, _status) in zip(ids, replies, strict=True)}

    def _decoders_for(self, fields: Iterable[StateField] | None) -> dict[int, StateDecoder]:
        key = ALL_STATE_FIELDS if fields is None else frozenset(fields) | {StateField.POSITION}
        decoders = self._decoders.get(key)
        if decoders is None:
            by_model: dict[str, StateDecoder] = {}
            decoders = {}
            for sid, model in self.models.items():
                dec = by_model.get(model.name)
                if dec is None:
                    dec = by_model[model.name] = StateDecoder(model, key)
                decoders[sid] = dec
            self._decoders[key] = decoders
        return decoders

    def read_states(self, ids: Sequence[int], fields: Iterable[StateField] | None = None,
                    while_waiting: Callable[[], None] | None = None) -> dict[int, ServoState]:
        """Sync-read state of ``ids``: BusError (servo id; its subclass says what failed) on any failure,
        never stale values.
        ``while_waiting`` runs once the request is on the wire (see ``Bus.read_states``)."""
        self._require_open()
        if not ids:
            return {}
        decoders = self._decoders_for(fields)
        first = decoders.get(ids[0])
        if first is None:
            self._model(ids[0])
        for sid in ids:
            if sid not in decoders:
                self._model(sid)
        self.stats.transactions += 1
        out: dict[int, ServoState | None] = {}
        alarmed: list[tuple[int, bytes, int, int]] = []
        if all(decoders[sid] is first for sid in ids):      # one model: one collector for the read
            put = first.collector(out, alarmed)  # type: ignore[union-attr]
        else:
            puts = {sid: decoders[sid].collector(out, alarmed) for sid in ids}

            def put(sid: int, buffer: bytes, offset: int, status: int) -> None:
                puts[sid](sid, buffer, offset, status)
        try:
            self._sync_read_each(ids, first.start, first.length, while_waiting, put)  # type: ignore[union-attr]
        except PortVanished:
            raise
        except BusError as err:
            err.partial = self._partial_states(out, alarmed, decoders)
            raise
        for sid, buffer, offset, status in alarmed:     # the read is over: the bus is free again
            out[sid] = decoders[sid].decode_from(sid, buffer, offset, self._alarm_bits(sid, status))
        return out  # type: ignore[return-value]   # every None was replaced

    def _partial_states(self, out: dict[int, ServoState | None], alarmed: list[tuple[int, bytes, int, int]],
                        decoders: Mapping[int, StateDecoder]) -> dict[int, ServoState]:
        """The states of a failed sync read's servos that answered (checked replies only). An
        alarmed one whose alarm bits cannot be read now is left out (it counts as not answering)."""
        states = {sid: s for sid, s in out.items() if s is not None}
        for sid, buffer, offset, status in alarmed:
            try:
                states[sid] = decoders[sid].decode_from(sid, buffer, offset, self._alarm_bits(sid, status))
            except PortVanished:
                raise
            except BusError:
                continue
        return states
