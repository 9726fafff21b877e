"""The ``--record FILE.csv`` writer: one row per loop tick, cheap to append, formatted in idle time.

Columns (docs/design.md §4): ``t`` (s, loop time relative to the start of the motion: negative during
the startup ramp), ``<channel>.u`` and ``<channel>.deg`` for every channel (the target posture the
loop was asked for, after constraints and back-off, like ``handctl render``), then per servo
``servo<ID>.goal`` (ticks written) and ``servo<ID>.present`` (ticks read; empty on ticks without
feedback). The tick only appends references to a list; rows are formatted and written when the
loop has slack before its next deadline (``drain``) and at the end (``close``).

The file is created at its name with ``O_CREAT|O_EXCL|O_NOFOLLOW`` (``safe_write.create_exclusive``):
never through a link, an existing file only with ``force``; a killed run leaves its rows so far.

``watch(backoff_log)`` (play) adds ``FILE.events.csv`` beside it, created the same way: one row per
load back-off start and end (``t,servo,event,load,threshold``; ``t`` the tick the loop recorded
next, ``load`` the triggering load at a start, the peak at an end), written with the tick rows.
"""
from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from controller.formats.safe_write import create_exclusive
from controller.names import CHANNELS
from controller.play.backoff import BackoffEvent, BackoffLog

ThetaToU = Callable[[Sequence[float]], Sequence[float]]


EVENTS_HEADER = ("t", "servo", "event", "load", "threshold")


def events_path(record_path: str) -> str:
    """``run.csv`` -> ``run.events.csv`` (the back-off events beside a record)."""
    stem = record_path[:-4] if record_path.lower().endswith(".csv") else record_path
    return stem + ".events.csv"


def goals_outside_limits(path: str | os.PathLike[str], limits: dict[int, tuple[int, int]]) -> int:
    """How many goals in a ``--record`` CSV lie outside their servo's ``(min, max)`` ticks (0 in every
    run handctl makes: the check of a recording against the calibration)."""
    with Path(path).open(newline="") as fh:
        rows = csv.reader(fh)
        header = next(rows)
        cols = [(header.index(f"servo{sid}.goal"), lo, hi) for sid, (lo, hi) in limits.items()]
        return sum(1 for row in rows for col, lo, hi in cols if not lo <= int(row[col]) <= hi)


def record_header(servo_ids: Sequence[int], channels: Sequence[str] = CHANNELS) -> list[str]:
    cols = ["t"]
    for name in channels:
        cols += [f"{name}.u", f"{name}.deg"]
    for sid in servo_ids:
        cols += [f"servo{sid}.goal", f"servo{sid}.present"]
    return cols


class Recorder:
    """Buffers tick rows and writes them as CSV."""

    def __init__(self, path: str | os.PathLike[str], servo_ids: Sequence[int], u_from_theta: ThetaToU,
                 force: bool = False, channels: Sequence[str] = CHANNELS) -> None:
        self.path = os.fspath(path)
        self.servo_ids = tuple(servo_ids)
        self._u = u_from_theta
        self._pending: list[tuple[float, Sequence[float], Sequence[int], Sequence[int | str] | None]] = []
        self._fh: io.TextIOWrapper = create_exclusive(self.path, force, "--record", buffering=1 << 20)
        self._fh.write(",".join(record_header(self.servo_ids, channels)) + "\n")
        self.rows = 0
        self._events: list[BackoffEvent] | None = None     # the watched log's events
        self._seen = 0
        self._stamped: list[tuple[float, BackoffEvent]] = []
        self._events_fh: io.TextIOWrapper | None = None

    def watch(self, log: BackoffLog, force: bool = False) -> None:
        """Record ``log``'s back-off events in ``FILE.events.csv`` (created now, header only)."""
        self._events_fh = create_exclusive(events_path(self.path), force, "--record (its events file)")
        self._events_fh.write(",".join(EVENTS_HEADER) + "\n")
        self._events = log.events

    def record(self, t: float, theta_deg: Sequence[float], goals: Sequence[int],
               presents: Sequence[int | str] | None) -> None:
        """Append one tick (the caller must not mutate the lists afterwards)."""
        self._pending.append((t, theta_deg, goals, presents))
        events = self._events
        if events is not None and len(events) > self._seen:
            self._stamped.extend((t, e) for e in events[self._seen:])
            self._seen = len(events)

    @property
    def pending(self) -> int:
        return len(self._pending)

    def _format(self, row: tuple[float, Sequence[float], Sequence[int], Sequence[int | str] | None]) -> str:
        t, theta, goals, presents = row
        u = self._u(theta)
        parts = [f"{t:.6f}"]
        for a, b in zip(u, theta, strict=True):
            parts.append(f"{a:.6f}")
            parts.append(f"{b:.4f}")
        if presents is None:
            for g in goals:
                parts.append(str(g))
                parts.append("")
        else:
            for g, p in zip(goals, presents, strict=True):
                parts.append(str(g))
                parts.append(str(p))
        return ",".join(parts) + "\n"

    def drain(self, budget_rows: int) -> None:
        """Format and write up to ``budget_rows`` pending rows (the loop calls this when it has slack)."""
        n = min(budget_rows, len(self._pending))
        if n <= 0:
            return
        rows, self._pending = self._pending[:n], self._pending[n:]
        self._fh.write("".join(self._format(r) for r in rows))
        self.rows += n
        self._write_events()

    def _write_events(self) -> None:
        if self._events_fh is None or not self._stamped:
            return
        stamped, self._stamped = self._stamped, []
        self._events_fh.write("".join(f"{t:.6f},{e.servo},{e.kind.value},{e.load:.4f},{e.threshold:g}\n"
                                      for t, e in stamped))
        self._events_fh.flush()

    def close(self) -> None:
        if self._fh.closed:
            return
        self.drain(len(self._pending))
        self._write_events()
        self._fh.close()
        if self._events_fh is not None:
            self._events_fh.close()
