"""Session logs into the clinic's database: idempotent, linked to patients, and the history contract."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from clinic_helpers import ROOT, synthetic_log

from controller.clinic.history import history_json
from controller.clinic.importer import import_folder, import_log
from controller.clinic.schema import open_database
from controller.errors import UserError


@pytest.fixture
def db(tmp_path):
    d = open_database(str(tmp_path / "c.db"))
    yield d
    d.close()


def test_the_same_log_twice_is_one_session_and_an_unknown_patient_is_created(tmp_path, db):
    log = synthetic_log(tmp_path / "a.jsonl", "p-001", reps=5, reversals=2)
    first = import_log(db, log)
    assert first.created and first.patient_created and first.patient == "p-001"
    copy = tmp_path / "elsewhere" / "same.jsonl"
    copy.parent.mkdir()
    copy.write_bytes(log.read_bytes())
    again = import_log(db, copy)
    assert (again.session_id, again.created, again.unchanged) == (first.session_id, False, True)
    assert db.value("SELECT COUNT(*) AS n FROM sessions") == 1
    assert db.value("SELECT COUNT(*) AS n FROM patients") == 1
    row = db.one("SELECT * FROM sessions")
    assert (row["reps_done"], row["planned_reps"], row["ending"], row["reversals"], row["script"]) == (5, 5, "completed", 2, "cpm-fist")


def test_a_log_that_grew_updates_its_session_and_keeps_the_therapists_notes(tmp_path, db):
    log = synthetic_log(tmp_path / "a.jsonl", "p-001", reps=3, done=1, end=None)   # killed after rep 1
    sid = import_log(db, log).session_id
    assert db.one("SELECT ending, reps_done FROM sessions")["ending"] == "killed"
    db.execute("UPDATE sessions SET pain = 3, comment = 'tired' WHERE id = ?", (sid,))
    with open(log, "a") as fh:     # the session resumed and finished
        fh.write(json.dumps({"event": "session_end", "reason": "completed", "reps_completed": 3, "next_rep": 3,
                             "session_s": 9.0}) + "\n")
    again = import_log(db, log)
    assert again.session_id == sid and not again.created and not again.unchanged
    row = db.one("SELECT ending, pain, comment FROM sessions WHERE id = ?", (sid,))
    assert (row["ending"], row["pain"], row["comment"]) == ("completed", 3, "tired")


def test_history_json_is_the_contract_oldest_first(tmp_path, db):
    synthetic_log(tmp_path / "b.jsonl", "p-1", reps=4, started="2026-01-07T09:00:00+00:00", rom_hi=62.0, reversals=1)
    synthetic_log(tmp_path / "a.jsonl", "p-1", reps=4, started="2026-01-05T09:00:00+00:00", rom_hi=55.0)
    synthetic_log(tmp_path / "c.jsonl", "other", reps=2)
    done, problems = import_folder(db, tmp_path)
    assert len(done) == 3 and problems == []
    data = history_json(db, "p-1")
    assert data["patient"] == "p-1"
    assert [s["started"] for s in data["sessions"]] == ["2026-01-05T09:00:00+00:00", "2026-01-07T09:00:00+00:00"]
    first = data["sessions"][0]
    assert set(first) == {"started", "script", "reps_done", "planned_reps", "ending", "reversals", "rom_deg"}
    assert (first["script"], first["reps_done"], first["planned_reps"], first["ending"], first["reversals"]) == \
        ("cpm-fist", 4, 4, "completed", 0)
    # the range over all reps: lowest low, highest high (rep i reaches rom_hi - 1 + i/1000 on index.mcp)
    assert first["rom_deg"]["index.mcp"] == pytest.approx([0.5, 54.0], abs=0.01)
    assert data["sessions"][1]["rom_deg"]["index.mcp"][1] == pytest.approx(61.0, abs=0.01)
    assert data["sessions"][1]["reversals"] == 1
    with pytest.raises(UserError, match="no patient 'nobody'"):
        history_json(db, "nobody")


def test_a_torn_last_line_is_dropped_and_a_bad_log_is_one_line(tmp_path, db):
    log = synthetic_log(tmp_path / "a.jsonl", "p", reps=2)
    with open(log, "a") as fh:
        fh.write('{"event": "rep", "rep_ind')           # killed mid-write
    assert import_log(db, log).created
    bad = tmp_path / "bad.jsonl"
    bad.write_text(log.read_text().splitlines()[0] + "\n" + '{"event": "rep", "rep_index": "x"}\n')
    with pytest.raises(UserError) as err:
        import_log(db, bad)
    assert str(err.value).startswith(f"{bad}:2: rep event:")
    assert db.value("SELECT COUNT(*) AS n FROM sessions") == 1          # nothing of the bad log was saved


def test_cli_import_and_history(tmp_path):
    a = synthetic_log(tmp_path / "a.jsonl", "p-9", reps=3, end="stopped", done=2)
    db = str(tmp_path / "c.db")

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "controller", "clinic", *args], capture_output=True, text=True,
                              cwd=ROOT, timeout=120)

    first = cli("import", "--db", db, str(a), str(a))
    assert first.returncode == 0, first.stderr
    assert "new session 1 for patient p-9 (a new patient)" in first.stderr and "unchanged 1" in first.stderr
    out = cli("history", "--db", db, "--patient", "p-9", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert [(s["reps_done"], s["planned_reps"], s["ending"]) for s in data["sessions"]] == [(2, 3, "stopped")]
    missing = cli("history", "--db", db, "--patient", "nobody", "--json")
    assert missing.returncode == 1 and missing.stderr.strip() == "handctl: no patient 'nobody' in the clinic database"
    broken = tmp_path / "x.jsonl"
    broken.write_text("not json\n")
    bad = cli("import", "--db", db, str(broken))
    assert bad.returncode == 1 and "Traceback" not in bad.stderr and f"{broken}:1:" in bad.stderr


def test_import_skips_traces_unread_but_checks_every_other_event(tmp_path, db):
    from controller.rehab.log import read_log

    log = synthetic_log(tmp_path / "a.jsonl", "p", reps=2)
    lines = log.read_text().splitlines()
    bad_trace = [ln.replace('"t":[', '"t":["x",', 1) if ln.startswith('{"event":"trace"') else ln for ln in lines]
    log.write_text("\n".join(bad_trace) + "\n")
    with pytest.raises(UserError, match="trace event: t must be a list of numbers"):
        read_log(log)                                   # the report refuses it ...
    assert [e["event"] for e in read_log(log, skip=frozenset({"trace"})).events].count("trace") == 0
    assert import_log(db, log).created                  # ... the import has no use for traces
    inf = tmp_path / "inf.jsonl"
    inf.write_text("\n".join(ln.replace('"t_end":', '"t_end":Infinity,"x":', 1) if ln.startswith('{"event":"rep",')
                             else ln for ln in lines) + "\n")
    with pytest.raises(UserError, match="rep event: t_end must be a number, got inf"):
        import_log(db, inf)
