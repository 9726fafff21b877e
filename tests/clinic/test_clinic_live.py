"""Sessions run by the clinic on the emulator (real loop, real SDK over a pty, the session in a worker
process): pause, resume, skip, stop, the live status rate, one writer per hand, the log imported."""
from __future__ import annotations

import time

import pytest
from clinic_helpers import HAND, LONG, SHORT, profile, wait_for

from controller.clinic import forms, records
from controller.clinic.runs import Runs
from controller.clinic.schema import open_database
from controller.errors import UserError
from controller.model.hand import load_hand
from controller.rehab.log import read_log


def setup(tmp_path, port=None, text=LONG):
    db = open_database(str(tmp_path / "c.db"))
    hand = load_hand(HAND)
    pid = records.create_patient(db, "p-1", "Ada", "", profile("p-1"), "anna")
    sid = records.add_script(db, text, forms.script_text(text, hand), "anna")[0]
    return db, Runs(db, tmp_path / "files", HAND, port=port), pid, sid


def test_the_clinic_pauses_resumes_skips_and_stops_a_session_and_imports_its_log(tmp_path):
    db, runs, pid, sid = setup(tmp_path)
    run = runs.start(pid, sid, "anna")
    try:
        row = db.one("SELECT running, ending FROM sessions WHERE id = ?", (run.session_id,))
        assert row == {"running": 1, "ending": "killed"}          # in the history from its first line on
        wait_for(lambda: run.status.get("rep_index") is not None, what="the first status")
        v0, t0 = run.version, time.monotonic()
        time.sleep(1.0)
        rate = (run.version - v0) / (time.monotonic() - t0)
        assert rate >= 10.0, f"live status at {rate:.1f} Hz"
        status = run.status
        assert set(status["posture_deg"]) == set(status["feedback_deg"]) and "index.pip" in status["load"]
        assert status["block_name"] == "fist" and status["blocks"] == 2

        with pytest.raises(UserError, match=r"the hand is busy: session 'long' for patient p-1 is running \(started \d\d:\d\d by anna\)"):
            runs.start(pid, sid, "ben")

        runs.control("pause", "anna")
        wait_for(lambda: run.status.get("paused"), what="paused")
        runs.control("pause", "anna")              # a second press does nothing more
        held = run.status["session_s"]
        time.sleep(0.6)
        assert run.status["paused"] and run.status["session_s"] == pytest.approx(held, abs=0.15)
        runs.control("resume", "anna")
        wait_for(lambda: not run.status.get("paused"), what="resumed")
        runs.control("skip", "anna")
        wait_for(lambda: run.status.get("block_name") == "hook", what="the second block")
        runs.control("stop", "anna")
        assert run.worker is not None and run.worker.wait(30), "the session did not end"
    finally:
        runs.shutdown(wait_s=30)
    assert run.ended and run.end_reason == "stopped" and run.exit_code == 0
    row = db.one("SELECT running, ending, reps_done, planned_reps FROM sessions WHERE id = ?", (run.session_id,))
    assert row["running"] == 0 and row["ending"] == "stopped" and row["reps_done"] < row["planned_reps"] == 40
    log = read_log(run.log_file)                     # the terminal's log format, unchanged
    kinds = [e["event"] for e in log.events]
    assert kinds.count("pause") == 1 and kinds.count("resume") == 1 and "skip" in kinds and "stop" in kinds
    assert log.end["reason"] == "stopped"
    reasons = [r.get("reason") for r in log.reps if not r.get("completed")]
    assert reasons == ["skipped", "stopped"]
    actions = [r["action"] for r in db.query("SELECT action FROM audit ORDER BY id")]
    assert [a for a in actions if a.startswith("session.")] == \
        ["session.import", "session.start", "session.pause", "session.pause", "session.resume", "session.skip",
         "session.stop", "session.end"]
    assert runs.busy() is None
    db.close()


def test_a_port_another_program_holds_is_refused_with_its_pid(tmp_path):
    from controller.bus import portlock
    from firmware_sim import Emulator

    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        db, runs, pid, sid = setup(tmp_path, port=emu.port, text=SHORT)
        lock = portlock.acquire(emu.port)            # as a terminal `handctl session` on that port would
        try:
            with pytest.raises(UserError, match=rf"port busy: {emu.port} used by PID \d+"):
                runs.start(pid, sid, "anna")
        finally:
            lock.release()
        assert runs.busy() is None
        run = runs.start(pid, sid, "anna")           # free again: the session runs on that port
        assert run.worker is not None and run.worker.wait(60)
        assert run.end_reason == "completed" and run.exit_code == 0
        assert db.one("SELECT ending, reps_done FROM sessions") == {"ending": "completed", "reps_done": 6}
        db.close()
