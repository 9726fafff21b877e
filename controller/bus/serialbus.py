"""The shared half of both drivers: everything that is the same on the two vendor SDKs.

``SdkBus`` does the work once (python-can style) and each backend writes only small hooks:
open/close, model identification, register read/write with codecs, sync-write of goals, sync-read
of state, torque and configuration calls, scan, failure signalling and counters. The two SDKs'
packet handlers share method names (``readTxRx``, ``writeTxRx``, ``syncWriteTxOnly``, ``readRx``,
...), so the hooks are few.

SDK defects handled here (docs/design.md §5), for both vendors:
- ``port.is_using`` stuck after an exception inside the SDK: every call runs in ``_sdk()``, which
  clears it before and in ``finally``; the bus also has its own lock (the SDKs are not thread-safe);
- stale replies: the port discards input before each transaction (see ``sdkport``) and drains late
  bytes after any failed one; a reply of the wrong length is reported as corrupt, never decoded;
- unsigned reads: every value goes through the table's codec (sign-extension / sign-magnitude);
- failure signalling: a failed transaction raises a ``BusError`` subclass naming what failed, with the servo id, and is
  counted in ``stats``. Retrying is the caller's decision (the loop knows its time budget); a sync
  read that fails part-way carries the checked states of the servos that did answer
  (``BusError.partial``), so one lost reply costs one servo one tick of feedback, not the tick;
- a port that fails at the OS level raises ``PortVanished`` (kind "vanished"), never a raw OSError;
- one program per port: ``open`` takes the port's lock file (``portlock``) and the device is opened
  exclusively; a second program gets ``PortBusy``.
"""
from __future__ import annotations

import abc
import operator
import os
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import serial

from controller.bus.base import (
    _LIVE_BUSES,
    ALL_STATE_FIELDS,
    TRANSIENT_ERRORS,
    Bus,
    BusError,
    BusStats,
    CorruptReply,
    GoalLimitError,
    PortVanished,
    PreparedGoals,
    ReplyTimeout,
    ServoAlarm,
    ServoInfo,
    ServoMissing,
    ServoState,
    StateField,
    Unsupported,
)
from controller.bus.codecs import Codec, Encoding
from controller.bus.latency import check_latency_timer, read_latency_timer_ms
from controller.bus.portlock import PortLock
from controller.bus.portlock import acquire as acquire_port_lock
from controller.bus.sdkport import DEFAULT_MARGIN_MS, PTY_MARGIN_MS
from controller.bus.sdktypes import PacketHandler, QuietPort
from controller.bus.state import BlockSink, StateDecoder
from controller.bus.tables import Area, OperatingMode, Reg, ServoModel, TableRegistry, default_registry
from controller.errors import UserError

Warn = Callable[[str], None]
OPEN_PING_ATTEMPTS = 3
BROADCAST_ID = 0xFE   # the same on both protocols


def _stderr_warn(message: str) -> None:
    print(f"handctl: {message}", file=sys.stderr)


class _GoalEncoder(NamedTuple):
    """Goal Position of one servo, precompiled (see ``_goal_encoder``)."""

    address: int
    reg_codec: Codec             # the register's codec (raises its own error out of range)
    lo: int                      # the codec's value range
    hi: int
    mask: int                    # the word's bits: two's complement and unsigned words need only this
    slow_codec: Codec | None     # set for sign-magnitude words, which go through the codec
    size: int
    order: Literal["little", "big"]


@dataclass
class _GoalPlan:
    """A precompiled sync write of Goal Position for one fixed list of servos (see ``_goal_plan``)."""

    address: int
    size: int
    body: struct.Struct          # id, value per servo
    lo: tuple[int, ...]
    hi: tuple[int, ...]
    flat: list[int]              # ids at even places; values are filled in per write


