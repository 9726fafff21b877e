"""`handctl session` end to end through the real loop, bus driver and vendor SDK against firmware_sim.

Short sessions (fast moves, 0.1 s holds) keep each run to a few seconds.
"""
from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rehab_helpers import write

from controller.names import CHANNEL_INDEX, CHANNELS
from controller.rehab import runner as runner_module
from controller.rehab.events import EventKind, Reversal, SessionStart, Trace
from controller.rehab.executor import SessionSource
from controller.rehab.log import read_log, resume_point
from controller.rehab.profile import file_sha256
from controller.rehab.report import write_report
from controller.rehab.runner import SessionOptions, run_session

ROOT = Path(__file__).resolve().parents[2]
HAND = str(ROOT / "configs" / "hand.yaml")

SHORT = """
name: short
speed: 300
hold: 0.1
rest: 0.1
blocks:
  - name: fist
    exercise: cycle
    to: full_fist
    reps: 2
    sets: 2
  - name: hook
    exercise: cycle
    to: hook
    reps: 1
"""
# Asks far more than the profile allows: pip 110, mcp 90, dip 90.
GREEDY = """
name: greedy
speed: 300
hold: 0.2
blocks:
  - name: max
    exercise: cycle
    to: {"*": 0, "*.mcp": 90, "*.pip": 110, "*.dip": 90}
    reps: 2
"""
PROFILE = """
patient: test
rom: {"*": [0, 80], "*.pip": [0, 60], "*.dip": [0, 50]}
max_speed: 300
load_reversal: {threshold: 24%, hold: 0.2, reduce_to: 80%, stop_after: 5}
"""


def run(tmp_path: Path, script: str, profile: str = PROFILE, **kw) -> tuple[int, Path]:
    s = write(tmp_path, "s.yaml", script)
    p = write(tmp_path, "p.yaml", profile)
    logs = tmp_path / "logs"
    code = run_session(SessionOptions(script=s, profile=p, hand=HAND, log_dir=str(logs), keys=False, **kw))
    (log,) = logs.glob("*.jsonl")
    return code, log


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("short")
    code, log = run(tmp, SHORT)
    return tmp, code, log


def _assert_each_rep_reaches_its_plan(reps: list[dict]) -> None:
    """Feedback (present positions through the tendon mapping) reaches each rep's planned range."""
    for rep in reps:
        assert set(rep["rom_deg"]) == set(rep["target_deg"])
        for joint, (lo, hi) in rep["rom_deg"].items():
            want_lo, want_hi = rep["target_deg"][joint]
            assert hi == pytest.approx(want_hi, abs=2.0), (rep["rep_index"], joint)
            assert lo == pytest.approx(want_lo, abs=2.0), (rep["rep_index"], joint)


def test_a_short_session_logs_every_rep_with_its_achieved_rom(short_run):
    tmp, code, log_path = short_run
    assert code == 0
    log = read_log(log_path)
    start = log.start
    assert start["script_sha256"] == file_sha256(tmp / "s.yaml")
    assert start["profile_sha256"] == file_sha256(tmp / "p.yaml")
    assert start["planned_reps"] == 5
    reps = log.reps
    assert [(r["block_name"], r["set"], r["rep"], r["completed"]) for r in reps] == [
        ("fist", 1, 1, True), ("fist", 1, 2, True), ("fist", 2, 1, True), ("fist", 2, 2, True), ("hook", 1, 1, True)]
    _assert_each_rep_reaches_its_plan(reps)
    for rep in reps:
        assert rep["t_end"] > rep["t_start"] and rep["motion_s"] > 0
        assert 0 < rep["peak_load"]["index.pip"] < 0.24
        assert rep["reversals"] == 0 and rep["faults"] == []
        traced = [e for e in log.of(EventKind.TRACE, Trace) if e["rep_index"] == rep["rep_index"]]
        assert traced and sum(len(e["t"]) for e in traced) >= 5
        assert set(traced[0]["load"]) == set(rep["rom_deg"])
    assert reps[0]["rom_deg"]["index.pip"][1] == pytest.approx(60.0, abs=2.0)
    assert reps[4]["rom_deg"]["index.dip"][1] == pytest.approx(50.0, abs=2.0)     # hook dip 75 → profile 50
    end = log.end
    assert end["reason"] == "completed" and end["reps_completed"] == 5


