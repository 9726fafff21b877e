"""Patients, their profile versions and the script library: the clinic's own records.

A patient has a code (the profile's ``patient:`` identifier, the one thing a session log carries) and
a name and notes that stay in the database. Each save of a profile is a new version; the newest is
in force. A script is stored once per content (its SHA-256). For a run, the profile and script in
force are written to the clinic's files folder under names made of the code or script name and the
hash, never overwritten, so a log's ``profile``/``script`` paths and hashes stay true.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from controller.clinic.db import Database, Row
from controller.clinic.users import now_iso, record
from controller.errors import UserError
from controller.formats.filenames import safe_stem
from controller.formats.safe_write import Overwrite, write_text
from controller.rehab.script import SessionScript

PROFILE_TEMPLATE = """\
patient: {code}
description: ""
notes: |
  (the therapist's notes for this profile)
rom:                      # allowed ROM per joint, degrees: [min, max]
  "*": [0, 60]
max_speed: 10 deg/s
load_reversal:
  threshold: 25%
  hold: 3 s
  reduce_to: 70%
  stop_after: 3
"""


def create_patient(db: Database, code: str, name: str, notes: str, profile_yaml: str, who: str) -> int:
    """A new patient with its first profile (validated by the caller), in one transaction."""
    with db.transaction():
        if db.one("SELECT id FROM patients WHERE code = ?", (code,)) is not None:
            raise UserError(f"a patient with code {code!r} exists already; codes are unique")
        stamp = now_iso()
        pid = db.insert("INSERT INTO patients (code, name, notes, archived, created, updated) VALUES (?, ?, ?, 0, ?, ?)",
                        (code, name, notes, stamp, stamp))
        _add_profile(db, pid, profile_yaml, who)
        record(db, who, "patient.create", f"patient {pid}")
    return pid


def update_patient(db: Database, pid: int, name: str, notes: str, who: str) -> None:
    with db.transaction():
        patient(db, pid)
        db.execute("UPDATE patients SET name = ?, notes = ?, updated = ? WHERE id = ?", (name, notes, now_iso(), pid))
        record(db, who, "patient.edit", f"patient {pid}")


def set_archived(db: Database, pid: int, archived: bool, who: str) -> None:
    with db.transaction():
        patient(db, pid)
        db.execute("UPDATE patients SET archived = ?, updated = ? WHERE id = ?", (int(archived), now_iso(), pid))
        record(db, who, "patient.archive" if archived else "patient.restore", f"patient {pid}")


def patient(db: Database, pid: int) -> Row:
    row = db.one("SELECT * FROM patients WHERE id = ?", (pid,))
    if row is None:
        raise UserError("no such patient")
    return row


def patients(db: Database, archived: bool = False) -> list[Row]:
    """Patients with their last session's day and their session count, by code."""
    return db.query("SELECT p.id, p.code, p.name, p.archived, COUNT(s.id) AS sessions, MAX(s.day) AS last_day "
                    "FROM patients p LEFT JOIN sessions s ON s.patient_id = p.id WHERE p.archived = ? "
                    "GROUP BY p.id, p.code, p.name, p.archived ORDER BY p.code", (int(archived),))


def _add_profile(db: Database, pid: int, text: str, who: str) -> int:
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return db.insert("INSERT INTO profiles (patient_id, yaml, sha256, created, author) VALUES (?, ?, ?, ?, ?)",
                     (pid, text, digest, now_iso(), who))


def save_profile(db: Database, pid: int, text: str, who: str) -> int:
    """A new version of the patient's profile (validated by the caller); unchanged text adds none."""
    with db.transaction():
        patient(db, pid)
        current = current_profile(db, pid)
        if current is not None and current["yaml"] == text:
            return int(current["id"])
        version = _add_profile(db, pid, text, who)
        db.execute("UPDATE patients SET updated = ? WHERE id = ?", (now_iso(), pid))
        record(db, who, "profile.edit", f"patient {pid}", f"profile version {version}")
    return version


def current_profile(db: Database, pid: int) -> Row | None:
    return db.one("SELECT * FROM profiles WHERE patient_id = ? ORDER BY id DESC LIMIT 1", (pid,))


# -- scripts --------------------------------------------------------------------------------------
def add_script(db: Database, text: str, script: SessionScript, who: str) -> tuple[int, bool]:
    """Store a validated script; (its id, True if it is new). The same text twice is one script."""
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    with db.transaction():
        row = db.one("SELECT id, archived FROM scripts WHERE sha256 = ?", (digest,))
        if row is not None:
            if row["archived"]:
                db.execute("UPDATE scripts SET archived = 0 WHERE id = ?", (row["id"],))
            return int(row["id"]), False
        sid = db.insert("INSERT INTO scripts (name, description, yaml, sha256, archived, created) VALUES (?, ?, ?, ?, 0, ?)",
                        (script.name, script.description, text, digest, now_iso()))
        record(db, who, "script.add", f"script {sid}", script.name)
    return sid, True


def scripts(db: Database, archived: bool = False) -> list[Row]:
    return db.query("SELECT id, name, description, sha256, created FROM scripts WHERE archived = ? ORDER BY name, id",
                    (int(archived),))


def script(db: Database, sid: int) -> Row:
    row = db.one("SELECT * FROM scripts WHERE id = ?", (sid,))
    if row is None:
        raise UserError("no such script")
    return row


def archive_script(db: Database, sid: int, who: str) -> None:
    with db.transaction():
        script(db, sid)
        db.execute("UPDATE scripts SET archived = 1 WHERE id = ?", (sid,))
        record(db, who, "script.archive", f"script {sid}")


# -- files for a run --------------------------------------------------------------------------------
def run_file(folder: str | os.PathLike[str], kind: str, stem: str, text: str) -> str:
    """``folder/kind/<stem>-<sha12>.yaml`` with ``text`` (written once; the same text, the same file)."""
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    where = Path(folder) / kind
    where.mkdir(parents=True, exist_ok=True)
    path = where / f"{safe_stem(stem)}-{digest[:12]}.yaml"
    if path.is_file() and not path.is_symlink() and hashlib.sha256(path.read_bytes()).hexdigest() == digest:
        return str(path)
    write_text(path, text, Overwrite.REPLACE)
    return str(path)
