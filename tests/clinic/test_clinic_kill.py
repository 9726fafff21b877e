"""``kill -9`` of the clinic mid-session: the session's own process ends it the loop's way (ramp to rest,
torque off), the log records the hang-up, and after a restart the partial session is in the history."""
from __future__ import annotations

import json
import re
import signal

from clinic_helpers import HAND, LONG, Served, csrf_of, needs_web, profile, wait_for, write

from controller.rehab.log import read_log


def test_kill_9_of_the_clinic_leaves_the_hand_at_rest_and_the_session_in_the_history(tmp_path):
    needs_web()
    from controller.play.config import load_play_setup
    from controller.rehab.runner import SessionOptions, prepare
    from firmware_sim import Emulator

    setup = load_play_setup(HAND)
    rest = prepare(SessionOptions(script=write(tmp_path, "s.yaml", LONG), profile=write(tmp_path, "p.yaml", profile("p-1")),
                                  hand=HAND)).plan.rest_posture
    goals, _ = setup.mapping.clamp(setup.mapping.goal_ticks(list(rest)))
    rest_goals = dict(zip(setup.mapping.ids, goals, strict=True))
    ids = list(setup.mapping.ids)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--port", emu.port) as served:
            token = csrf_of(served.get("/patients/new"))
            served.post("/patients/new", {"csrf": token, "code": "p-1", "name": "Ada", "notes": "", "profile": profile("p-1")})
            scripts = served.post("/scripts", {"csrf": token, "script": LONG})
            script_id = re.search(r'href="/scripts/(\d+)">long<', scripts).group(1)
            page = served.post("/patients/1/start", {"csrf": token, "script_id": script_id})
            assert "long" in page and 'id="live"' in page, page[-2000:]
            status = wait_for(lambda: (s := json.loads(served.get("/live/status")))["status"].get("session_s", 0) > 1.5 and s,
                              what="the session under way")
            assert not status["ended"]
            assert {emu.servo(i)["goal_position"] for i in ids} != set(rest_goals.values())    # flexing, not at rest
            served.proc.send_signal(signal.SIGKILL)
            served.proc.wait(10)
            # the worker saw its pipe end: the loop ramps to the rest posture, then torque off
            wait_for(lambda: {emu.servo(i)["torque_enable"] for i in ids} == {0}, timeout=30, what="torque off")
            assert {i: emu.servo(i)["goal_position"] for i in ids} == rest_goals
        (log_path,) = (tmp_path / "clinic.db.files" / "logs").glob("*.jsonl")
        log = wait_for(lambda: (lg := read_log(log_path)).end is not None and lg, timeout=30, what="the log's end")
        assert log.end["reason"] == "hung_up"
        with Served(tmp_path, "--port", emu.port) as again:
            page = again.get("/patients/1/history")
            assert "hung_up" in page and "long" in page
            assert "Ada" in again.get("/patients/1")                 # nothing else lost: the patient, ...
            assert "long" in again.get("/scripts")                   # ... the script, ...
            code = again.stop()
        assert code == 143, again.stderr
    from controller.clinic.schema import open_database

    db = open_database(str(tmp_path / "clinic.db"))
    row = db.one("SELECT ending, running, reps_done FROM sessions")
    assert row["ending"] == "hung_up" and row["running"] == 0
    actions = [r["action"] for r in db.query("SELECT action FROM audit ORDER BY id")]
    assert [a for a in actions if a != "script.add"][:3] == ["patient.create", "session.import", "session.start"]
    assert re.fullmatch(r"long-\d{8}-\d{6}-[0-9a-f]{6}\.jsonl", log_path.name)
    db.close()
