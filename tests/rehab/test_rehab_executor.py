"""The session source run tick by tick with plain data: reps, limits, pause/skip/stop, reverse-on-load."""
from __future__ import annotations

import json
import typing
from types import SimpleNamespace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rehab_helpers import box_hand, drive

from controller.formats.yamlio import loads
from controller.names import CHANNEL_INDEX, CHANNELS
from controller.rehab.events import EVENT_TYPES, EventKind
from controller.rehab.executor import Controls, SessionSource, reversal_settings
from controller.rehab.log_schema import check_event
from controller.rehab.planner import plan_session
from controller.rehab.profile import parse_profile
from controller.rehab.script import parse_script

SCRIPT = """
speed: 100
hold: 0.2
rest: 0.3
blocks:
  - name: fist
    exercise: cycle
    to: full_fist
    reps: 2
    sets: 2
  - name: hook
    exercise: cycle
    to: hook
    reps: 2
"""
PROFILE = """
patient: test
rom: {"*": [0, 80], "*.pip": [0, 70]}
max_speed: 200
load_reversal: {threshold: 0.4, hold: 0.2, reduce_to: 80%, stop_after: 3}
"""
PIP = CHANNEL_INDEX["index.pip"]


def make(script: str = SCRIPT, profile: str | None = PROFILE, **kw):
    s = parse_script(loads(script, "s.yaml"), "s.yaml")
    p = parse_profile(loads(profile, "p.yaml"), "p.yaml") if profile else None
    plan = plan_session(s, p, box_hand())
    events: list[dict] = []
    controls = Controls()
    src = SessionSource(plan, events.append, reversal_settings(plan), controls, **kw)
    return plan, src, events, controls


def kinds(events, kind):
    return [e for e in events if e["event"] == kind]


def test_every_logged_field_is_declared_and_passes_the_log_checks():
    """The TypedDicts of rehab/events.py are the whole shape: every field the executor writes is
    declared for its kind, and every event passes the checks a read applies."""
    _, src, events, controls = make(profile=PROFILE.replace("stop_after: 3", "stop_after: 100"))

    def keys(n, t):
        if n in (40, 60):
            controls.request("pause")   # a toggle: pause, then resume

    drive(src, dt=0.01, load=spasm, on_tick=keys)
    seen = set()
    for n, event in enumerate(events, start=1):
        kind = EventKind(event["event"])
        seen.add(kind)
        declared = typing.get_type_hints(EVENT_TYPES[kind])
        assert set(event) <= set(declared), (kind, set(event) - set(declared))
        check_event(json.loads(json.dumps(event)), "mem", n)
    assert {EventKind.REP_START, EventKind.REP, EventKind.TRACE, EventKind.REVERSAL, EventKind.PAUSE,
            EventKind.RESUME, EventKind.SESSION_END} <= seen


def test_full_session_logs_every_rep_in_order_and_stays_inside_the_limits():
    plan, src, events, _ = make()
    commands = drive(src, dt=0.01)
    reps = kinds(events, "rep")
    assert [(r["block_name"], r["set"], r["rep"]) for r in reps] == \
        [("fist", 1, 1), ("fist", 1, 2), ("fist", 2, 1), ("fist", 2, 2), ("hook", 1, 1), ("hook", 1, 2)]
    assert all(r["completed"] for r in reps)
    assert kinds(events, "session_end")[-1]["reason"] == "completed"
    lim = plan.blocks[0].limits
    caps = lim.max_speed_dps
    for a, b in zip(commands, commands[1:], strict=False):
        assert lim.contains(b)
        assert all(abs(y - x) <= c * 0.01 * (1 + 1e-6) + 1e-9 for x, y, c in zip(a, b, caps, strict=False))
    # Achieved ROM from feedback (here a perfect hand): the limited full fist.
    assert reps[0]["rom_deg"]["index.pip"] == [0.0, 70.0]
    assert reps[0]["rom_deg"]["index.mcp"] == [0.0, 80.0]
    assert reps[0]["peak_load"]["index.pip"] == pytest.approx(0.05)
    assert reps[2]["rest_s"] == pytest.approx(0.3, abs=0.02) and reps[0]["rest_s"] == 0
    assert reps[0]["motion_s"] > 0 and reps[0]["hold_s"] == pytest.approx(0.4, abs=0.02)
    assert commands[-1] == pytest.approx(list(plan.rest_posture))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hi=st.lists(st.integers(5, 120), min_size=3, max_size=3), lo=st.integers(-30, 4),
       ask=st.lists(st.integers(-60, 170), min_size=15, max_size=15))
