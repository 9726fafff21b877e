"""Landmark clips from files: JSONL and CSV, read within bounds, every problem one ``FILE:LINE:`` line.

JSONL, one frame per line::

    {"t": 0.033, "landmarks": [[x, y, z], ... 21 points], "handedness": "Right", "score": 0.97}

``t`` seconds (strictly increasing); ``landmarks`` 21 points of the MediaPipe Hands layout, or ``null``
for a frame where no hand was seen (a dropout); ``handedness`` ``Right`` or ``Left`` (the anatomical
side the landmarks show; required on frames with landmarks); optional ``score`` (0..1, the detector's
confidence), ``world`` (true: metric coordinates, the same in every frame) and ``image``
(``[width, height]`` in pixels: normalized image coordinates are scaled by it, x and z by the width, y by
the height, so a non-square image does not skew the angles). Other keys are ignored (exporters add
their own). Blank lines and lines starting with ``#`` are skipped.

CSV: a header with ``t, lm0.x, lm0.y, lm0.z, ... lm20.z`` and optionally ``handedness`` (default
``Right``) and ``score``; a row whose landmark cells are all empty is a dropout.

Files are refused before they are read when they are not regular files (a FIFO, a device, a
directory) or larger than ``MAX_CLIP_BYTES``; a line longer than ``MAX_LINE_BYTES`` (JSONL or CSV) is
refused, and so is a CSV row the csv module cannot read (a quoted cell running on). Times are bounded
(``controller.formats.bounds``): every ``t`` within ±10^10 s (epoch seconds fit) and the last at most
24 h after the first, so no frame of a replay is due in a thousand years.
"""
from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from controller.errors import UserError
from controller.formats.bounds import CLIP_S, TIME_S, finite
from controller.formats.safe_read import read_bytes
from controller.teleop.layout import N_LANDMARKS, Side

MAX_CLIP_BYTES = 32 << 20         # 32 MiB: ~20 min of 30 fps JSONL; a longer clip is split, not read whole
MAX_LINE_BYTES = 64 << 10         # one frame is ~1.5 KB
MAX_ABS_COORD = 1e6               # pixels, normalized units or metres: anything larger is not a hand
SIDES = {s.value: s for s in Side}
_COLUMNS = [f"lm{i}.{a}" for i in range(N_LANDMARKS) for a in "xyz"]


@dataclass(frozen=True)
class Frame:
    """One frame: its time, 21 landmarks (None: no hand seen), side and score; ``line`` in its file."""

    t: float
    landmarks: list[list[float]] | None
    side: Side
    score: float
    line: int
    world: bool = False


@dataclass(frozen=True)
class Clip:
    """A whole clip as arrays: ``t (N,)``, ``landmarks (N, 21, 3)`` (NaN rows: dropouts),
    ``left (N,)``, ``score (N,)``, ``lines (N,)`` (file line of each frame)."""

    source: str
    t: np.ndarray
    landmarks: np.ndarray
    left: np.ndarray
    score: np.ndarray
    lines: np.ndarray
    world: bool

    @property
    def present(self) -> np.ndarray:
        """Frames where a hand was seen."""
        return ~np.isnan(self.landmarks[:, 0, 0])

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @classmethod
    def from_frames(cls, frames: list[Frame], source: str, world: bool = False) -> Clip:
        n = len(frames)
        pts = np.full((n, N_LANDMARKS, 3), np.nan)
        for k, f in enumerate(frames):
            if f.landmarks is not None:
                pts[k] = f.landmarks
        return cls(source, np.array([f.t for f in frames], dtype=float), pts,
                   np.array([f.side is Side.LEFT for f in frames], dtype=bool),
                   np.array([f.score for f in frames], dtype=float),
                   np.array([f.line for f in frames], dtype=int), world)


def read_bounded(path: str, max_bytes: int = MAX_CLIP_BYTES) -> str:
    """A regular UTF-8 file's text, refused by type and by size before it is read (formats/safe_read)."""
    raw = read_bytes(path, max_bytes, "the landmark clip")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise UserError(f"file is not UTF-8 text (byte {err.start})", path) from None


def load_clip(path: str | os.PathLike[str]) -> Clip:
    """Read a ``.jsonl``/``.ndjson`` or ``.csv`` landmark file."""
    name = os.fspath(path)
    kind = _kind(name)
    text = read_bounded(name)
    frames = list(parse_jsonl(text, name) if kind == "jsonl" else parse_csv(text, name))
    if not frames:
        raise UserError("the clip has no frames; expected one frame per line", name, 1)
    return Clip.from_frames(frames, name, world=any(f.world for f in frames if f.landmarks is not None))


def _kind(name: str) -> str:
    lower = name.lower()
    if lower.endswith((".jsonl", ".ndjson")):
        return "jsonl"
    if lower.endswith(".csv"):
        return "csv"
    raise UserError("unknown landmark file type; expected .jsonl (one JSON frame per line) or .csv", name)