def test_the_report_of_a_session(short_run, tmp_path):
    _, _, log_path = short_run
    text, md, png = write_report(read_log(log_path), tmp_path / "report")
    assert "Reps completed: **5 of 5** planned" in text and "| index.pip |" in text
    assert md.read_text() == text
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_the_profile_rom_is_never_exceeded_in_commands_or_on_the_hand(tmp_path, monkeypatch):
    from firmware_sim import Emulator

    sent: list[list[float]] = []

    class Recording(SessionSource):
        def target(self, t, feedback):
            out = super().target(t, feedback)
            if out is not None:
                sent.append(list(out))
            return out

    monkeypatch.setattr(runner_module, "SessionSource", Recording)
    trace = tmp_path / "trace.csv"
    with Emulator(protocol="dynamixel", hand=HAND, trace=str(trace)) as emu:
        code, log_path = run(tmp_path, GREEDY, port=emu.port)
        final = emu.joint_angles()
    assert code == 0 and sent
    hi = {c: (60 if c.endswith(".pip") else 50 if c.endswith(".dip") else 80) for c in CHANNELS}
    for cmd in sent:
        for c in CHANNELS:
            assert -1e-9 <= cmd[CHANNEL_INDEX[c]] <= hi[c] + 1e-9, (c, cmd[CHANNEL_INDEX[c]])
    # The simulated hand's own joint angles, every traced instant (servo tracking allows ~1°).
    with open(trace) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) > 50
    reached = {c: max(float(r[f"{c}.deg"]) for r in rows if r.get(f"{c}.deg") not in ("", None)) for c in CHANNELS
               if f"{c}.deg" in rows[0]}
    assert reached, rows[0].keys()
    for c, value in reached.items():
        assert value <= hi[c] + 1.0, (c, value)
    assert reached["index.pip"] > 55     # and it did go there
    log = read_log(log_path)
    notices = log.start["notices"]
    assert any("asks index.pip, middle.pip, ring.pip, little.pip up to 110° but profile test allows 60°" in n
               for n in notices)
    assert all(abs(v) < 3 for v in final.values())     # back at rest


def test_a_spasm_triggers_a_reversal_that_is_logged(tmp_path):
    script = SHORT.replace("sets: 2", "sets: 1").replace("reps: 1\n", "reps: 1\n    sets: 1\n")
    code, log_path = run(tmp_path, script, sim_faults="spasm:joint=index.pip,from=35,to=70,gain=20")
    assert code == 0
    log = read_log(log_path)
    rev = log.of(EventKind.REVERSAL, Reversal)
    assert rev, "no reversal"
    first = rev[0]
    assert first["joint"] == "index.pip" and first["servo"] == 5
    assert 35 <= first["angle_deg"] <= 60 and first["load"] > first["threshold"] == 0.24
    rep0 = log.reps[0]
    assert rep0["reversals"] >= 1 and rep0["completed"]
    # Reversed, then resumed at a reduced ROM: the rep never got near the planned 60° of pip (the
    # commanded angle overshoots the reversal point by at most the two confirming samples at 300°/s).
    assert rep0["target_deg"]["index.pip"][1] == 60.0
    assert rep0["rom_deg"]["index.pip"][1] < first["commanded_deg"] + 8.0 < 60.0
    assert log.end["reason"] == "completed"


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out += [int(x) for x in (task / "children").read_text().split()]
    return out


