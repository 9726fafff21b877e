"""Session logs into the database, idempotently: the log stays the source of truth.

A log is known by the SHA-256 of its first line (the ``session_start`` event: its time, script,
profile and hand hashes), so the same log imported twice, from any path, is one session; a log that
has grown since (a resumed session, or one that was running) updates its row, and a log whose size
has not changed is skipped without being read. The log's ``patient`` (the profile's identifier)
links the session to a patient; an unknown one becomes a new patient. Pain scores and comments
entered in the clinic live beside the summary and survive a re-import. Every event is read and
checked as ``handctl report`` reads it, except the traces, which the summary does not use.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

from controller.clinic.db import Database
from controller.clinic.users import now_iso, record
from controller.errors import UserError
from controller.formats.safe_read import open_regular
from controller.rehab.events import EventKind
from controller.rehab.log import MAX_LINE_BYTES, MAX_LOG_BYTES, LogContents, read_log

NO_END = "killed"     # a log without a session_end: the process died (or the session still runs)
SKIPPED = frozenset({EventKind.TRACE.value})   # a second of angles and loads: the summary uses none


@dataclass
class LogSummary:
    """What the database keeps of one log."""

    key: str
    size: int
    patient: str
    started: str
    day: str
    script: str
    script_sha256: str
    profile_sha256: str
    planned_reps: int
    reps_done: int
    ending: str
    reversals: int
    pauses: int
    session_s: float
    runs: int
    rom: dict[str, tuple[float, float]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Imported:
    session_id: int
    path: str
    created: bool            # a new session (False: the row was updated, or left as it was)
    unchanged: bool          # the log had not changed since the last import: not read again
    patient_created: bool
    patient: str


def head_of(path: str | os.PathLike[str]) -> tuple[str, int]:
    """The log's key (SHA-256 of its first line) and its size, reading only the first line."""
    name = os.fspath(path)
    with open_regular(name, MAX_LOG_BYTES, "the session log") as fh:
        size = os.fstat(fh.fileno()).st_size
        first = fh.readline(MAX_LINE_BYTES + 1)
    if not first.endswith(b"\n"):
        if not first:
            raise UserError("the session log is empty", name)
        raise UserError("the first line is incomplete or over 1 MiB; not a session log to import", name, 1)
    return hashlib.sha256(first).hexdigest(), size


def local_day(started: str) -> str:
    """The local calendar day of an ISO time (the day a therapist counts a session in)."""
    try:
        when = _dt.datetime.fromisoformat(started)
    except ValueError:
        return started[:10]
    if when.tzinfo is None:
        when = when.replace(tzinfo=_dt.timezone.utc)
    return when.astimezone().date().isoformat()


def summarize(log: LogContents, key: str, size: int) -> LogSummary:
    start = log.start
    rep_kind, rev_kind, pause_kind = EventKind.REP.value, EventKind.REVERSAL.value, EventKind.PAUSE.value
    runs_kinds = (EventKind.SESSION_START.value, EventKind.SESSION_RESUME.value)
    done: set[int] = set()
    lo: dict[str, float] = {}
    hi: dict[str, float] = {}
    reversals = pauses = runs = 0
    session_s = 0.0
    for event in log.events:
        kind = event.get("event")
        if kind == rep_kind:
            rep = cast(dict, event)
            if rep.get("completed"):
                done.add(int(rep["rep_index"]))
            for joint, (a, b) in (rep.get("rom_deg") or {}).items():
                if a is None or b is None:
                    continue
                if joint not in lo or a < lo[joint]:
                    lo[joint] = float(a)
                if joint not in hi or b > hi[joint]:
                    hi[joint] = float(b)
            t = rep.get("t_end")
            if isinstance(t, (int, float)) and t > session_s:
                session_s = float(t)
        elif kind == rev_kind:
            reversals += 1
        elif kind == pause_kind:
            pauses += 1
        elif kind in runs_kinds:
            runs += 1
        t = event.get("session_s")
        if isinstance(t, (int, float)) and t > session_s:
            session_s = float(t)
    end = log.end
    started = str(start.get("started", ""))
    return LogSummary(
        key=key, size=size, patient=str(start.get("patient", "")), started=started, day=local_day(started),
        script=str(start.get("script_name") or Path(str(start.get("script", "?"))).stem),
        script_sha256=str(start.get("script_sha256", "")), profile_sha256=str(start.get("profile_sha256", "")),
        planned_reps=int(start.get("planned_reps", 0)), reps_done=len(done),
        ending=end["reason"] if end is not None else NO_END,
        reversals=reversals, pauses=pauses, session_s=round(session_s, 2), runs=runs,
        rom={j: (round(lo[j], 1), round(hi[j], 1)) for j in lo if j in hi}, notes=list(log.notes))