# ----------------------------------------------------------------------------------------- JSONL
def frames_jsonl(frames: list[Frame]) -> str:
    """Frames as the JSONL this module reads (what a camera capture keeps with ``--save-landmarks``)."""
    lines = []
    for f in frames:
        obj: dict[str, object] = {"t": round(f.t, 6), "handedness": f.side.value, "score": round(f.score, 4)}
        obj["landmarks"] = None if f.landmarks is None else [[round(v, 6) for v in p] for p in f.landmarks]
        if f.world:
            obj["world"] = True
        lines.append(json.dumps(obj, separators=(",", ":")))
    return "\n".join(lines) + "\n"


def parse_jsonl(text: str, source: str = "<jsonl>") -> Iterator[Frame]:
    """Frames of a JSONL text, checked one by one (see the module docstring)."""
    checker = _Order(source)
    world: bool | None = None
    for index, raw in enumerate(text.splitlines()):
        line = index + 1
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if len(raw) > MAX_LINE_BYTES:
            raise UserError(f"line is {len(raw)} characters, over the {MAX_LINE_BYTES >> 10} KiB a frame may have",
                            source, line)
        try:
            obj = json.loads(stripped, parse_constant=_constant)
        except ValueError as err:
            raise UserError(f"not a JSON frame ({err}); expected {{\"t\": ..., \"landmarks\": [...], "
                            f"\"handedness\": \"Right\"}}", source, line) from None
        if not isinstance(obj, dict):
            raise UserError(f"a frame must be a JSON object, got {type(obj).__name__}", source, line)
        frame_world = obj.get("world", False)
        if not isinstance(frame_world, bool):
            raise UserError(f"world must be true or false, got {frame_world!r}", source, line)
        if obj.get("landmarks") is not None:        # a dropout has no coordinates to agree on
            if world is None:
                world = frame_world
            elif frame_world != world:
                raise UserError("world changes within the clip; every frame must use the same coordinates",
                                source, line)
        yield _frame(obj, source, line, checker, bool(world))


def _constant(name: str) -> float:
    return float(name)          # NaN / Infinity parse, and are then refused as not finite, with the line


def _frame(obj: dict, source: str, line: int, order: _Order, world: bool) -> Frame:
    if "t" not in obj:
        raise UserError("frame has no \"t\" (time in seconds)", source, line)
    t = _number(obj["t"], "t", source, line)
    order.check(t, line)
    score = 1.0
    if "score" in obj and obj["score"] is not None:
        score = _number(obj["score"], "score", source, line)
        if not 0.0 <= score <= 1.0:
            raise UserError(f"score must lie within 0..1, got {score:g}", source, line)
    if "landmarks" not in obj:
        raise UserError("frame has no \"landmarks\" (21 [x, y, z] points, or null when no hand was seen)",
                        source, line)
    pts = obj["landmarks"]
    if pts is None:
        side = _side(obj.get("handedness", "Right"), source, line)
        return Frame(t, None, side, score, line, world)
    side = _side(obj.get("handedness"), source, line)
    landmarks = _points(pts, source, line)
    if not world and obj.get("image") is not None:
        w, h = _image(obj["image"], source, line)
        landmarks = [[x * w, y * h, z * w] for x, y, z in landmarks]
    return Frame(t, landmarks, side, score, line, world)


def _side(value: object, source: str, line: int) -> Side:
    if value is None:
        raise UserError("frame has landmarks but no \"handedness\"; expected \"Right\" or \"Left\"", source, line)
    if not isinstance(value, str) or value not in SIDES:
        raise UserError(f"handedness {value!r} is unknown; expected \"Right\" or \"Left\"", source, line)
    return SIDES[value]


def _number(value: object, what: str, source: str, line: int) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserError(f"{what} must be a number, got {_short(value)}", source, line)
    number = finite(value)
    if number is None:
        shown = "an integer beyond any float" if isinstance(value, int) else str(value)
        raise UserError(f"{what} is {shown}; expected a finite number", source, line)
    return number


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _points(pts: object, source: str, line: int) -> list[list[float]]:
    if not isinstance(pts, list):
        raise UserError(f"landmarks must be a list of {N_LANDMARKS} [x, y, z] points or null, got "
                        f"{type(pts).__name__}", source, line)
    if len(pts) != N_LANDMARKS:
        raise UserError(f"landmarks has {len(pts)} points; expected {N_LANDMARKS} [x, y, z] points "
                        f"(the MediaPipe Hands layout)", source, line)
    out = []
    for i, p in enumerate(pts):
        if not isinstance(p, list) or len(p) != 3:
            raise UserError(f"landmark {i} must be [x, y, z], got {p!r}", source, line)
        xyz = [_number(v, f"landmark {i} {axis}", source, line) for v, axis in zip(p, "xyz", strict=True)]
        if max(abs(v) for v in xyz) > MAX_ABS_COORD:
            raise UserError(f"landmark {i} {xyz} is beyond ±{MAX_ABS_COORD:g}; not a hand's coordinates", source, line)
        out.append(xyz)
    return out


def _image(value: object, source: str, line: int) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise UserError(f"image must be [width, height] in pixels, got {value!r}", source, line)
    w, h = (_number(v, "image size", source, line) for v in value)
    if not (w > 0 and h > 0):
        raise UserError(f"image size must be positive, got {value!r}", source, line)
    return w, h