def _wait_for(path: Path, predicate, timeout: float = 30.0) -> list[dict]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            events = []
            for line in path.read_text().splitlines():
                with contextlib.suppress(json.JSONDecodeError):
                    events.append(json.loads(line))
            if predicate(events):
                return events
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting on {path}")


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "controller", *args], cwd=ROOT, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_sigkill_mid_rep_leaves_a_log_that_resume_continues(tmp_path):
    s = write(tmp_path, "s.yaml", SHORT)
    p = write(tmp_path, "p.yaml", PROFILE)
    logs = tmp_path / "logs"
    proc = _cli("session", s, "--profile", p, "--log", str(logs), "--no-keys")
    try:
        deadline = time.monotonic() + 30
        while not list(logs.glob("*.jsonl")) and time.monotonic() < deadline:
            time.sleep(0.05)
        (log_path,) = logs.glob("*.jsonl")
        _wait_for(log_path, lambda ev: any(e["event"] == "rep_start" and e["rep_index"] == 2 for e in ev))
        time.sleep(0.15)                                  # inside rep 3 (about 0.7 s long)
        children = _children(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # The built-in emulator (a child of the killed process) is orphaned by SIGKILL; end it by its pid.
    for c in children:
        with contextlib.suppress(ProcessLookupError):
            os.kill(c, signal.SIGTERM)
    log = read_log(log_path)                                # valid, whatever the kill interrupted
    assert log.end is None
    point = resume_point(log)
    assert point.next_rep == 2 and point.completed == 2 and point.last_reason == "killed"
    assert [r["rep_index"] for r in log.reps if r["completed"]] == [0, 1]

    done = _cli("session", "--resume", str(log_path), "--no-keys")
    _out, err = done.communicate(timeout=60)
    assert done.returncode == 0, err
    assert "resuming at block 'fist' set 2 rep 1" in err
    log = read_log(log_path)
    kinds = [e["event"] for e in log.events]
    assert kinds.count("session_start") == 1 and kinds.count("session_resume") == 1
    assert sorted(r["rep_index"] for r in log.reps if r["completed"]) == [0, 1, 2, 3, 4]
    assert log.end["reason"] == "completed"
    resume = log.of(EventKind.SESSION_RESUME, SessionStart)[0]
    assert resume["next_rep"] == 2 and resume["elapsed_s"] >= point.elapsed_s - 1e-9
    # Session time goes on from where the first run stopped.
    assert log.reps[-1]["t_end"] > resume["elapsed_s"]
    # A finished session cannot be resumed again; an edited script cannot be resumed at all.
    again = _cli("session", "--resume", str(log_path), "--no-keys")
    _, err = again.communicate(timeout=30)
    assert again.returncode == 1 and "already complete" in err


def test_resume_refuses_a_changed_script(tmp_path):
    s = write(tmp_path, "s.yaml", SHORT)
    p = write(tmp_path, "p.yaml", PROFILE)
    log = tmp_path / "x.jsonl"
    start = {"event": "session_start", "format": "handctl-rehab-log", "version": 1, "script": s, "profile": p,
             "script_sha256": "0" * 64, "profile_sha256": file_sha256(p), "hand": HAND, "speed_factor": 1.0}
    log.write_text(json.dumps(start) + "\n")
    proc = _cli("session", "--resume", str(log), "--no-keys")
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert err.strip().splitlines()[-1].startswith(f"{log}:1: script {s} has changed since the session started")


def test_signals_skip_and_stop_safely(tmp_path):
    s = write(tmp_path, "s.yaml", SHORT)
    p = write(tmp_path, "p.yaml", PROFILE)
    logs = tmp_path / "logs"
    proc = _cli("session", s, "--profile", p, "--log", str(logs), "--no-keys")
    try:
        deadline = time.monotonic() + 30
        while not list(logs.glob("*.jsonl")) and time.monotonic() < deadline:
            time.sleep(0.05)
        (log_path,) = logs.glob("*.jsonl")
        _wait_for(log_path, lambda ev: any(e["event"] == "rep_start" for e in ev))
        time.sleep(0.2)
        proc.send_signal(signal.SIGUSR1)                # pause
        _wait_for(log_path, lambda ev: any(e["event"] == "pause" for e in ev))
        proc.send_signal(signal.SIGUSR1)                # resume
        _wait_for(log_path, lambda ev: any(e["event"] == "resume" for e in ev))
        proc.send_signal(signal.SIGUSR2)                # skip the fist block
        _wait_for(log_path, lambda ev: any(e["event"] == "rep_start" and e["block_name"] == "hook" for e in ev))
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)                 # stop: ramp to rest
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    log = read_log(log_path)
    kinds = [e["event"] for e in log.events]
    assert {"pause", "resume", "skip"} <= set(kinds)
    assert log.reps[0]["reason"] == "skipped" and log.reps[0]["pauses"] == 1
    assert log.end["reason"] == "interrupted"
    assert log.reps[-1]["block_name"] == "hook" and log.reps[-1]["completed"] is False


