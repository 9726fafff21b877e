"""The base of ``SdkBus``: its state, the per-vendor hooks, servo ids and models.

``SdkBus`` is built in layers, one job each, every layer a subclass of the one before:
``sdkcore`` (state, hooks, ids) → ``sdkcalls`` (the SDK call wrapper, failures and their
counters) → ``sdkregisters`` (one register) → ``sdkread`` (sync reads of state) → ``sdkgoals``
(sync writes of goals) → ``sdksettings`` (modes, limits, torque, EEPROM guards) → ``sdkidentify``
(finding and setting up the servos) → ``sdkbaud`` (baud rates) → ``serialbus.SdkBus`` (open and
close). The vendor drivers subclass ``SdkBus``.
"""
from __future__ import annotations

import abc
import operator
import os
import struct
import sys
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

from controller.bus.base import Bus, BusError, BusStats, StateField
from controller.bus.codecs import Codec
from controller.bus.portlock import PortLock
from controller.bus.sdkport import DEFAULT_MARGIN_MS, PTY_MARGIN_MS
from controller.bus.sdktypes import PacketHandler, QuietPort
from controller.bus.state import BlockSink, StateDecoder
from controller.bus.tables import ServoModel, TableRegistry, default_registry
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


class SdkCore(Bus):
    """A servo bus on a vendor SDK: its state and the hooks each vendor driver provides."""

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

    @abc.abstractmethod
    def _ping_model(self, servo_id: int) -> int | None:
        """Model number of ``servo_id`` (raw from the servo), None if it does not answer."""

    @abc.abstractmethod
    def _identify(self, servo_id: int, model_number: int) -> ServoModel | None: ...

    def model_number_text(self, servo_id: int, raw: int, model: ServoModel | None) -> str:
        """The model number check's finding, for messages (a driver may add the raw bytes)."""
        return f"model number {raw}"

    @abc.abstractmethod
    def _sync_read_each(self, ids: Sequence[int], start: int, length: int,
                        while_waiting: Callable[[], None] | None, on_reply: BlockSink) -> None:
        """One sync read, each servo's block handed to ``on_reply`` as soon as its reply is
        checked, in ``ids`` order; BusError naming the servo on any failure."""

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

    def _require_open(self) -> None:
        if not self.is_open:
            raise BusError(f"{self.protocol} bus on {self.port_name} is not open")

    def _model(self, servo_id: int) -> ServoModel:
        try:
            return self.models[servo_id]
        except KeyError:
            on_bus = ", ".join(map(str, self.ids)) or "none"
            raise ValueError(f"servo {servo_id} is not on this bus (ids: {on_bus})") from None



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