class _Order:
    """Time must go strictly forward, within ``TIME_S`` and at most ``CLIP_S`` after the first frame."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.first: float | None = None
        self.last: tuple[float, int] | None = None

    def check(self, t: float, line: int) -> None:
        if not TIME_S.contains(t):
            raise UserError(f"time {t:g} s is out of range (expected {TIME_S.expected()})", self.source, line)
        if self.first is None:
            self.first = t
        elif t - self.first > CLIP_S.hi:
            raise UserError(f"time {t:g} s is {t - self.first:.4g} s after the first frame's {self.first:g} s; a clip "
                            f"lasts at most {CLIP_S.hi:g} s (a day): split it", self.source, line)
        if self.last is not None and t <= self.last[0]:
            how = "repeats" if t == self.last[0] else "goes back from"
            raise UserError(f"time {t:g} s {how} the previous frame's {self.last[0]:g} s (line {self.last[1]}); "
                            f"frames must be in strictly increasing time order", self.source, line)
        self.last = (t, line)


# ------------------------------------------------------------------------------------------- CSV
def _bounded_lines(text: str, source: str) -> Iterator[str]:
    for index, raw in enumerate(text.splitlines()):
        if len(raw) > MAX_LINE_BYTES:
            raise UserError(f"line is {len(raw)} characters, over the {MAX_LINE_BYTES >> 10} KiB a frame may have",
                            source, index + 1)
        yield raw


def _csv_rows(text: str, source: str) -> Iterator[tuple[list[str], int]]:
    """Rows of a CSV text with the line each starts on; a row the csv module refuses is one line."""
    rows = csv.reader(_bounded_lines(text, source))
    while True:
        line = rows.line_num + 1
        try:
            row = next(rows)
        except StopIteration:
            return
        except csv.Error as err:
            raise UserError(f"malformed CSV row ({err}); expected comma-separated numbers", source, line) from None
        yield row, line


def parse_csv(text: str, source: str = "<csv>") -> Iterator[Frame]:
    """Frames of a CSV text: ``t, lm0.x ... lm20.z`` [, ``handedness``] [, ``score``]."""
    header: list[str] | None = None
    order = _Order(source)
    for row, line in _csv_rows(text, source):
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in row]
            cols = _csv_columns(header, source, line)
            continue
        if len(row) != len(header):
            raise UserError(f"row has {len(row)} cells but the header has {len(header)} columns", source, line)
        t = _cell(row[cols.t], "t", source, line)
        order.check(t, line)
        cells = [row[i].strip() for i in cols.lm]
        side = Side.RIGHT
        if cols.handedness is not None:
            side = _side(row[cols.handedness].strip() or "Right", source, line)
        score = 1.0
        if cols.score is not None and row[cols.score].strip():
            score = _cell(row[cols.score], "score", source, line)
            if not 0.0 <= score <= 1.0:
                raise UserError(f"score must lie within 0..1, got {score:g}", source, line)
        if all(not c for c in cells):
            yield Frame(t, None, side, score, line)
            continue
        values = [_cell(c, name, source, line) for c, name in zip(cells, _COLUMNS, strict=True)]
        for name, v in zip(_COLUMNS, values, strict=True):
            if abs(v) > MAX_ABS_COORD:
                raise UserError(f"{name} = {v:g} is beyond ±{MAX_ABS_COORD:g}; not a hand's coordinates", source, line)
        yield Frame(t, [values[3 * i: 3 * i + 3] for i in range(N_LANDMARKS)], side, score, line)
    if header is None:
        raise UserError(f"the clip is empty; expected a header row t, {_COLUMNS[0]}, ..., {_COLUMNS[-1]}", source, 1)


@dataclass(frozen=True)
class _CsvColumns:
    """Where each column of a landmark CSV is."""

    t: int
    lm: list[int]
    handedness: int | None
    score: int | None


def _csv_columns(header: list[str], source: str, line: int) -> _CsvColumns:
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise UserError(f"column {name!r} appears twice in the header", source, line)
        seen.add(name)
    known = {"t", "handedness", "score", *_COLUMNS}
    unknown = [n for n in header if n not in known]
    if unknown:
        raise UserError(f"unknown column {unknown[0]!r}; expected t, lm0.x ... lm20.z (lm<0-20>.<x|y|z>), "
                        f"handedness, score", source, line)
    missing = [n for n in ["t", *_COLUMNS] if n not in seen]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise UserError(f"missing column {missing[0]!r}{more}; "
                        f"expected t, lm0.x ... lm20.z", source, line)
    def where(name: str) -> int | None:
        return header.index(name) if name in seen else None

    return _CsvColumns(header.index("t"), [header.index(c) for c in _COLUMNS], where("handedness"), where("score"))


def _cell(text: str, column: str, source: str, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"column {column}: {_short(text.strip())} is not a number", source, line) from None
    if not math.isfinite(value):
        raise UserError(f"column {column}: {text.strip()} is not a finite number", source, line)
    return value
