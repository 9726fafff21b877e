"""Servo bus drivers: one small interface (base.Bus) and one implementation per vendor SDK.

``open_bus`` picks the driver, takes servo ids, models, protocol and baud from a hand config when
one is given (its ``bus`` section and its servos' wiring), opens the port and returns a ready bus
(use it as a context manager to close it).
Stands apart from the hand model: may import only config, formats, errors and names; play and above use it.
"""
from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

from controller.bus.base import (
    ALL_STATE_FIELDS,
    Bus,
    BusError,
    BusStats,
    CorruptReply,
    GoalLimitError,
    PortVanished,
    ReplyTimeout,
    ServoAlarm,
    ServoInfo,
    ServoMissing,
    ServoState,
    StateField,
    Unsupported,
    live_buses,
)
from controller.bus.tables import OperatingMode, Reg
from controller.config.bus import PROTOCOLS
from controller.config.handconfig import HandConfig, load_hand_config
from controller.errors import UserError

__all__ = [
    "ALL_STATE_FIELDS", "PROTOCOLS", "Bus", "BusError", "BusStats", "CorruptReply", "GoalLimitError", "OperatingMode",
    "PortVanished", "Reg", "ReplyTimeout", "ServoAlarm", "ServoInfo", "ServoMissing", "ServoState", "StateField",
    "Unsupported", "best_baud", "live_buses", "open_bus",
]


class HasHandConfig(Protocol):
    """Anything that carries a hand config (a ``HandModel``)."""

    @property
    def config(self) -> HandConfig: ...


HandArg = HandConfig | HasHandConfig | str | os.PathLike[str]


def hand_config(hand: HandArg) -> HandConfig:
    """The hand config itself, of a hand model, or read from a path."""
    if isinstance(hand, HandConfig):
        return hand
    if isinstance(hand, (str, os.PathLike)):
        return load_hand_config(hand)
    return hand.config


def best_baud(protocol: str, models: Mapping[int, str] | str | None, ids: Sequence[int]) -> int:
    """The highest rate that every configured model and the SDK support (the servos must be named)."""
    from controller.bus.cliargs import sdk_baud_rates
    from controller.bus.tables import default_registry

    registry = default_registry()
    names = {models} if isinstance(models, str) else set((models or {}).values())
    if not names:
        raise UserError('baud "max" needs the servo models (a hand config or models=)')
    rates = set(sdk_baud_rates(protocol))
    for name in names:
        rates &= set(registry.model(name).baud_rates)
    if not rates:
        raise UserError(f"servo models {', '.join(sorted(names))} share no baud rate the {protocol} SDK can open")
    return max(rates)


def open_bus(
    protocol: str | None = None,
    port: str | None = None,
    baud: int | str | None = None,
    ids: Sequence[int] | None = None,
    hand: HandArg | None = None,
    *,
    models: Mapping[int, str] | str | None = None,
    fast_read: bool | None = None,
    configure: bool = True,
    margin_ms: float | None = None,
    warn: Any = None,
    **options: Any,
) -> Bus:
    """Open a servo bus and return it ready to use.

    ``hand`` (a ``HandConfig``, a ``HandModel`` or a path) supplies protocol and baud (its ``bus``
    section) and the ids and models (its servos' wiring) where the arguments leave them None.
    ``models`` (one name or ``{id: name}``) is checked against what the servos report. ``configure``
    sets Return Delay Time (the hand's ``bus.return_delay_us``, else 0) and full status replies
    where they differ.
    ``baud="max"``: the highest rate every model and the SDK support; servos found at another rate
    (``auto_baud=True`` searches for them) are switched to it, one servo first, verified.
    ``fast_read`` (Dynamixel): None probes Fast Sync Read once and uses it if every servo answers.
    Raises UserError for bad arguments or a port that cannot be opened, BusError for a servo that
    does not answer.
    """
    config = hand_config(hand) if hand is not None else None
    section = config.bus if config is not None else None
    wiring = config.wiring if config is not None else None
    protocol = protocol or (section.protocol if section is not None else None)
    if protocol not in PROTOCOLS:
        raise UserError(f"unknown protocol {protocol!r}; expected one of: {', '.join(PROTOCOLS)}")
    if port is None:
        raise UserError("no port given")
    if baud is None:
        baud = section.baud if section is not None else 1_000_000
    ids = list(ids) if ids is not None else list(wiring.ids if wiring is not None else ())
    if models is None and wiring is not None:
        models = {i: m for i, m in wiring.models.items() if i in ids}
    if baud == "max":
        baud = best_baud(protocol, models, ids)
        options.setdefault("auto_baud", True)
    elif isinstance(baud, bool) or not isinstance(baud, int):
        raise UserError(f"baud must be a rate in bits per second or \"max\", got {baud!r}")
    if section is not None:
        options.setdefault("return_delay_us", section.return_delay_us)
    kwargs: dict[str, Any] = dict(models=models, configure=configure, warn=warn, **options)
    if margin_ms is not None:
        kwargs["margin_ms"] = margin_ms
    bus: Bus
    if protocol == "dynamixel":
        from controller.bus.dynamixel import DynamixelBus

        bus = DynamixelBus(port, baud, ids, fast_read=fast_read, **kwargs)
    else:
        from controller.bus.feetech import FeetechBus

        if fast_read:
            raise UserError("Feetech servos have no fast sync read")
        bus = FeetechBus(port, baud, ids, **kwargs)
    bus.open()
    return bus
