"""Error types that map onto the CLI's exit codes (docs/design.md §4).

A ``UserError`` is a problem in a file or flag the user gave: it prints as one line
``FILE:LINE: message`` and exits 1. A ``BusFault`` is a bus or hardware fault that stopped a
run safely: exit 3.
"""
from __future__ import annotations

EXIT_OK = 0
EXIT_INVALID = 1
EXIT_USAGE = 2
EXIT_BUS_FAULT = 3


class UserError(Exception):
    """A bad input file or flag; ``str()`` is the one line the user sees."""

    def __init__(self, message: str, file: str | None = None, line: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line

    def __str__(self) -> str:
        if self.file is None:
            return self.message
        if self.line is None:
            return f"{self.file}: {self.message}"
        return f"{self.file}:{self.line}: {self.message}"


class BusFault(Exception):
    """A bus or servo fault that made the controller stop the hand safely (exit 3)."""

    def __init__(self, message: str, servo_id: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.servo_id = servo_id
        self.result: object | None = None     # the run's LoopResult, when the realtime loop raised it

    def __str__(self) -> str:
        if self.servo_id is None:
            return self.message
        return f"servo {self.servo_id}: {self.message}"


class PortBusy(UserError):
    """Another program has the serial port open (exit 1: the user picked a port in use; nothing
    was sent). ``str()`` is the one line "port busy: PORT used by PID N"."""

    def __init__(self, port: str, pid: int | None) -> None:
        who = f"PID {pid}" if pid is not None else "another program"
        super().__init__(f"port busy: {port} used by {who}")
        self.port = port
        self.pid = pid