def test_the_profile_rom_is_never_exceeded_whatever_the_script_asks(hi, lo, ask):
    joints = ", ".join(f"{c}: {a}" for c, a in zip(CHANNELS, ask, strict=False))
    script = f"speed: 400\nhold: 0\nblocks:\n  - exercise: cycle\n    to: {{{joints}}}\n    reps: 1\n"
    profile = (f"patient: p\nrom:\n  '*.mcp': [{lo}, {hi[0]}]\n  '*.pip': [{lo}, {hi[1]}]\n"
               f"  '*': [{lo}, {hi[2]}]\nmax_speed: 400\n")
    _plan, src, _events, _ = make(script, profile)
    for cmd in drive(src, dt=0.02):
        for i, c in enumerate(CHANNELS):
            joint = c.split(".")[1]
            top = {"mcp": hi[0], "pip": hi[1]}.get(joint, hi[2])
            assert lo - 1e-9 <= cmd[i] <= top + 1e-9, (c, cmd[i])


def test_pause_freezes_the_hand_and_the_session_clock():
    _plan, src, events, controls = make()
    frozen = []

    def on_tick(n, t):
        if n == 50:
            controls.request("pause")
        if n == 150:
            controls.request("pause")

    commands = drive(src, dt=0.01, on_tick=on_tick)
    frozen = commands[51:150]
    assert all(c == frozen[0] for c in frozen)
    pause, resume = kinds(events, "pause")[0], kinds(events, "resume")[0]
    assert pause["session_s"] == resume["session_s"]
    assert kinds(events, "rep")[0]["pauses"] == 1
    assert kinds(events, "session_end")[-1]["reason"] == "completed"


def test_skip_leaves_the_block_and_stop_ramps_to_rest():
    plan, src, events, controls = make()
    drive(src, dt=0.01, on_tick=lambda n, t: controls.request("skip") if n == 30 else None)
    reps = kinds(events, "rep")
    assert reps[0]["completed"] is False and reps[0]["reason"] == "skipped"
    assert [r["block_name"] for r in reps[1:]] == ["hook", "hook"]

    plan, src, events, controls = make()
    commands = drive(src, dt=0.01, on_tick=lambda n, t: controls.request("stop") if n == 80 else None)
    end = kinds(events, "session_end")[-1]
    assert end["reason"] == "stopped" and end["next_rep"] == 0
    assert commands[-1] == pytest.approx(list(plan.rest_posture))
    assert kinds(events, "rep")[0]["reason"] == "stopped"


def spasm(t, cmd):
    """index.pip's servo (id 5) loads up past 40° of pip flexion."""
    return {sid: (0.9 if sid == 5 and cmd[PIP] > 40 else 0.05) for sid in range(1, 16)}


def test_spasm_reverses_holds_and_resumes_at_reduced_rom():
    plan, src, events, _ = make(profile=PROFILE.replace("stop_after: 3", "stop_after: 100"))
    drive(src, dt=0.01, load=spasm)
    rev = kinds(events, "reversal")
    assert rev, "no reversal"
    first = rev[0]
    assert first["joint"] == "index.pip" and first["servo"] == 5 and first["load"] == 0.9
    assert 40 < first["angle_deg"] < 45 and first["threshold"] == 0.4 and first["in_a_row"] == 1
    reps = kinds(events, "rep")
    assert all(r["completed"] and r["reversals"] == 1 for r in reps)
    # The rep goes on at 80% of the ROM it had reached, below the spasm zone: one reversal per rep.
    assert reps[0]["rom_deg"]["index.pip"][1] == pytest.approx(first["angle_deg"], abs=1.5)
    assert len(rev) == len(reps) == len(plan.reps)
    assert [e["in_a_row"] for e in rev] == list(range(1, len(rev) + 1))
    assert kinds(events, "session_end")[-1]["reason"] == "completed"


