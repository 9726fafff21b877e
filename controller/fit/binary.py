"""Recordings as .npz or .parquet tables (``controller.formats.tables``) for fitting: the columns and
checks of the CSV reader (``controller.fit.recording``), by column name instead of line.

A render written with ``--out X.npz`` (or ``.parquet``) can be fitted as it is: ``t`` and any of the
hand's ``<channel>.deg`` columns are read, ``<channel>.u`` and ``servo<ID>.goal/present`` ignored.
Every problem — an unknown column, a NaN, time not strictly increasing, an angle beyond 360°, too
few rows — is one ``UserError`` naming the file and the row (counted from 1). Long recordings are
decimated as the CSV reader does: every ``stride``-th row and the last, about ``MAX_FIT_SAMPLES``.
"""
from __future__ import annotations

import math
import os

import numpy as np

from controller.errors import UserError
from controller.fit.recording import (
    MAX_ABS_DEG,
    MAX_FILE_BYTES,
    MAX_FIT_SAMPLES,
    MIN_ROWS,
    Recording,
    _column_channel,
)
from controller.formats.tables import TableFormat, read_table, table_format
from controller.names import CHANNELS


def is_binary_recording(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names a table file by its suffix (anything else is read as CSV)."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    return suffix in (TableFormat.NPZ.value, TableFormat.PARQUET.value)


def load_binary_recording(path: str | os.PathLike[str], channels: tuple[str, ...] = CHANNELS) -> Recording:
    """Read and check a .npz or .parquet recording whose columns may name ``channels``."""
    source = os.fspath(path)
    fmt = table_format(source, "recording")
    columns = read_table(source, fmt, MAX_FILE_BYTES)
    if "t" not in columns:
        raise UserError("no `t` column (time in seconds); expected t and <channel>.deg columns", source)
    recorded = [(name, ch) for name in columns if (ch := _column_channel(name, source, channels)) is not None]
    ignored = [name for name in columns if name != "t" and name not in dict(recorded)]
    if not recorded:
        raise UserError("no joint-angle columns; expected <channel>.deg columns of the hand's channels", source)
    t = columns["t"]
    rows = t.shape[0]
    if rows < MIN_ROWS:
        raise UserError(f"the recording has {rows} sample row(s); at least {MIN_ROWS} are needed to fit a curve",
                        source)
    _check(t, "t", source, angle=False)
    steps = np.diff(t)
    if not (steps > 0).all():
        k = int(np.argmax(~(steps > 0))) + 1
        how = "repeats" if t[k] == t[k - 1] else "goes back from"
        raise UserError(f"row {k + 1}: time {t[k]:g} s {how} the previous row's {t[k - 1]:g} s; rows must be in "
                        f"strictly increasing time order", source)
    for name, _ch in recorded:
        _check(columns[name], name, source, angle=True)
    stride = max(1, math.ceil(rows / MAX_FIT_SAMPLES))
    keep = np.arange(0, rows, stride)
    if keep[-1] != rows - 1:
        keep = np.append(keep, rows - 1)
    theta = {ch: np.ascontiguousarray(columns[name][keep]) for name, ch in recorded}
    return Recording(source, np.ascontiguousarray(t[keep]), theta, keep + 1, ignored, rows,
                     stride if keep.shape[0] < rows else 1, channels)


def _check(values: np.ndarray, name: str, source: str, angle: bool) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        what = "NaN" if math.isnan(values[k]) else "infinite"
        raise UserError(f"row {k + 1}: column {name} is {what}; every sample needs a finite measured value", source)
    if angle:
        over = np.abs(values) > MAX_ABS_DEG
        if over.any():
            k = int(np.argmax(over))
            raise UserError(f"row {k + 1}: column {name}: {values[k]:g} is not a joint angle in degrees "
                            f"(|θ| > {MAX_ABS_DEG:g})", source)
