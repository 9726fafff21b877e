"""A patient's sessions from the database: the ``history --json`` contract, the trend per joint, the table.

``history_json`` is the contract for scripts and tests (docs/clinic.md): the patient's sessions
oldest first, each with ``started``, ``script``, ``reps_done``, ``planned_reps``, ``ending``,
``reversals`` and ``rom_deg`` ({joint: [min, max]}, over every rep of the session, from feedback).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from controller.clinic.db import Database, Row
from controller.errors import UserError
from controller.names import CHANNELS

SESSION_COLUMNS = ("s.id, s.started, s.day, s.script, s.reps_done, s.planned_reps, s.ending, s.reversals, s.pauses, "
                   "s.session_s, s.runs, s.running, s.pain, s.comment, s.log_path")


@dataclass
class History:
    patient: Row
    sessions: list[Row]                                              # oldest first
    rom: dict[int, dict[str, tuple[float, float]]] = field(default_factory=dict)   # session id -> joint -> range

    def joints(self) -> list[str]:
        seen = {j for r in self.rom.values() for j in r}
        return [c for c in CHANNELS if c in seen] + sorted(j for j in seen if j not in CHANNELS)


def patient_by_code(db: Database, code: str) -> Row:
    row = db.one("SELECT * FROM patients WHERE code = ?", (code,))
    if row is None:
        raise UserError(f"no patient {code!r} in the clinic database")
    return row


def history(db: Database, patient_id: int, since: str | None = None, until: str | None = None) -> History:
    """The patient's sessions (between two days, inclusive, when given) with their ROM per joint."""
    patient = db.one("SELECT * FROM patients WHERE id = ?", (patient_id,))
    if patient is None:
        raise UserError(f"no patient {patient_id}")
    where = "s.patient_id = ?"
    params: list[Any] = [patient_id]
    if since:
        where += " AND s.day >= ?"
        params.append(since)
    if until:
        where += " AND s.day <= ?"
        params.append(until)
    sessions = db.query(f"SELECT {SESSION_COLUMNS} FROM sessions s WHERE {where} ORDER BY s.started, s.id", params)
    out = History(patient, sessions)
    if sessions:
        rows = db.query(f"SELECT r.session_id, r.joint, r.lo, r.hi FROM session_rom r JOIN sessions s "
                        f"ON s.id = r.session_id WHERE {where}", params)
        for r in rows:
            out.rom.setdefault(int(r["session_id"]), {})[str(r["joint"])] = (float(r["lo"]), float(r["hi"]))
    return out


def history_json(db: Database, code: str) -> dict[str, Any]:
    """The contract of ``handctl clinic history --json``."""
    h = history(db, int(patient_by_code(db, code)["id"]))
    return {"patient": code, "sessions": [
        {"started": s["started"], "script": s["script"], "reps_done": s["reps_done"], "planned_reps": s["planned_reps"],
         "ending": s["ending"], "reversals": s["reversals"],
         "rom_deg": {j: [a, b] for j, (a, b) in h.rom.get(int(s["id"]), {}).items()}}
        for s in h.sessions]}


def trend(h: History, joints: Sequence[str] | None = None) -> dict[str, list[tuple[int, float, float]]]:
    """Per joint: (session number, lowest, highest) for every session that reached it, oldest first."""
    out: dict[str, list[tuple[int, float, float]]] = {}
    for n, s in enumerate(h.sessions, start=1):
        for joint, (lo, hi) in h.rom.get(int(s["id"]), {}).items():
            if joints is None or joint in joints:
                out.setdefault(joint, []).append((n, lo, hi))
    return out


def session(db: Database, session_id: int) -> Row:
    row = db.one(f"SELECT {SESSION_COLUMNS}, s.patient_id, s.log_key FROM sessions s WHERE s.id = ?", (session_id,))
    if row is None:
        raise UserError(f"no session {session_id}")
    return row


def session_rom(db: Database, session_id: int) -> dict[str, tuple[float, float]]:
    rows = db.query("SELECT joint, lo, hi FROM session_rom WHERE session_id = ?", (session_id,))
    found = {str(r["joint"]): (float(r["lo"]), float(r["hi"])) for r in rows}
    return {j: found[j] for j in CHANNELS if j in found} | {j: v for j, v in found.items() if j not in CHANNELS}


def rep_notes(db: Database, session_id: int) -> list[Row]:
    return db.query("SELECT rep_index, pain, comment, created, author FROM rep_notes WHERE session_id = ? ORDER BY id",
                    (session_id,))
