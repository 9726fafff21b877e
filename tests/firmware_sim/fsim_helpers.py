"""Helpers shared by the firmware_sim tests: SDK ports on an emulator, raw packet I/O."""
from __future__ import annotations

import os
import select
import time
from collections.abc import Iterator
from contextlib import contextmanager

import dynamixel_sdk as dxl
import scservo_sdk as scs

# The emulator is a Python process that shares the CPUs with the tests, unlike servo firmware; the
# SDKs' own reply timeouts (about twice a 16 ms latency timer) assume a device that always runs. The
# tests' SDK ports wait this much longer, so a busy machine delays a test instead of failing it; the
# packets exchanged are the same.
SCHEDULING_MARGIN_MS = 250.0


class _WithMargin:
    """A vendor SDK's PortHandler whose packet timeouts get the scheduling margin (mixed in first)."""

    packet_timeout: float

    def setPacketTimeout(self, packet_length: int) -> None:  # the SDK's method names
        super().setPacketTimeout(packet_length)  # type: ignore[misc]
        self.packet_timeout += SCHEDULING_MARGIN_MS

    def setPacketTimeoutMillis(self, msec: float) -> None:
        super().setPacketTimeoutMillis(msec)  # type: ignore[misc]
        self.packet_timeout += SCHEDULING_MARGIN_MS


class _DxlPort(_WithMargin, dxl.PortHandler):
    pass


class _FeePort(_WithMargin, scs.PortHandler):
    pass


@contextmanager
def dxl_port(path: str, baud: int = 1_000_000,
             margin: bool = True) -> Iterator[tuple[dxl.PortHandler, dxl.Protocol2PacketHandler]]:
    """A Dynamixel SDK port; `margin=False` keeps the SDK's own reply timeout (for timeout tests)."""
    port = _DxlPort(path) if margin else dxl.PortHandler(path)
    assert port.openPort()
    if baud != 1_000_000:
        assert port.setBaudRate(baud)
    try:
        yield port, dxl.PacketHandler(2.0)
    finally:
        port.closePort()


@contextmanager
def fee_port(path: str, end: int = 0) -> Iterator[tuple[scs.PortHandler, object]]:
    """A Feetech port; `end` 0 = STS/SMS little-endian, 1 = SCS big-endian (a module global!)."""
    port = _FeePort(path)
    ph = scs.PacketHandler(end)
    assert port.openPort() and port.setBaudRate(1_000_000)
    try:
        yield port, ph
    finally:
        port.closePort()
        scs.PacketHandler(0)      # restore the SDK's global byte order for other tests


def raw_exchange(path: str, packet: bytes, wait_s: float = 0.05) -> bytes:
    """Write raw bytes to the emulator's pty and collect what comes back within wait_s."""
    import termios
    import tty

    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        attrs = termios.tcgetattr(fd)
        attrs[4] = attrs[5] = termios.B1000000
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
        termios.tcflush(fd, termios.TCIFLUSH)
        os.write(fd, packet)
        out = b""
        deadline = time.monotonic() + wait_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            r, _, _ = select.select([fd], [], [], left)
            if r:
                out += os.read(fd, 4096)
        return out
    finally:
        os.close(fd)
