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

The class is built in layers, one module each (see ``sdkcore``); this one opens and closes the port.
"""
from __future__ import annotations

import os

import serial

from controller.bus.base import _LIVE_BUSES
from controller.bus.latency import check_latency_timer, read_latency_timer_ms
from controller.bus.portlock import acquire as acquire_port_lock
from controller.bus.sdkbaud import SdkBaud
from controller.bus.sdkcore import _reason, format_ids
from controller.errors import UserError

__all__ = ["SdkBus", "format_ids"]   # format_ids: imported from here by the commands


class SdkBus(SdkBaud):
    """A servo bus on a vendor SDK; subclasses provide the protocol hooks."""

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

    def reboot(self, servo_id: int) -> None:
        raise self._unsupported("reboot")
