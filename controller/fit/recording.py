"""Recordings of measured joint angles (CSV) for fitting: read, check, and say exactly what is wrong.

Format: a header row, then one row per sample. Columns: ``t`` (seconds, strictly increasing) and any
of ``<channel>.deg`` for the hand's channels (docs/hands.md: the default hand's 15 such as
``index.mcp.deg``; an ORCA hand's ``wrist.flex.deg``, ``index.abd.deg``, ...). A render or play CSV can be
fitted as it is: its ``<channel>.u`` and ``servo<ID>.goal/present`` columns are recognised and ignored
(the fit uses the angles). Lines starting with ``#`` and blank lines are skipped. Every problem — an
unknown or repeated column, a row of the wrong length, a cell that is not a number, NaN or infinity, time
going backwards, too few rows, a row the csv module cannot read (a cell over its 128 KiB, a quote running
on), a time beyond ±10^10 s or more than a day after the first row (``controller.formats.bounds``) —
is a ``UserError`` naming the CSV line.

Long recordings: the file is streamed in chunks of ``CHUNK_LINES`` lines (numpy's parser for plain
numbers, row by row where a chunk has anything else, and to name a bad line), every row is checked,
and only every ``stride``-th row (and the last) is kept, so that at most about ``MAX_FIT_SAMPLES``
samples reach the fit: memory and fitting time stay bounded, reading time is linear in the rows.
"""
from __future__ import annotations

import csv
import difflib
import io
import itertools
import math
import os
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from controller.errors import UserError
from controller.formats.bounds import CLIP_S, TIME_S
from controller.formats.safe_read import open_regular
from controller.names import CHANNEL_INDEX, CHANNELS

MIN_ROWS = 4                      # fewer samples cannot show a curve's shape
MAX_FILE_BYTES = 256 << 20        # a 10-minute, 15-joint recording at 1 kHz is ~100 MB
MAX_ABS_DEG = 360.0               # beyond this a value is not a joint angle in degrees
MAX_FIT_SAMPLES = 5_000           # longer recordings are decimated to about this many samples for the fit
CHUNK_LINES = 1 << 16             # lines parsed at a time (memory: a few MB, whatever the file's length)
_SERVO_COLUMN = re.compile(r"^servo\d+\.(?:goal|present)$")


@dataclass
class Recording:
    """Measured joint angles over time."""

    source: str
    t: np.ndarray                          # (N,) seconds, strictly increasing
    theta_deg: dict[str, np.ndarray]       # channel -> (N,) degrees, for the channels the CSV has
    lines: np.ndarray                      # (N,) CSV line of each sample
    ignored_columns: list[str] = field(default_factory=list)
    rows: int = 0                          # sample rows in the file (N is fewer when it was decimated)
    stride: int = 1                        # every how many rows one was kept (and the last row)
    hand_channels: tuple[str, ...] = CHANNELS   # the channels a column may name, in the hand's order

    @property
    def channels(self) -> list[str]:
        """The recorded channels, in the hand's order."""
        return [c for c in self.hand_channels if c in self.theta_deg]

    @property
    def missing(self) -> list[str]:
        return [c for c in self.hand_channels if c not in self.theta_deg]


def _expected(channels: tuple[str, ...]) -> str:
    if channels == CHANNELS:
        return "t and <finger>.<joint>.deg columns such as index.mcp.deg (thumb: cmc, mcp, ip; others: mcp, pip, dip)"
    return f"t and <channel>.deg columns of the hand's channels ({', '.join(channels)})"


