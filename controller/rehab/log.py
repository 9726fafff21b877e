"""The session log: append-only JSONL that loses nothing when the process is killed.

Every event is one JSON object on one line, written with a single ``os.write`` on an ``O_APPEND``
descriptor as soon as it happens (so it is in the kernel once the call returns: a SIGKILL cannot lose
it), and fsync'd by a small background thread right after (so a power cut loses at most the line being
written, without the realtime loop ever waiting on the disk). Readers accept a torn last line.

Events (``event`` field): ``session_start`` / ``session_resume`` (script, profile and hand paths with
sha256 hashes, plan summary, notices), ``rep_start``, ``rep`` (one per rep: achieved ROM per joint from
feedback, peak load per servo, reversals, pauses, faults), ``trace`` (load and angle of the exercised
joints at 10 Hz, one event per second of a rep), ``reversal``, ``pause``, ``resume``, ``skip``,
``stop``, ``fault``, ``session_end`` (reason). Format reference: docs/rehab.md.
"""
from __future__ import annotations

import json
import math
import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar, cast

from controller.errors import UserError
from controller.formats.safe_read import read_bytes
from controller.formats.safe_write import open_append
from controller.rehab.events import Event, EventKind, Rep, RepStart, SessionEnd, SessionStart
from controller.rehab.log_schema import check_event

FORMAT = "handctl-rehab-log"
VERSION = 1
MAX_LOG_BYTES = 64 << 20        # an hour-long session writes a few MB; a log near this is not one session
MAX_LINE_BYTES = 1 << 20        # the longest event (a trace second) is a few KB
MAX_INT_DIGITS = 30
E = TypeVar("E")


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf become null (JSON has no NaN), tuples become lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


class SessionLog:
    """Appends events to a JSONL file; each line is in the kernel before ``write`` returns."""

    def __init__(self, path: str | Path, fsync: bool = True) -> None:
        self.path = str(path)
        self.fd = open_append(self.path, what="the session log")   # a link (even a dangling one) is refused
        self._fsync = fsync
        self._dirty = threading.Event()
        self._closing = False
        self.error: str | None = None
        self._thread = threading.Thread(target=self._sync_forever, name="rehab-log-fsync", daemon=True)
        if fsync:
            self._thread.start()

    def write(self, event: Mapping[str, object]) -> None:
        try:
            text = json.dumps(event, separators=(",", ":"), allow_nan=False)
        except ValueError:   # a NaN/inf somewhere: JSON has none, write null (the slow path, rarely taken)
            text = json.dumps(_clean(event), separators=(",", ":"), allow_nan=False)
        data = (text + "\n").encode("utf-8")
        view = memoryview(data)
        while view:
            written = os.write(self.fd, view)
            view = view[written:]
        if self._fsync:
            self._dirty.set()

    __call__ = write

    def _sync_forever(self) -> None:
        while True:
            self._dirty.wait()
            self._dirty.clear()
            try:
                os.fsync(self.fd)
            except OSError as err:   # reported by close(); the lines are written, only durability is lost
                self.error = f"fsync failed: {err.strerror}"
            if self._closing:
                return

    def close(self) -> None:
        if self.fd < 0:
            return
        if self._fsync:
            self._closing = True
            self._dirty.set()
            self._thread.join(timeout=5.0)
        try:
            os.fsync(self.fd)
        except OSError as err:
            self.error = self.error or f"fsync failed: {err.strerror}"
        os.close(self.fd)
        self.fd = -1

    def __enter__(self) -> SessionLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class LogContents:
    path: str
    events: list[Event]
    torn_tail: bool = False
    notes: list[str] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)   # the file line of each event

    def require(self, kind: str, keys: tuple[str, ...]) -> None:
        """Refuse (FILE:LINE) the first ``kind`` event that lacks one of ``keys`` (a reader needs them)."""
        for event, line in zip(self.events, self.lines, strict=True):
            if event.get("event") == kind:
                for key in keys:
                    if key not in event:
                        raise UserError(f"{kind} event has no {key!r} field", self.path, line)

    def of(self, kind: EventKind, shape: type[E]) -> list[E]:
        """The events of one kind, typed by the TypedDict ``shape`` that ``kind`` has (rehab/events.py)."""
        return [cast(E, e) for e in self.events if e.get("event") == kind.value]

    def count(self, kind: EventKind) -> int:
        return sum(1 for e in self.events if e.get("event") == kind.value)

    @property
    def start(self) -> SessionStart:
        return cast(SessionStart, self.events[0])

    @property
    def reps(self) -> list[Rep]:
        return self.of(EventKind.REP, Rep)

    @property
    def end(self) -> SessionEnd | None:
        """The last session_end, if the last run ended cleanly enough to write one."""
        runs = [i for i, e in enumerate(self.events) if e.get("event") in (EventKind.SESSION_START.value,
                                                                            EventKind.SESSION_RESUME.value)]
        last_run = runs[-1] if runs else 0
        ends = [cast(SessionEnd, e) for e in self.events[last_run:] if e.get("event") == EventKind.SESSION_END.value]
        return ends[-1] if ends else None