def test_reversals_in_a_row_stop_the_session():
    plan, src, events, _ = make()
    commands = drive(src, dt=0.01, load=spasm)
    rev = kinds(events, "reversal")
    assert [e["in_a_row"] for e in rev] == [1, 2, 3]
    end = kinds(events, "session_end")[-1]
    assert end["reason"] == "reversals" and end["reps_completed"] == 2
    assert kinds(events, "rep")[-1]["reason"] == "reversals"
    assert commands[-1] == pytest.approx(list(plan.rest_posture))


def test_a_clean_rep_ends_a_run_of_reversals():
    _plan, src, events, _ = make()
    seen = {"reps": 0}

    def sometimes(t, cmd):
        seen["reps"] = len(kinds(events, "rep"))
        return spasm(t, cmd) if seen["reps"] in (0, 1, 3, 4) else {5: 0.05}

    drive(src, dt=0.01, load=sometimes)
    assert [e["in_a_row"] for e in kinds(events, "reversal")] == [1, 2, 1, 2]
    assert kinds(events, "session_end")[-1]["reason"] == "completed"


def test_one_load_glitch_is_not_a_spasm():
    _plan, src, events, _ = make()
    calls = {"n": 0}

    def glitch(t, cmd):
        calls["n"] += 1
        return {5: 0.9 if calls["n"] == 40 else 0.05}

    drive(src, dt=0.01, load=glitch)
    assert not kinds(events, "reversal")


def test_faults_are_logged_with_the_rep():
    _plan, src, events, _ = make()
    t = 0.0
    cmd = None
    for n in range(400):
        fb = None
        if cmd is not None:
            errors = {7: ("overheat",)} if 100 <= n < 120 else {7: ()}
            fb = SimpleNamespace(t=t, theta_deg=cmd, load={7: 0.1}, errors=errors)
        cmd = src.target(t, fb)
        t += 0.01
    faults = kinds(events, "fault")
    assert len(faults) == 1 and faults[0]["servo"] == 7 and faults[0]["errors"] == ["overheat"]


def test_timer_ends_the_session_between_reps():
    script = SCRIPT.replace("speed: 100", "speed: 100\ntimer: 6 s")
    plan, src, events, _ = make(script)
    drive(src, dt=0.01)
    end = kinds(events, "session_end")[-1]
    assert end["reason"] == "completed" and plan.planned_s <= 6.0 < plan.planned_s + plan.reps[-1].planned_s + 3
    assert len(kinds(events, "rep")) == len(plan.reps) < 6


def test_resume_starts_at_the_given_rep_with_the_time_already_used():
    _plan, src, events, _ = make(start_rep=3, elapsed_offset_s=10.0)
    drive(src, dt=0.01)
    reps = kinds(events, "rep")
    assert [r["rep_index"] for r in reps] == [3, 4, 5]
    assert reps[0]["t_start"] == pytest.approx(10.0)


def test_the_timer_ends_the_session_when_reversals_make_it_run_long():
    script = SCRIPT.replace("speed: 100", "speed: 100\ntimer: 8 s")
    plan, src, events, controls = make(script, PROFILE.replace("stop_after: 3", "stop_after: 100")
                                       .replace("hold: 0.2", "hold: 1.5"))
    drive(src, dt=0.01, load=spasm,
          on_tick=lambda n, t: controls.request("pause") if n in (10, 400) else None)  # 3.9 s paused
    end = kinds(events, "session_end")[-1]
    assert end["reason"] == "timer"
    assert end["reps_completed"] < len(plan.reps)
    assert 8.0 <= end["session_s"] < 8.0 + max(r.planned_s for r in plan.reps) + 4.0   # pauses excluded