def _column_channel(name: str, source: str, channels: tuple[str, ...] = CHANNELS) -> str | None:
    """The channel of a ``<channel>.deg`` column, None for ``t``/ignored; UserError for anything else."""
    known = CHANNEL_INDEX if channels == CHANNELS else set(channels)
    if name == "t" or _SERVO_COLUMN.match(name) or (name.endswith(".u") and name[:-2] in known):
        return None
    if name.endswith(".deg") and name[:-4] in known:
        return name[:-4]
    if not name:
        raise UserError(f"empty column name in the header; expected {_expected(channels)}", source, 1)
    candidates = ["t"] + [f"{c}.deg" for c in channels]
    close = difflib.get_close_matches(name, candidates, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    raise UserError(f"unknown column {_short(name)}{hint}; expected {_expected(channels)}", source, 1)


def _short(text: str) -> str:
    """A cell for a message: its repr cut to 40 characters."""
    shown = repr(text)
    return shown if len(shown) <= 40 else shown[:37] + "..."


def _cell(text: str, column: str, source: str, line: int) -> float:
    stripped = text.strip()
    if not stripped:
        raise UserError(f"empty cell in column {column}; every sample needs a value (drop the row instead)",
                        source, line)
    try:
        value = float(stripped)
    except ValueError:
        raise UserError(f"column {column}: {_short(stripped)} is not a number", source, line) from None
    if math.isnan(value):
        raise UserError(f"column {column} is NaN; every sample needs a measured value (drop the row instead)",
                        source, line)
    if math.isinf(value):
        raise UserError(f"column {column} is infinite; expected a finite number", source, line)
    return value


def load_recording(path: str | os.PathLike[str], channels: tuple[str, ...] = CHANNELS) -> Recording:
    """Read and check a recording CSV, streaming it (memory stays that of the kept samples); its
    columns may name ``channels`` (a hand's; the default hand's 15 by default)."""
    source = os.fspath(path)
    with open_regular(source, MAX_FILE_BYTES) as raw:
        lines, last = 0, b"\n"
        for chunk in iter(lambda: raw.read(1 << 20), b""):
            lines += chunk.count(b"\n")
            last = chunk[-1:]
        raw.seek(0)
        text = io.TextIOWrapper(raw, encoding="utf-8", newline=None)
        try:
            return _parse_lines(text, source, lines + (last != b"\n"), tuple(channels))
        except UnicodeDecodeError as err:
            raise UserError(f"file is not UTF-8 text ({err.reason})", source) from None


def parse_recording(text: str, source: str = "<recording>", channels: tuple[str, ...] = CHANNELS) -> Recording:
    """Parse recording CSV text (see the module docstring for the format)."""
    lines = text.splitlines()
    return _parse_lines(iter(lines), source, len(lines), tuple(channels))


def _rows(lines: list[str] | Iterator[str], first_line: int, source: str) -> Iterator[tuple[int, list[str]]]:
    """CSV rows of ``lines`` with the line each starts on; a row the csv module refuses is one line."""
    reader = csv.reader(lines)
    while True:
        line = first_line + reader.line_num
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as err:
            raise UserError(f"malformed CSV row ({err}); expected comma-separated numbers", source, line) from None
        yield line, row


def _skipped(row: list[str]) -> bool:
    return not row or all(not cell.strip() for cell in row) or row[0].lstrip().startswith("#")


def _parse_lines(lines: Iterator[str], source: str, line_count: int,
                 channels: tuple[str, ...] = CHANNELS) -> Recording:
    """The recording from its lines; every row is checked, every ``stride``-th kept (and the last)."""
    number = 0
    header: list[str] | None = None
    for text in lines:
        number += 1
        row = next((r for _, r in _rows([text], number, source)), [])
        if not _skipped(row):
            header = row
            break
    if header is None:
        raise UserError(f"the recording is empty; expected a header row of {_expected(channels)}", source, 1)
    header_line = number
    names = [h.strip() for h in header]
    seen: dict[str, int] = {}
    for name in names:
        if name in seen:
            raise UserError(f"column {name!r} appears twice in the header", source, header_line)
        seen[name] = 1
    if "t" not in seen:
        raise UserError(f"no `t` column (time in seconds); expected {_expected(channels)}", source, header_line)
    channel_of = [(_column_channel(n, source, channels) if n != "t" else None) for n in names]
    recorded = [(i, ch) for i, ch in enumerate(channel_of) if ch is not None]
    ignored = [n for n, ch in zip(names, channel_of, strict=True) if ch is None and n != "t"]
    if not recorded:
        raise UserError(f"no joint-angle columns; expected {_expected(channels)}", source, header_line)
    columns = _Columns(names, names.index("t"), recorded, source)
    stride = max(1, math.ceil(max(0, line_count - header_line) / MAX_FIT_SAMPLES))
    kept = _Kept(stride, max(0, line_count - header_line) // stride + 2, len(recorded))
    first = header_line + 1
    while chunk := list(itertools.islice(lines, CHUNK_LINES)):    # CHUNK_LINES lines at a time, the last fewer
        columns.parse(chunk, first, kept)
        first += len(chunk)
    if kept.rows < MIN_ROWS:
        raise UserError(f"the recording has {kept.rows} sample row(s); at least {MIN_ROWS} are needed to fit a curve",
                        source, kept.last_line or header_line)
    t, values, line_numbers = kept.arrays()
    theta = {ch: values[:, j] for j, (_, ch) in enumerate(recorded)}
    stride = kept.stride if kept.rows > t.shape[0] else 1
    return Recording(source, t, theta, line_numbers, ignored, kept.rows, stride, channels)


class _Kept:
    """The samples kept for the fit: every ``stride``-th data row, and always the last one."""

    def __init__(self, stride: int, capacity: int, channels: int) -> None:
        self.stride = stride
        self.t = np.empty(capacity)
        self.values = np.empty((capacity, channels))
        self.lines = np.empty(capacity, dtype=np.int64)
        self.n = 0
        self.rows = 0                   # data rows seen
        self.first_t: float | None = None
        self.last_t: float | None = None
        self.last_line = 0
        self._last: tuple[float, np.ndarray, int] | None = None   # the last row, if not kept

    def add(self, t: np.ndarray, values: np.ndarray, lines: np.ndarray) -> None:
        index = self.rows + np.arange(t.shape[0])
        take = np.flatnonzero(index % self.stride == 0)
        m = take.shape[0]
        if self.n + m + 1 > self.t.shape[0]:   # the line count was only an estimate
            size = 2 * (self.n + m + 1)
            self.t = np.resize(self.t, size)
            self.values = np.resize(self.values, (size, self.values.shape[1]))
            self.lines = np.resize(self.lines, size)
        self.t[self.n:self.n + m] = t[take]
        self.values[self.n:self.n + m] = values[take]
        self.lines[self.n:self.n + m] = lines[take]
        self.n += m
        self.rows += t.shape[0]
        if self.first_t is None:
            self.first_t = float(t[0])
        self.last_t = float(t[-1])
        self.last_line = int(lines[-1])
        kept_last = m > 0 and take[-1] == t.shape[0] - 1
        self._last = None if kept_last else (float(t[-1]), values[-1].copy(), int(lines[-1]))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._last is not None:
            self.t[self.n], self.values[self.n], self.lines[self.n] = self._last
            self.n += 1
            self._last = None
        return self.t[:self.n].copy(), self.values[:self.n].copy(), self.lines[:self.n].copy()


class _Columns:
    """Parses chunks of data lines: numpy's parser when the chunk is plain numbers, else (and to
    name the line of any problem) row by row."""

    def __init__(self, names: list[str], t_col: int, recorded: list[tuple[int, str]], source: str) -> None:
        self.names = names
        self.t_col = t_col
        self.recorded = recorded
        self.source = source
        self.used = [t_col] + [i for i, _ in recorded]

    def parse(self, chunk: list[str], first_line: int, kept: _Kept) -> None:
        table = self._fast(chunk)
        if table is not None:
            t = table[:, 0]
            values = table[:, 1:]
            previous = kept.last_t
            ordered = bool(np.all(np.diff(t) > 0)) and (previous is None or t[0] > previous)
            first = kept.first_t if kept.first_t is not None else (float(t[0]) if t.shape[0] else 0.0)
            timely = not (np.abs(t) > TIME_S.hi).any() and not (t - first > CLIP_S.hi).any()
            if ordered and timely and np.isfinite(table).all() and not (np.abs(values) > MAX_ABS_DEG).any():
                kept.add(t, values, np.arange(first_line, first_line + len(chunk)))
                return
        t, values, lines = self._slow(chunk, first_line, kept.last_t, kept.last_line, kept.first_t)
        if t.shape[0]:
            kept.add(t, values, lines)

    def _fast(self, chunk: list[str]) -> np.ndarray | None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                table = np.loadtxt(chunk, delimiter=",", comments=None, ndmin=2)
        except (ValueError, UserWarning):
            return None
        if table.shape != (len(chunk), len(self.names)):
            return None
        return table[:, self.used]

    def _slow(self, chunk: list[str], first_line: int, last_t: float | None,
              last_line: int, first_t: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        source = self.source
        ts: list[float] = []
        rows: list[list[float]] = []
        lines: list[int] = []
        previous, previous_line = last_t, last_line
        for line, row in _rows(chunk, first_line, source):
            if _skipped(row):
                continue
            if len(row) != len(self.names):
                raise UserError(f"row has {len(row)} cells but the header has {len(self.names)} columns",
                                source, line)
            tk = _cell(row[self.t_col], "t", source, line)
            if not TIME_S.contains(tk):
                raise UserError(f"time {tk:g} s is out of range (expected {TIME_S.expected()})", source, line)
            if first_t is None:
                first_t = tk
            elif tk - first_t > CLIP_S.hi:
                raise UserError(f"time {tk:g} s is {tk - first_t:.4g} s after the first row's {first_t:g} s; a "
                                f"recording lasts at most {CLIP_S.hi:g} s (a day): split it", source, line)
            if previous is not None and tk <= previous:
                how = "repeats" if tk == previous else "goes back from"
                raise UserError(f"time {tk:g} s {how} the previous row's {previous:g} s (line {previous_line}); "
                                f"rows must be in strictly increasing time order", source, line)
            values = []
            for i, ch in self.recorded:
                v = _cell(row[i], f"{ch}.deg", source, line)
                if abs(v) > MAX_ABS_DEG:
                    raise UserError(f"column {ch}.deg: {v:g} is not a joint angle in degrees "
                                    f"(|θ| > {MAX_ABS_DEG:g})", source, line)
                values.append(v)
            ts.append(tk)
            rows.append(values)
            lines.append(line)
            previous, previous_line = tk, line
        width = len(self.recorded)
        return (np.asarray(ts, dtype=float), np.asarray(rows, dtype=float).reshape(-1, width),
                np.asarray(lines, dtype=np.int64))