def _bounded_int(text: str) -> int:
    if len(text) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(text)} digits")
    return int(text)


def _parse_line(line: bytes) -> Any:
    """One JSON value; ValueError (with a short reason) for anything that is not plain, bounded JSON."""
    if len(line) > MAX_LINE_BYTES:
        raise ValueError(f"a line of {len(line)} bytes (at most {MAX_LINE_BYTES})")
    try:
        return json.loads(line, parse_int=_bounded_int)
    except RecursionError:
        raise ValueError("nested too deeply") from None
    except UnicodeDecodeError:
        raise ValueError("not UTF-8") from None


def read_log(path: str | Path, skip: frozenset[str] = frozenset()) -> LogContents:
    """Parse a session log; a torn last line (a kill mid-write) is dropped with a note.

    Bounded: only a regular file of at most ``MAX_LOG_BYTES``, lines of at most ``MAX_LINE_BYTES``,
    integers of at most ``MAX_INT_DIGITS`` digits, and every known event's fields checked against
    ``log_schema`` -- each problem one ``FILE:LINE`` line. Events of a kind in ``skip`` (a reader
    that has no use for ``trace``) are left out unread when the line starts as the writer writes it
    (``{"event":"trace"``), and left out unchecked otherwise."""
    name = str(path)
    prefixes = tuple(f'{{"event":"{kind}"'.encode() for kind in skip)
    raw = read_bytes(name, MAX_LOG_BYTES, "the session log")
    lines = raw.split(b"\n")
    complete_last = raw.endswith(b"\n")
    if complete_last:
        lines = lines[:-1]
    events: list[Event] = []
    out = LogContents(name, events)
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        torn = number == len(lines) and not complete_last
        if prefixes and not torn and line.startswith(prefixes):
            continue
        try:
            event = _parse_line(line)
        except ValueError as err:
            if torn:
                out.torn_tail = True
                out.notes.append(f"{name}:{number}: the last line is incomplete (the process was killed while "
                                 f"writing it); the report covers the {len(events)} whole events before it")
                continue
            why = "" if isinstance(err, json.JSONDecodeError) else f" ({err})"
            raise UserError(f"not a JSON line{why}; a session log has one JSON object per line", name, number) from None
        if not isinstance(event, dict) or "event" not in event:
            raise UserError("not a session log event (expected a JSON object with an 'event' field)", name, number)
        if not events:
            _check_header(event, name)
        elif event["event"] in skip:
            continue
        check_event(event, name, number)
        events.append(cast(Event, event))
        out.lines.append(number)
    if not events:
        raise UserError("the session log is empty", name)
    return out


def _check_header(first: dict[str, Any], name: str) -> None:
    if first.get("event") != "session_start" or first.get("format") != FORMAT:
        raise UserError(f"not a handctl session log (the first line must be a {FORMAT} session_start event)", name, 1)
    if first.get("version") != VERSION:
        raise UserError(f"session log version {first.get('version')!r} is not supported (expected {VERSION})", name, 1)


@dataclass(frozen=True)
class ResumePoint:
    next_rep: int          # plan index of the first rep to run
    elapsed_s: float       # session time already used (counts towards the timer)
    completed: int         # reps completed so far
    last_reason: str       # how the last run ended: a session_end reason, or "killed"


def resume_point(log: LogContents) -> ResumePoint:
    """Where an interrupted session continues: the first rep that was started but not completed."""
    completed = {e["rep_index"] for e in log.reps if e.get("completed")}
    next_rep = 0
    for event in log.events:
        kind = event.get("event")
        if kind == EventKind.REP_START.value:
            next_rep = int(cast(RepStart, event)["rep_index"])
        elif kind == EventKind.REP.value:
            rep = cast(Rep, event)
            if rep.get("completed") and int(rep["rep_index"]) >= next_rep:
                next_rep = int(rep["rep_index"]) + 1
        elif kind == EventKind.SESSION_END.value:
            end_event = cast(SessionEnd, event)
            if "next_rep" in end_event:
                next_rep = int(end_event["next_rep"])
    elapsed = 0.0
    for event in log.events:
        for key in ("session_s", "t_end"):
            value = event.get(key)
            if isinstance(value, (int, float)) and value > elapsed:
                elapsed = float(value)
    end = log.end
    return ResumePoint(next_rep, elapsed, len(completed), end["reason"] if end else "killed")