@pytest.mark.parametrize("args, words", [
    (["session", "MISSING.yaml", "--profile", "profiles/healthy.yaml"], "MISSING.yaml: cannot read file"),
    (["session", "sessions/cpm-fist.yaml"], "give the patient's --profile PROFILE"),
    (["session", "sessions/cpm-fist.yaml", "--profile", "sessions/cpm-fist.yaml"], "not a patient profile"),
    (["session", "sessions/cpm-fist.yaml", "--profile", "profiles/healthy.yaml", "--speed", "0"], "--speed"),
    (["report", "MISSING.jsonl", "--out", "/tmp/x"], "MISSING.jsonl: cannot read the session log"),
])
def test_bad_input_is_one_line_and_exit_1(args, words, capsys, monkeypatch):
    from controller.cli import main

    monkeypatch.chdir(ROOT)
    assert main(args) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err and "Traceback" not in err


def test_the_cli_exits_1_without_a_traceback():
    proc = _cli("session", "sessions/cpm-fist.yaml", "--profile", "MISSING.yaml")
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 1 and err.strip() == "MISSING.yaml: cannot read file: No such file or directory"


def test_check_prints_the_plan_and_what_the_profile_limits(capsys, monkeypatch):
    from controller.cli import main

    monkeypatch.chdir(ROOT)
    assert main(["session", "sessions/cpm-fist.yaml", "--profile", "profiles/post-surgery.yaml", "--check"]) == 0
    err = capsys.readouterr().err
    assert ("sessions/cpm-fist.yaml:13: note: block 'cpm' asks index.pip, middle.pip, ring.pip, little.pip up to "
            "100° but profile post-surgery allows 70°; they will be limited to 70°") in err
    assert "reps per set" in err


def test_a_session_on_the_feetech_hand_reaches_the_planned_rom(tmp_path):
    """The same session on the STS3215 hand (Feetech SDK, sign-magnitude registers, per-servo sync-read
    replies): every rep completes and the feedback reaches the planned range."""
    s = write(tmp_path, "s.yaml", SHORT.replace("sets: 2", "sets: 1"))
    p = write(tmp_path, "p.yaml", PROFILE)
    logs = tmp_path / "logs"
    code = run_session(SessionOptions(script=s, profile=p, hand=str(ROOT / "configs" / "hand-feetech.yaml"),
                                      log_dir=str(logs), keys=False))
    (log_path,) = logs.glob("*.jsonl")
    assert code == 0
    log = read_log(log_path)
    reps = log.reps
    assert [(r["block_name"], r["completed"]) for r in reps] == [("fist", True), ("fist", True), ("hook", True)]
    _assert_each_rep_reaches_its_plan(reps)
    assert all(rep["reversals"] == 0 and rep["faults"] == [] for rep in reps)
    assert log.end["reason"] == "completed"
