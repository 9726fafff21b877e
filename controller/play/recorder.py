"""The ``--record FILE`` writer: one row per loop tick, cheap to append, formatted in idle time.

Columns (docs/design.md §4): ``t`` (s, loop time relative to the start of the motion: negative during
the startup ramp), ``<channel>.u`` and ``<channel>.deg`` for every channel (the target posture the
loop was asked for, after constraints and back-off, like ``handctl render``), then per servo
``servo<ID>.goal`` (ticks written) and ``servo<ID>.present`` (ticks read; empty on ticks without
feedback). The tick only appends references to a list; rows are formatted and written when the
loop has slack before its next deadline (``drain``) and at the end (``close``).

The file is created at its name with ``O_CREAT|O_EXCL|O_NOFOLLOW`` (``safe_write.create_exclusive``):
never through a link, an existing file only with ``force``; a killed run leaves its rows so far.

By the file's suffix (``controller.formats.tables``): ``.npz`` or ``.parquet`` (the [parquet] extra)
hold the same columns by the same names as float64 (an empty ``present`` is NaN); anything else is
CSV. A binary record's rows go, as they are drained, to an anonymous spool file beside it (raw
float64 rows: nothing is kept in memory), and the table is written from the spool at ``close``
(which every ending of a run reaches; a killed process leaves the file empty).

``watch(backoff_log)`` (play) adds ``FILE.events.csv`` beside it, created the same way: one row per
load back-off start and end (``t,servo,event,load,threshold``; ``t`` the tick the loop recorded
next, ``load`` the triggering load at a start, the peak at an end), written with the tick rows.
"""
from __future__ import annotations

import csv
import io
import os
import tempfile
import zipfile
from array import array
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, cast

import numpy as np

from controller.formats.safe_write import create_exclusive
from controller.formats.tables import TableFormat, write_table
from controller.names import CHANNELS
from controller.play.backoff import BackoffEvent, BackoffLog

ThetaToU = Callable[[Sequence[float]], Sequence[float]]


EVENTS_HEADER = ("t", "servo", "event", "load", "threshold")


def record_format(path: str | os.PathLike[str]) -> TableFormat:
    """The format a record's name asks for: ``.npz``, ``.parquet``, else CSV (as before)."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    for fmt in (TableFormat.NPZ, TableFormat.PARQUET):
        if suffix == fmt.value:
            return fmt
    return TableFormat.CSV


def events_path(record_path: str) -> str:
    """``run.csv`` (or ``run.npz``, ``run.parquet``) -> ``run.events.csv`` (the back-off events beside a record)."""
    stem = record_path
    for fmt in TableFormat:
        if record_path.lower().endswith(fmt.value):
            stem = record_path[:-len(fmt.value)]
            break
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


class _Spool:
    """A binary record's rows on their way to the table: raw float64 rows in an anonymous temp file
    beside the record, turned into columns at the end, one column in memory at a time (.npz)."""

    def __init__(self, out: IO[bytes], fmt: TableFormat, header: Sequence[str], beside: str) -> None:
        self.out = out
        self.fmt = fmt
        self.header = list(header)
        self.file = tempfile.TemporaryFile(dir=os.path.dirname(os.path.abspath(beside)))  # noqa: SIM115 (closed in finish)

    def write(self, rows: Sequence[array[float]]) -> None:
        for row in rows:
            row.tofile(self.file)

    def finish(self) -> None:
        self.file.flush()
        n = len(self.header)
        size = os.fstat(self.file.fileno()).st_size
        rows = size // (8 * n)
        table = (np.memmap(self.file, dtype=np.float64, mode="r", shape=(rows, n)) if rows
                 else np.zeros((0, n)))
        if self.fmt is TableFormat.NPZ:
            with zipfile.ZipFile(self.out, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
                for j, name in enumerate(self.header):
                    with zf.open(name + ".npy", "w", force_zip64=True) as member:
                        np.lib.format.write_array(member, np.ascontiguousarray(table[:, j]), allow_pickle=False)
        else:
            write_table(self.out, self.fmt, {name: table[:, j] for j, name in enumerate(self.header)})
        del table
        self.file.close()
        self.out.close()


class Recorder:
    """Buffers tick rows and writes them as CSV, or spools them for a .npz or .parquet table."""

    def __init__(self, path: str | os.PathLike[str], servo_ids: Sequence[int], u_from_theta: ThetaToU,
                 force: bool = False, channels: Sequence[str] = CHANNELS) -> None:
        self.path = os.fspath(path)
        self.servo_ids = tuple(servo_ids)
        self._u = u_from_theta
        self._pending: list[tuple[float, Sequence[float], Sequence[int], Sequence[int | str] | None]] = []
        self.format = record_format(self.path)
        if self.format is TableFormat.PARQUET:
            from controller.formats.tables import _pyarrow

            _pyarrow()    # the [parquet] extra, asked for before the run (one line if missing)
        header = record_header(self.servo_ids, channels)
        fh = create_exclusive(self.path, force, "--record", buffering=1 << 20)
        self._fh: io.TextIOWrapper | None = None
        self._spool: _Spool | None = None
        if self.format is TableFormat.CSV:
            self._fh = fh
            fh.write(",".join(header) + "\n")
        else:
            self._spool = _Spool(cast(IO[bytes], fh.detach()), self.format, header, self.path)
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

    def _values(self, row: tuple[float, Sequence[float], Sequence[int], Sequence[int | str] | None]) -> array[float]:
        """One row as float64 values in the header's order (an empty present is NaN)."""
        t, theta, goals, presents = row
        out = array("d", [t])
        for a, b in zip(self._u(theta), theta, strict=True):
            out.append(a)
            out.append(b)
        nan = float("nan")
        for g, p in zip(goals, presents if presents is not None else [""] * len(goals), strict=True):
            out.append(g)
            out.append(nan if p == "" else float(p))
        return out

    def drain(self, budget_rows: int) -> None:
        """Format and write up to ``budget_rows`` pending rows (the loop calls this when it has slack)."""
        n = min(budget_rows, len(self._pending))
        if n <= 0:
            return
        rows, self._pending = self._pending[:n], self._pending[n:]
        if self._fh is not None:
            self._fh.write("".join(self._format(r) for r in rows))
        elif self._spool is not None:
            self._spool.write([self._values(r) for r in rows])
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
        if (self._fh is not None and self._fh.closed) or (self._spool is not None and self._spool.out.closed):
            return
        self.drain(len(self._pending))
        self._write_events()
        if self._fh is not None:
            self._fh.close()
        elif self._spool is not None:
            self._spool.finish()
        if self._events_fh is not None:
            self._events_fh.close()