class SdkBus(Bus):
    """A servo bus on a vendor SDK; subclasses provide the protocol hooks."""

    # The SDK objects, made by ``open`` (``_make_port``, ``_make_packet_handler``) and kept after close.
    _port: QuietPort
    _ph: PacketHandler

    protocol = ""
    max_id = 252
    reply_all_level = 2          # Status Return Level value for "reply to every instruction"
    sdk_baud_rates: tuple[int, ...] = ()

    def __init__(
        self,
        port: str,
        baud: int = 1_000_000,
        ids: Sequence[int] = (),
        models: Mapping[int, str] | str | None = None,
        *,
        registry: TableRegistry | None = None,
        margin_ms: float | None = None,
        configure: bool = True,
        warn: Warn | None = None,
        sysfs_root: str | None = None,
        auto_baud: bool = False,
        return_delay_us: float = 0.0,
    ) -> None:
        """``auto_baud``: if the servos do not answer at ``baud``, look for them at the other rates
        their models support; found elsewhere and ``configure`` on, they are switched to ``baud``."""
        self.port_name = port
        self.auto_baud = auto_baud
        self.baud = int(baud)
        self.ids = self._check_ids(ids)
        self._id_set = frozenset(self.ids)
        self.registry = registry or default_registry()
        if isinstance(models, str):
            wanted: dict[int, ServoModel] = {i: self.registry.model(models) for i in self.ids}
        else:
            wanted = {int(i): self.registry.model(name) for i, name in (models or {}).items()}
        for sid, model in wanted.items():
            if model.protocol != self.protocol:
                raise UserError(f"servo {sid}: {model.name} is a {model.protocol} servo, not {self.protocol}")
        self._wanted_models = wanted
        self.models: dict[int, ServoModel] = {}
        self.margin_ms = float(margin_ms) if margin_ms is not None else (
            PTY_MARGIN_MS if _is_pty(port) else DEFAULT_MARGIN_MS)
        self.configure = configure
        self.return_delay_us = float(return_delay_us)   # what ``configure`` writes where it differs
        self.warn: Warn = warn or _stderr_warn
        self.warnings: list[str] = []
        self.sysfs_root = sysfs_root
        self.stats = BusStats()
        self.is_open = False
        self._lock = threading.RLock()
        self._decoders: dict[frozenset[StateField], dict[int, StateDecoder]] = {}
        self._goal_limits: dict[int, tuple[int, int]] = {}
        self._goal_encoders: dict[int, _GoalEncoder] = {}
        self._goal_plans: dict[tuple[int, ...], _GoalPlan | None] = {}
        self._goal_generation = 0   # bumped when goal limits or servos change (prepared goals go stale)
        self.latency_ms: float | None = None
        self._port_lock: PortLock | None = None
        self.after_reboot: list[Callable[[int], None]] = []   # called with the id once a rebooted servo answers

    # ------------------------------------------------------------------ hooks (per vendor)
    @abc.abstractmethod
    def _make_port(self, name: str) -> QuietPort: ...

    @abc.abstractmethod
    def _make_packet_handler(self) -> PacketHandler: ...

    @abc.abstractmethod
    def _result_error(self, result: int) -> type[BusError]:
        """``ReplyTimeout``, ``CorruptReply`` or plain ``BusError`` for an SDK result code that is not success."""

    #: the SDK's result code for a corrupt reply (the two SDKs number it differently)
    rx_corrupt_code: int = -1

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

    @abc.abstractmethod
    def _ping_model(self, servo_id: int) -> int | None:
        """Model number of ``servo_id`` (raw from the servo), None if it does not answer."""

    @abc.abstractmethod
    def _identify(self, servo_id: int, model_number: int) -> ServoModel | None: ...

    def model_number_text(self, servo_id: int, raw: int, model: ServoModel | None) -> str:
        """The model number check's finding, for messages (a driver may add the raw bytes)."""
        return f"model number {raw}"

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

    @abc.abstractmethod
    def _sync_read_each(self, ids: Sequence[int], start: int, length: int,
                        while_waiting: Callable[[], None] | None, on_reply: BlockSink) -> None:
        """One sync read, each servo's block handed to ``on_reply`` as soon as its reply is
        checked, in ``ids`` order; BusError naming the servo on any failure."""

    def _sync_read_raw(self, ids: Sequence[int], start: int, length: int,
                       while_waiting: Callable[[], None] | None = None) -> list[tuple[bytes, int]]:
        """One sync read as ``(data, status error byte)`` per id in order, or BusError naming the servo."""
        out: list[tuple[bytes, int]] = []

        def keep(sid: int, buffer: bytes, offset: int, status: int) -> None:
            out.append((buffer[offset:offset + length], status))
        self._sync_read_each(ids, start, length, while_waiting, keep)
        return out

    @abc.abstractmethod
    def _alarm_bits(self, servo_id: int, status_error: int) -> int:
        """Hardware-error bits of a servo given the error byte of its status packet."""

    @abc.abstractmethod
    def _command_error(self, status_error: int) -> str | None:
        """What the servo refused (instruction/range/access error), None if it did not refuse."""

    def _after_open(self) -> None:
        """Per-vendor setup once servos are identified (e.g. the fast sync read probe)."""

    def _eeprom_unlock(self, servo_id: int) -> None:
        """Feetech needs its Lock register cleared before EEPROM writes; Dynamixel does not."""

    def _eeprom_lock(self, servo_id: int) -> None: ...

    # ------------------------------------------------------------------ lifecycle
    def _check_ids(self, ids: Iterable[int]) -> tuple[int, ...]:
        out: list[int] = []
        for i in ids:
            try:
                sid = operator.index(i)
            except TypeError:
                raise UserError(f"servo id must be an integer, got {i!r}") from None
            if not 0 <= sid <= self.max_id:
                raise UserError(f"servo id {sid} is outside 0..{self.max_id} for {self.protocol}")
            if sid in out:
                raise UserError(f"servo id {sid} is listed twice")
            out.append(sid)
        return tuple(out)

    def _note(self, message: str) -> None:
        self.warnings.append(message)
        self.warn(message)

    def open(self) -> None:
        if self.is_open:
            return
        if self.baud not in self.sdk_baud_rates:
            rates = ", ".join(str(b) for b in self.sdk_baud_rates)
            raise UserError(f"baud {self.baud} is not supported by the {self.protocol} SDK; use one of: {rates}")
        if not os.path.exists(self.port_name):
            raise UserError(f"cannot open port {self.port_name}: no such device")
        self._port_lock = acquire_port_lock(self.port_name)   # PortBusy if another program has it
        try:
            self._open_port()
        except BaseException:
            self._release_port_lock()
            raise

    def _release_port_lock(self) -> None:
        lock, self._port_lock = self._port_lock, None
        if lock is not None:
            lock.release()

    def _open_port(self) -> None:
        self._port = self._make_port(self.port_name)
        self._ph = self._make_packet_handler()
        root = self.sysfs_root
        latency = read_latency_timer_ms(self.port_name, root) if root else read_latency_timer_ms(self.port_name)
        self.latency_ms = float(latency) if latency is not None else None
        self._port.configure_timing(self.latency_ms or 0.0, self.margin_ms)
        self._port.baudrate = self.baud
        try:
            ok = self._port.setBaudRate(self.baud)
        except (serial.SerialException, OSError) as err:
            raise UserError(f"cannot open port {self.port_name}: {_reason(err)}") from None
        if not ok:
            raise UserError(f"cannot open port {self.port_name} at {self.baud} baud")
        self.is_open = True
        _LIVE_BUSES[id(self)] = self
        try:
            # Whatever a previous user of the port left on the line is not an answer to us.
            with self._lock:
                self._port.drain(quiet_ms=2.0 + 2.0 * (self.latency_ms or 0.0), max_ms=50.0)
            advice = (check_latency_timer(self.port_name, sysfs_root=root) if root
                      else check_latency_timer(self.port_name))
            if advice:
                self._note(advice)
            if self.ids:
                if self.auto_baud:
                    self._find_baud()
                self._identify_all()
                if self.configure:
                    self._configure_servos()
                self._after_open()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        _LIVE_BUSES.pop(id(self), None)
        if not self.is_open:
            self._release_port_lock()
            return
        self.is_open = False
        with self._lock:
            port = self._port
            if port.ser is not None:
                try:
                    port.closePort()
                except (OSError, serial.SerialException) as err:  # its device vanished: say so, carry on
                    self.warnings.append(f"closing {self.port_name}: {_reason(err)}")
        self._release_port_lock()

    def _require_open(self) -> None:
        if not self.is_open:
            raise BusError(f"{self.protocol} bus on {self.port_name} is not open")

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

    def _at_open(self, fn: Callable[..., Any], *args: Any, attempts: int = OPEN_PING_ATTEMPTS) -> Any:
        """One configuration transaction (a register read or an idempotent write: opening, torque,
        setup). Not realtime, so a lost or corrupt reply is retried, as a slow first ping is: a hand
        on a noisy line must still start (and still stop)."""
        for attempt in range(attempts):
            try:
                return fn(*args)
            except TRANSIENT_ERRORS:
                if attempt == attempts - 1:
                    raise
        raise AssertionError("unreachable")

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

    # ------------------------------------------------------------------ SDK call wrapper
    def _sdk(self, fn: Callable[..., Any], *args: Any) -> Any:
        """One SDK call under the bus lock; ``is_using`` can never stay stuck, OS errors become
        ``PortVanished``."""
        port = self._port
        with self._lock:
            port.is_using = False
            try:
                return fn(*args)
            except PortVanished as err:
                self._count_vanished(err)
                raise
            except (OSError, serial.SerialException) as err:
                raise self._port_error(err) from err
            finally:
                port.is_using = False

    def _count_vanished(self, err: PortVanished) -> None:
        self.stats.errors += 1
        self.stats.last_error = str(err)

    def _port_error(self, err: BaseException) -> PortVanished:
        """The port itself failed (adapter unplugged, emulator gone): count it, name the port."""
        vanished = err if isinstance(err, PortVanished) else PortVanished(self.port_name, _reason(err))
        self._count_vanished(vanished)
        return vanished

    def _fail(self, result: int, servo_id: int | None, what: str, error: type[BusError] | None = None,
              drain: bool = True) -> BusError:
        """Count a failed transaction, drain late bytes (``drain``: unless the whole reply is known
        to be in), and build the BusError to raise (``error``: its class, else from ``result``)."""
        error = error or self._result_error(result)
        stats = self.stats
        stats.errors += 1
        if issubclass(error, ReplyTimeout):
            stats.timeouts += 1
        elif issubclass(error, CorruptReply):
            stats.corrupt += 1
        if servo_id is not None:
            stats.per_servo_errors[servo_id] = stats.per_servo_errors.get(servo_id, 0) + 1
        detail = self._ph.getTxRxResult(result) if result else ""
        who = f"servo {servo_id}" if servo_id is not None else self.port_name
        if issubclass(error, ReplyTimeout):
            message = f"{who}: no reply to {what} (timeout)"
        elif issubclass(error, CorruptReply):
            message = f"{who}: corrupt reply to {what}"
        else:
            message = f"{who}: {what} failed"
        if detail:
            message += f" {detail}"
        stats.last_error = message
        if self.is_open and drain:
            self._drain_late_replies()
        return error(message, servo_id=servo_id)

    def _drain_late_replies(self) -> None:
        """After a failed transaction, drop whatever still arrives until the line is quiet, so a late
        reply is thrown away here instead of being taken as the answer to the next request (which
        would be one transaction stale). If the reply had started, its end was a silence of one gap
        (or a bad packet, the rest of which is on its way): quiet for one gap is enough. If nothing
        came at all, the whole reply may still be late: quiet for one timeout margin."""
        port = self._port
        gap = port.gap_ms
        with self._lock:
            if port.gap_ended:     # the reply ended in a silence of one gap: nothing more is coming
                port.discard_input()
            elif port.heard_at is not None:
                port.drain(quiet_ms=gap, max_ms=max(4.0 * gap, port.remaining_ms() + gap))
            else:
                quiet = self.margin_ms + 2.0 * (self.latency_ms or 0.0)
                port.drain(quiet_ms=quiet, max_ms=4.0 * quiet)

    def _model(self, servo_id: int) -> ServoModel:
        try:
            return self.models[servo_id]
        except KeyError:
            on_bus = ", ".join(map(str, self.ids)) or "none"
            raise ValueError(f"servo {servo_id} is not on this bus (ids: {on_bus})") from None

    # ------------------------------------------------------------------ registers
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

    # ------------------------------------------------------------------ Bus interface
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

    def set_goal_limits(self, limits: Mapping[int, tuple[int, int]]) -> None:
        checked = {}
        for sid, (lo, hi) in limits.items():
            self._model(sid)
            if lo > hi:
                raise ValueError(f"servo {sid}: goal limits {lo}..{hi} are empty")
            checked[sid] = (int(lo), int(hi))
        self._goal_limits = checked
        self._goal_plans.clear()
        self._goal_generation += 1

    def write_goals(self, goals: Mapping[int, int]) -> None:
        """Sync-write goal positions (signed ticks). Nothing is sent if any goal is refused."""
        self._require_open()
        if not goals:
            return
        self._send_goals(*self._encode_goals(goals))

    def prepare_goals(self, goals: Mapping[int, int]) -> PreparedGoals:
        """Goals checked and encoded now (the whole packet, CRC included, where the packet handler
        builds one); ``write_prepared`` then only writes it. Tied to the goal limits and servos of
        this moment: if either changes before the send, the goals are encoded again."""
        self._require_open()
        goals = dict(goals)
        if not goals:
            return PreparedGoals(goals)
        address, size, param = self._encode_goals(goals)
        build = getattr(self._ph, "build_sync_write", None)
        packet = build(address, size, param) if build is not None else None
        return PreparedGoals(goals, (self._goal_generation, address, size, param, packet))

    def write_prepared(self, prepared: PreparedGoals) -> None:
        wire = prepared.wire
        if not isinstance(wire, tuple) or wire[0] != self._goal_generation:
            self.write_goals(prepared.goals)   # limits or servos changed since (or nothing to send)
            return
        _, address, size, param, packet = wire
        if packet is None:
            self._send_goals(address, size, param)
        else:
            self._send_goals_with(lambda port: self._ph.send_broadcast(port, packet))

    def _encode_goals(self, goals: Mapping[int, int]) -> tuple[int, int, list[int] | bytes]:
        """(address, size, sync-write parameters) for ``goals``; the errors ``write_goals`` documents."""
        ids = tuple(goals)
        try:
            plan = self._goal_plans[ids]
        except KeyError:
            plan = self._goal_plans[ids] = self._goal_plan(ids)
        if plan is not None:
            values = list(goals.values())
            for value, lo, hi in zip(values, plan.lo, plan.hi, strict=True):
                if not lo <= value <= hi:
                    break     # the per-servo path below names the goal and the limit it breaks
            else:
                flat = plan.flat.copy()
                flat[1::2] = values
                try:
                    return plan.address, plan.size, plan.body.pack(*flat)
                except struct.error:
                    pass      # not an int: the per-servo path raises the TypeError
        encoders = self._goal_encoders
        limits = self._goal_limits
        param: list[int] = []
        enc = None
        for sid, goal in goals.items():
            enc = encoders.get(sid) or self._goal_encoder(sid)
            goal = operator.index(goal)
            lim = limits.get(sid)
            if lim is not None and not lim[0] <= goal <= lim[1]:
                raise GoalLimitError(sid, goal, lim[0], lim[1])
            _, reg_codec, lo, hi, mask, codec, size, order = enc
            word = ((codec or reg_codec).encode_word(goal) if codec is not None or not lo <= goal <= hi
                    else goal & mask)
            param.append(sid)
            param += word.to_bytes(size, order)
        assert enc is not None
        return enc.address, enc.size, param

    def _send_goals(self, address: int, size: int, param: list[int] | bytes) -> None:
        """One sync write of encoded goals (id, value bytes per servo); no reply comes."""
        self._send_goals_with(lambda port: self._ph.syncWriteTxOnly(port, address, size, param, len(param)))

    def _send_goals_with(self, send: Callable[[QuietPort], int]) -> None:
        """Run ``send(port)`` (an SDK-style call returning its result code) as the goals' sync write:
        port claimed and released whatever happens, no input flush (no reply comes), errors named."""
        self.stats.transactions += 1
        port = self._port
        with self._lock:
            port.is_using = False
            port.keep_input = True   # no reply comes; the next read discards stale input itself
            try:
                result = send(port)
            except PortVanished as err:
                self._count_vanished(err)
                raise
            except (OSError, serial.SerialException) as err:
                raise self._port_error(err) from err
            finally:
                port.keep_input = False
                port.is_using = False
        if result != 0:
            raise self._fail(result, None, "sync write of goal positions")

    def _goal_plan(self, ids: tuple[int, ...]) -> _GoalPlan | None:
        """How to pack goals for exactly these servos in one ``struct`` call, or None when the
        per-servo path is needed (sign-magnitude words, mixed addresses or sizes). ``lo``/``hi``
        are each servo's codec range narrowed by its goal limits."""
        encs = [self._goal_encoders.get(sid) or self._goal_encoder(sid) for sid in ids]
        address, size, order = encs[0].address, encs[0].size, encs[0].order
        fmt = {1: "b", 2: "h", 4: "i"}.get(size)
        if fmt is None or any(e.slow_codec is not None or (e.address, e.size, e.order) != (address, size, order)
                              for e in encs):
            return None
        lo, hi = [], []
        for sid, enc in zip(ids, encs, strict=True):
            c_lo, c_hi = enc.lo, enc.hi
            lim = self._goal_limits.get(sid)
            if lim is not None:
                c_lo, c_hi = max(c_lo, lim[0]), min(c_hi, lim[1])
            # struct's signed format takes the two's-complement range; an unsigned codec's upper half
            # would not fit it, so such servos keep the per-servo path
            if c_lo < -(1 << (8 * size - 1)) or c_hi >= 1 << (8 * size - 1):
                return None
            lo.append(c_lo)
            hi.append(c_hi)
        flat: list[int] = [0] * (2 * len(ids))
        flat[0::2] = ids
        body = struct.Struct(("<" if order == "little" else ">") + ("B" + fmt) * len(ids))
        return _GoalPlan(address, size, body, tuple(lo), tuple(hi), flat)

    def _goal_encoder(self, servo_id: int) -> _GoalEncoder:
        """Goal Position of one servo, precompiled. Two's complement and unsigned words need only
        the range check and a mask (out of range, the codec raises its own error); sign-magnitude
        ones go through the codec (``slow_codec`` set). Cached per servo; cleared when the servos
        change."""
        reg = self._model(servo_id).table[Reg.GOAL_POSITION]
        codec = reg.codec
        lo, hi = codec.value_range
        slow = codec if codec.encoding is Encoding.SIGN_MAGNITUDE else None
        enc = _GoalEncoder(reg.address, codec, lo, hi, (1 << (8 * reg.size)) - 1, slow, reg.size,
                           "big" if codec.big_endian else "little")
        self._goal_encoders[servo_id] = enc
        return enc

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

    def reboot(self, servo_id: int) -> None:
        raise self._unsupported("reboot")

    # ------------------------------------------------------------------ configuration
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

    # ------------------------------------------------------------------ baud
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


def _is_pty(port: str) -> bool:
    """A pseudo-terminal (an emulator process, not firmware, answers there)."""
    return os.path.realpath(port).startswith("/dev/pts/")


def format_ids(ids: Sequence[int]) -> str:
    """1,2,3,5 -> "1-3, 5"."""
    ids = sorted(ids)
    parts: list[str] = []
    start = prev = ids[0]
    for i in [*ids[1:], None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        parts.append(f"{start}-{prev}" if prev > start + 1 else (f"{start}, {prev}" if prev > start else f"{start}"))
        if i is not None:
            start = prev = i
    return ", ".join(parts)


def _reason(err: BaseException) -> str:
    if isinstance(err, OSError) and err.strerror:
        return err.strerror
    text = str(err)
    # pyserial: "could not open port /dev/x: [Errno 2] No such file or directory: '/dev/x'"
    if "] " in text:
        text = text.split("] ", 1)[1].split(":", 1)[0]
    return text