def patient_id(db: Database, code: str, who: str) -> tuple[int, bool]:
    """The patient with this code, created if unknown (``True``: created)."""
    row = db.one("SELECT id FROM patients WHERE code = ?", (code,))
    if row is not None:
        return int(row["id"]), False
    stamp = now_iso()
    pid = db.insert("INSERT INTO patients (code, name, notes, archived, created, updated) VALUES (?, '', '', 0, ?, ?)",
                    (code, stamp, stamp))
    record(db, who, "patient.create", f"patient {pid}", "from a session log")
    return pid, True


def import_log(db: Database, path: str | os.PathLike[str], who: str = "import", running: bool | None = None) -> Imported:
    """Import (or update) one log; ``running`` sets the row's running flag (None: leave it)."""
    name = os.fspath(path)
    key, size = head_of(name)
    known = db.one("SELECT id, log_bytes, patient_id FROM sessions WHERE log_key = ?", (key,))
    if known is not None and known["log_bytes"] == size:
        if running is not None:
            db.execute("UPDATE sessions SET running = ? WHERE id = ?", (int(running), known["id"]))
        code = db.value("SELECT code FROM patients WHERE id = ?", (known["patient_id"],))
        return Imported(int(known["id"]), name, False, True, False, str(code))
    summary = summarize(read_log(name, skip=SKIPPED), key, size)
    if not summary.patient.strip():
        raise UserError("the log's session_start names no patient; cannot link it to one", name, 1)
    return store(db, summary, name, who, running)


def store(db: Database, s: LogSummary, path: str, who: str, running: bool | None = None) -> Imported:
    """Write one summary: insert, or update the summary columns of the row with its key (in one transaction)."""
    with db.transaction():
        pid, created_patient = patient_id(db, s.patient, who)
        row = db.one("SELECT id FROM sessions WHERE log_key = ?", (s.key,))
        values = (s.size, pid, s.started, s.day, s.script, s.script_sha256, s.profile_sha256, s.planned_reps,
                  s.reps_done, s.ending, s.reversals, s.pauses, s.session_s, s.runs, now_iso())
        if row is None:
            sid = db.insert("INSERT INTO sessions (log_bytes, patient_id, started, day, script, script_sha256, "
                            "profile_sha256, planned_reps, reps_done, ending, reversals, pauses, session_s, runs, "
                            "imported, log_key, log_path, running) VALUES "
                            "(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                            (*values, s.key, path, int(bool(running))))
            created = True
        else:
            sid = int(row["id"])
            db.execute("UPDATE sessions SET log_bytes = ?, patient_id = ?, started = ?, day = ?, script = ?, "
                       "script_sha256 = ?, profile_sha256 = ?, planned_reps = ?, reps_done = ?, ending = ?, "
                       "reversals = ?, pauses = ?, session_s = ?, runs = ?, imported = ? WHERE id = ?", (*values, sid))
            if running is not None:
                db.execute("UPDATE sessions SET running = ? WHERE id = ?", (int(running), sid))
            db.execute("DELETE FROM session_rom WHERE session_id = ?", (sid,))
            created = False
        db.many("INSERT INTO session_rom (session_id, joint, lo, hi) VALUES (?, ?, ?, ?)",
                [(sid, j, a, b) for j, (a, b) in s.rom.items()])
        if created:
            record(db, who, "session.import", f"session {sid}", f"patient {pid}")
    return Imported(sid, path, created, False, created_patient, s.patient)


def import_folder(db: Database, folder: str | os.PathLike[str], who: str = "clinic") -> tuple[list[Imported], list[str]]:
    """Every ``*.jsonl`` log in ``folder`` (new or grown ones read); the problems, one line each."""
    done, problems = [], []
    for path in sorted(Path(folder).glob("*.jsonl")):
        try:
            done.append(import_log(db, path, who))
        except UserError as err:
            problems.append(str(err))
    return done, problems
