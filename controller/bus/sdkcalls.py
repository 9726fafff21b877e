"""The SDK call wrapper of ``SdkBus``: every SDK call under the bus lock, port failures as
``PortVanished``, failed transactions counted, named and their late bytes drained, and the retry of
configuration transactions.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import serial

from controller.bus.base import TRANSIENT_ERRORS, BusError, CorruptReply, PortVanished, ReplyTimeout
from controller.bus.sdkcore import OPEN_PING_ATTEMPTS, SdkCore, _reason


class SdkCalls(SdkCore):
    """SDK calls, failures and their counters."""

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
