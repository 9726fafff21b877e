"""The realtime loop on a fake bus with a virtual clock: schedule, phases, limits, faults, outputs."""
from __future__ import annotations

import csv
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from play_fakes import FakeBus, FakeHand, ListSource, shipped_mapping

from controller.errors import BusFault
from controller.names import CHANNEL_INDEX
from controller.play.loop import Feedback, LimitGuard, LimitViolation, LoopConfig, RealtimeLoop, Scheduler, VirtualClock
from controller.play.recorder import Recorder, goals_outside_limits, record_header
from controller.play.safety import SafetyConfig, SafetyPolicy

MCP = CHANNEL_INDEX["index.mcp"]


def make_loop(bus=None, rate=100.0, safety=None, recorder=None, clock=None, hand=None, **cfg):
    m = bus.mapping if bus is not None else shipped_mapping()
    bus = bus or FakeBus(m)
    hand = hand or FakeHand()
    policy = SafetyPolicy.for_mapping(safety or SafetyConfig(), m, hand.theta_max_deg)
    loop = RealtimeLoop(hand, bus, m, LoopConfig(rate_hz=rate, handle_signals=False, **cfg), safety=policy,
                        recorder=recorder, clock=clock or VirtualClock())
    return loop, bus, m


def flex(t):
    theta = [0.0] * 15
    theta[MCP] = min(60.0, 60.0 * t)
    return theta


# -- the schedule ----------------------------------------------------------------------------------
def test_deadlines_are_absolute_and_do_not_drift():
    clock = VirtualClock(start=5.0, work_s=0.0001)  # every clock read costs 100 µs of "work"
    sched = Scheduler(0.01, clock)
    sched.start()
    for k in range(1, 1001):
        slot, due = sched.next()
        assert slot == k and due == pytest.approx(sched.t0 + k * 0.01, abs=1e-12)
    assert sched.skipped == 0


def test_overrun_skips_missed_slots_instead_of_bursting():
    clock = VirtualClock()
    sched = Scheduler(0.01, clock)
    sched.start()
    clock.t += 0.035           # tick 0's work overran by three and a half periods
    slot, due = sched.next()
    assert slot == 3 and sched.skipped == 2    # slots 1 and 2 are dropped; 3 runs late, at once
    slot, due = sched.next()
    assert slot == 4 and clock.t == pytest.approx(due)


def test_loop_counts_overruns_as_missed_deadlines():
    clock = VirtualClock(work_s=0.0)
    bus = FakeBus(shipped_mapping())
    slow = {"n": 0}

    def on_read(b):
        slow["n"] += 1
        if slow["n"] in (50, 51):
            clock.t += 0.025    # the bus hangs for 2.5 periods, twice

    bus.on_read = on_read
    loop, _, _ = make_loop(bus, clock=clock)
    result = loop.run(ListSource(flex, 1.0))
    assert result.stats["skipped_ticks"] >= 2
    assert result.stats["missed_deadlines"] >= result.stats["skipped_ticks"] + 1
    assert result.stats["deadlines_met_fraction"] < 1.0


def test_keep_next_runs_the_slot_a_read_spilled_into_and_skips_only_beyond_it():
    clock = VirtualClock()
    sched = Scheduler(0.01, clock)
    sched.start()
    clock.t += 0.025                       # tick 0's read replies came 2.5 periods after its start
    slot, due = sched.next(keep_next=True)
    assert slot == 1 and sched.skipped == 0 and due == pytest.approx(0.01)   # runs late, not dropped
    clock.t += 0.021                       # and now this (late) tick overran too
    slot, _ = sched.next(keep_next=False)
    assert slot == 4 and sched.skipped == 2


def test_a_slow_read_on_an_on_time_tick_costs_no_slot():
    """Read every 4th tick: a read whose replies spill over two periods still sends every slot's
    command (the next tick runs late, counted as missed), instead of dropping one."""
    clock = VirtualClock(work_s=0.0)
    bus = FakeBus(shipped_mapping())
    reads = {"n": 0}

    def on_read(b):
        reads["n"] += 1
        if reads["n"] % 5 == 0:
            clock.t += 0.025    # 2.5 periods on the wire, on every fifth read

    bus.on_read = on_read
    loop, _, _ = make_loop(bus, clock=clock, feedback_every=4)
    result = loop.run(ListSource(flex, 1.0))
    stats = result.stats
    assert reads["n"] > 25
    assert stats["skipped_ticks"] == 0
    assert stats["missed_deadlines"] >= 2 * (reads["n"] // 5)     # the two slots after each slow read
    assert loop.times.lateness.max < 2 * 0.01 * 1e6   # µs


def test_a_loop_that_is_behind_still_skips_rather_than_bursts():
    """Every read takes 1.3 periods: keeping the slot after an on-time read must not let lateness
    pile up. A late tick's read keeps nothing, so slots are skipped and, as without the rule, no
    tick starts a whole period late (keeping the slot after late ticks too would reach 1.2)."""
    clock = VirtualClock(work_s=0.0)
    bus = FakeBus(shipped_mapping())
    bus.on_read = lambda b: setattr(clock, "t", clock.t + 0.013)
    loop, _, _ = make_loop(bus, clock=clock)
    result = loop.run(ListSource(flex, 1.0))
    assert result.stats["skipped_ticks"] > 10
    assert loop.times.lateness.max < 0.01 * 1e6   # µs


# -- phases -------------------------------------------------------------------------------------------
def test_startup_holds_the_present_position_then_ramps_without_a_jump():
    m = shipped_mapping()
    start = list(m.zero_ticks)
    start[m.index_of(4)] += 400                 # the index mcp starts flexed (~34°)
    bus = FakeBus(m, start)
    loop, _, _ = make_loop(bus, safety=SafetyConfig(startup_speed_dps=60.0))
    source = ListSource(lambda t: [0.0] * 15, 0.5)
    result = loop.run(source)
    assert result.stop_reason == "finished" and result.exit_code == 0
    first = bus.writes[0]
    assert first == dict(zip(m.ids, start, strict=False))     # hold where it is before torque goes on
    assert bus.torque_calls[0] == (m.ids, True)
    i = m.index_of(4)
    trace = [w[4] for w in bus.writes if w]
    steps = [abs(b - a) for a, b in zip(trace, trace[1:], strict=False)]
    per_tick = 60.0 * 0.01 * 12.49 * (math.pi / 180) / 12.0 * 4096 / (2 * math.pi)  # 60 °/s in ticks/tick
    assert max(steps) <= per_tick + 1.5
    assert trace[-1] == m.zero_ticks[i]
    assert source.calls[0][0] == 0.0 and isinstance(source.calls[0][1], Feedback)
    assert bus.last_torque is False


def test_motion_time_starts_after_the_ramp_and_source_sees_feedback_once():
    loop, _bus, _m = make_loop(feedback_every=2)
    source = ListSource(flex, 0.3)
    loop.run(source)
    times = [t for t, _ in source.calls[1:]]
    assert times[0] == pytest.approx(0.0)
    assert all(b - a == pytest.approx(0.01) for a, b in zip(times, times[1:], strict=False))
    given_fb = [fb for _, fb in source.calls[1:]]
    assert any(fb is not None for fb in given_fb) and any(fb is None for fb in given_fb)
    fresh = [fb.t for fb in given_fb if fb is not None]
    assert len(fresh) == len(set(fresh))   # each sample is handed over once


def test_finish_ramps_to_rest_then_torque_off():
    loop, bus, m = make_loop(safety=SafetyConfig(stop_ramp_s=0.5))
    result = loop.run(ListSource(flex, 1.5))
    assert result.final_command_deg == [0.0] * 15
    assert bus.writes[-1] == dict(zip(m.ids, m.zero_ticks, strict=False))
    assert result.exit_action == "torque_off" and bus.last_torque is False


def test_on_finish_stay_and_hold_at_exit_keep_the_pose():
    loop, bus, _m = make_loop(safety=SafetyConfig(on_finish="stay", at_exit="hold"))
    result = loop.run(ListSource(flex, 1.5))
    assert result.final_command_deg[MCP] == pytest.approx(60.0)
    assert result.exit_action == "hold" and bus.last_torque is True


def test_request_stop_ramps_to_rest_within_the_bound():
    clock = VirtualClock()
    loop, bus, _m = make_loop(clock=clock, safety=SafetyConfig(stop_ramp_s=0.4))
    source = ListSource(flex, 100.0)

    def on_read(b):
        if b.reads == 150:
            loop.request_stop("interrupted")
            on_read.at = clock.t

    bus.on_read = on_read
    result = loop.run(source)
    assert result.stop_reason == "interrupted" and result.exit_code == 130
    assert result.final_command_deg == [0.0] * 15 and bus.last_torque is False
    assert clock.t - on_read.at <= 0.4 + 0.05
    assert source.calls[-1][0] < 1.6   # the source was not asked again once stopping began


def test_second_stop_request_skips_the_ramp():
    loop, bus, _m = make_loop(safety=SafetyConfig(stop_ramp_s=5.0))

    def on_read(b):
        if b.reads in (100, 110):
            loop.request_stop("interrupted")

    bus.on_read = on_read
    result = loop.run(ListSource(flex, 100.0))
    assert result.stop_reason == "interrupted" and bus.last_torque is False
    assert result.final_command_deg[MCP] > 10.0   # torque went off mid-ramp


# -- limits: never a goal outside calibration ----------------------------------------------------
@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-500, 500, allow_nan=False), min_size=15, max_size=15), st.floats(0.01, 0.3))
def test_no_goal_outside_limits_whatever_the_source_asks(wild, switch):
    loop, bus, m = make_loop(hand=FakeHand(max_speed_dps=5000.0), safety=SafetyConfig(stop_ramp_s=0.1))
    loop.run(ListSource(lambda t: wild if t > switch else [0.0] * 15, 0.5))
    for w in bus.writes:   # FakeBus also raises on any out-of-limit goal
        for sid, goal in w.items():
            assert m.within_limits(sid, goal)
    if any(abs(x) > 200 for x in wild):
        assert loop.stats()["clamped_goals"] > 0


def test_limit_guard_refuses_an_out_of_limit_goal():
    m = shipped_mapping()
    bus = FakeBus(m)
    guard = LimitGuard(bus, m)
    with pytest.raises(LimitViolation, match="servo 4"):
        guard.write_goals({4: m.max_ticks[m.index_of(4)] + 1})
    assert bus.writes == []


def test_a_source_returning_garbage_stops_safely_and_raises():
    loop, bus, _m = make_loop()
    with pytest.raises(ValueError, match="expected 15 finite angles"):
        loop.run(ListSource(lambda t: [math.nan] * 15 if t > 0.2 else [0.0] * 15, 1.0))
    assert bus.last_torque is False


# -- sampling ahead ----------------------------------------------------------------------------------
class _WaitWatchingSource(ListSource):
    """Notes, per call, whether the loop called it from inside a read's wait for replies."""

    def __init__(self, bus, fn, duration):
        super().__init__(fn, duration)
        self.bus = bus
        self.inside_wait: list[bool] = []

    def target(self, t, feedback):
        self.inside_wait.append(self.bus.waiting)
        return super().target(t, feedback)


def test_the_next_sample_is_taken_while_the_replies_are_on_the_wire():
    bus = FakeBus(shipped_mapping())
    loop, _, _ = make_loop(bus, clock=VirtualClock(work_s=0.004))   # no slack before deadlines
    source = _WaitWatchingSource(bus, flex, 0.5)
    result = loop.run(source)
    assert result.stop_reason == "finished"
    run_calls = source.inside_wait[1:]            # the first call is the startup's
    assert sum(run_calls) >= 0.8 * len(run_calls)
    times = [t for t, _ in source.calls[1:]]
    assert times == sorted(times) and len(times) == len(set(times))


def test_a_source_that_reacts_to_feedback_gets_every_read_as_soon_as_it_is_in():
    bus = FakeBus(shipped_mapping())
    loop, _, _ = make_loop(bus, clock=VirtualClock(work_s=0.004))   # no slack: only the wait is free

    class Reacting(_WaitWatchingSource):
        reacts_to_feedback = True

    source = Reacting(bus, flex, 0.5)
    loop.run(source)
    assert not any(source.inside_wait[1:])
    calls = source.calls[1:]
    # every call after the first gets the read of the tick just before it
    for (t_prev, _), (t, fb) in zip(calls, calls[1:], strict=False):
        if t <= 0.5:
            assert fb is not None and fb.t == pytest.approx(t_prev), (t, fb and fb.t)


def test_with_slack_the_sample_is_taken_before_the_deadline():
    clock = VirtualClock()
    bus = FakeBus(shipped_mapping())
    loop, _, _ = make_loop(bus, clock=clock, feedback_every=1000)  # (nearly) writes only
    called_at: list[tuple[float, float]] = []

    class Source(ListSource):
        def target(self, t, feedback):
            called_at.append((clock.t, t))
            return super().target(t, feedback)

    loop.run(Source(flex, 0.3))
    run_calls = called_at[1:]
    early = [now < loop.t_motion0 + t - 1e-12 for now, t in run_calls]
    assert sum(early) >= len(early) - 2   # all but the first run tick, sampled in the slack before it
    times = [t for _, t in run_calls]
    assert all(b - a == pytest.approx(0.01) for a, b in zip(times, times[1:], strict=False))


def test_every_sample_is_sent_and_recorded_at_its_own_time_across_skipped_slots(tmp_path):
    m = shipped_mapping()
    clock = VirtualClock(work_s=0.0)
    bus = FakeBus(m)
    reads = {"n": 0}

    def on_read(b):
        reads["n"] += 1
        if reads["n"] in (30, 31, 60):
            clock.t += 0.025    # the bus hangs for 2.5 periods: slots are skipped

    bus.on_read = on_read
    hand = FakeHand()
    path = tmp_path / "rec.csv"
    rec = Recorder(path, m.ids, hand.kinematics.u_from_theta_tick)
    loop, _, _ = make_loop(bus, clock=clock, recorder=rec, hand=hand)
    source = ListSource(flex, 0.8)
    result = loop.run(source)
    assert result.stats["skipped_ticks"] >= 3
    sampled = [t for t, _ in source.calls[1:] if t <= 0.8]
    rows = list(csv.reader(path.open()))[1:]
    recorded = [float(r[0]) for r in rows]
    in_run = [t for t in recorded if 0.0 <= t <= 0.8 + 1e-9]
    ramp_rows = len(recorded) - len(in_run)
    assert in_run[:len(sampled)] == pytest.approx(sampled)   # each result was sent, at its own time
    assert ramp_rows >= 0
    deg = next(iter(csv.reader(path.open()))).index("index.mcp.deg")
    for r in rows:
        t = float(r[0])
        if 0.0 <= t <= 0.8:
            assert float(r[deg]) == pytest.approx(min(60.0, 60.0 * t))


def test_a_source_failing_while_sampled_ahead_stops_safely_and_raises():
    bus = FakeBus(shipped_mapping())
    loop, _, _ = make_loop(bus, clock=VirtualClock(work_s=0.004))

    def boom(t):
        if t > 0.2:
            raise RuntimeError("the source broke")
        return flex(t)

    with pytest.raises(RuntimeError, match="the source broke"):
        loop.run(ListSource(boom, 1.0))
    assert bus.last_torque is False and bus.waiting is False


def _jumps(t):
    theta = [0.0] * 15
    theta[MCP] = 80.0 if int(t / 0.3) % 2 else 5.0      # steps far faster than the slew limit
    return theta


def _scenario_run(prepare_ahead, feedback_every, work_s, overload, failures, alarms, stop_at, fn=flex):
    m = shipped_mapping()
    bus = FakeBus(m)
    box = {}

    def on_read(b):
        n = b.reads
        b.load[4] = 0.9 if overload[0] <= n < overload[0] + overload[1] else 0.1
        if n in alarms:
            b.errors[6] = ("overload",)
        if n == stop_at:
            box["loop"].request_stop("stopped")

    bus.on_read = on_read
    bus.fail_reads = set(failures)
    loop, _, _ = make_loop(bus, clock=VirtualClock(work_s=work_s), feedback_every=feedback_every,
                           prepare_ahead=prepare_ahead,
                           safety=SafetyConfig(load_threshold=0.5, backoff_release_dps=100.0,
                                               reboot_on_alarm=True, max_reboots=1))
    box["loop"] = loop
    try:
        result = loop.run(ListSource(fn, 1.5))
        outcome = (result.stop_reason, result.stats["ticks"], result.stats["backoff_events"],
                   result.stats.get("clamped_goals", None))
    except BusFault as err:
        outcome = ("fault", str(err))
    return bus.writes, bus.torque_calls, bus.reboots, outcome, loop.prepared_used


@settings(max_examples=40, deadline=None)
@given(feedback_every=st.sampled_from([1, 2, 3]), work_s=st.sampled_from([0.0, 0.001, 0.004]),
       overload=st.tuples(st.integers(5, 120), st.integers(0, 40)),
       failures=st.sets(st.integers(2, 150), max_size=4), alarms=st.sets(st.integers(2, 150), max_size=2),
       stop_at=st.sampled_from([None, 30, 90]), fn=st.sampled_from([flex, _jumps]))
def test_preparing_the_next_command_ahead_changes_nothing_that_is_sent(feedback_every, work_s, overload, failures,
                                                                       alarms, stop_at, fn):
    """The command prepared in a read's wait is used only when it is exactly what the tick would compute:
    with back-off episodes, retried and failed reads, alarm reboots and stop requests, the goals written
    (every one, in order), the torque calls and the outcome are the same with and without it."""
    plain = _scenario_run(False, feedback_every, work_s, overload, failures, alarms, stop_at, fn)
    ahead = _scenario_run(True, feedback_every, work_s, overload, failures, alarms, stop_at, fn)
    assert ahead[:4] == plain[:4]
    assert plain[4] == 0


def test_the_command_is_prepared_ahead_when_there_is_no_slack():
    _, _, _, outcome, used = _scenario_run(True, 1, 0.001, (0, 0), set(), set(), None)
    assert outcome[0] == "finished" and used >= 0.9 * 150     # 1.5 s of motion at 100 Hz
    _, _, _, _, during_backoff = _scenario_run(True, 1, 0.001, (20, 200), set(), set(), None)
    assert during_backoff < 30                                  # the usual path while backing off


# -- bus faults ------------------------------------------------------------------------------------------
def test_transient_read_failures_are_retried_and_survived():
    bus = FakeBus(shipped_mapping())
    bus.fail_reads = {20, 40, 41}
    loop, _, _ = make_loop(bus, clock=VirtualClock(work_s=0.00001))
    result = loop.run(ListSource(flex, 0.8))
    assert result.stop_reason == "finished"
    # one retry per tick: read 20's retry gets every reply back; read 40's retry (41) fails too, so
    # that tick has no feedback (one tick: far from a stop)
    s = result.stats
    assert s["bus_errors"] == 3 and s["bus_retries"] == 2 and s["retried_reads"] == 2
    assert s["failed_ticks"] == 1 and s["partial_reads"] == 0
    assert s["lost_replies"] == 2 * 15 and s["recovered_replies"] == 15
    assert any(n.startswith("lossy line: 30 servo replies lost") for n in result.notes)


def test_n_consecutive_failures_stop_with_bus_fault_after_a_blind_ramp():
    bus = FakeBus(shipped_mapping())
    bus.fail_reads_from = 60
    loop, _, _m = make_loop(bus, safety=SafetyConfig(max_consecutive_failures=4), retry_margin_s=0.011)
    with pytest.raises(BusFault) as info:
        loop.run(ListSource(flex, 5.0))
    err = info.value
    assert err.servo_id == 5 and "4 consecutive" in str(err)
    result = err.result
    assert result.stop_reason == "fault" and result.exit_code == 3
    assert result.final_command_deg == [0.0] * 15     # ramped to rest on writes alone
    assert bus.last_torque is False
    assert result.stats["fault_servo"] == 5


def test_dead_bus_torque_off_attempts_are_bounded():
    clock = VirtualClock(work_s=0.0001)
    bus = FakeBus(shipped_mapping())
    bus.fail_reads_from = 30

    def die(b):
        if b.reads >= 33:
            b.fail_writes_from = len(b.writes) + 1
            b.fail_torque = True

    bus.on_read = die
    loop, _, _ = make_loop(bus, clock=clock, safety=SafetyConfig(max_consecutive_failures=2,
                                                                  torque_off_timeout_s=0.3))
    with pytest.raises(BusFault) as info:
        loop.run(ListSource(flex, 5.0))
    result = info.value.result
    assert result.exit_action.startswith("torque_off failed")
    assert any("could not switch torque off" in n for n in result.notes)


def test_startup_without_feedback_is_a_bus_fault_and_never_enables_torque():
    bus = FakeBus(shipped_mapping())
    bus.fail_reads_from = 1
    loop, _, _ = make_loop(bus, clock=VirtualClock(work_s=0.01))
    with pytest.raises(BusFault, match="no feedback at startup"):
        loop.run(ListSource(flex, 1.0))
    assert bus.torque_calls == []


def test_alarm_with_hold_policy_freezes_and_keeps_torque():
    bus = FakeBus(shipped_mapping())

    def alarm(b):
        if b.reads == 80:
            b.errors[6] = ("overheat",)

    bus.on_read = alarm
    loop, _, _ = make_loop(bus, safety=SafetyConfig(alarm_policy="hold"))
    with pytest.raises(BusFault, match="servo 6: servo alarm: overheat"):
        loop.run(ListSource(flex, 5.0))
    assert bus.last_torque is True
    assert loop.stats()["exit_action"] == "hold"


def test_alarm_with_reboot_resumes_at_most_max_reboots_times():
    bus = FakeBus(shipped_mapping())

    def alarm(b):
        if b.reads in (40, 60, 80):
            b.errors[6] = ("overload",)

    bus.on_read = alarm
    loop, _, _ = make_loop(bus, safety=SafetyConfig(reboot_on_alarm=True, max_reboots=2))
    with pytest.raises(BusFault, match="servo 6: servo alarm: overload") as info:
        loop.run(ListSource(flex, 5.0))
    assert bus.reboots == [6, 6]
    assert info.value.result.stats["reboots"] == 2


def test_overload_backs_off_the_loaded_joints():
    m = shipped_mapping()
    bus = FakeBus(m)

    def load(b):
        b.load[4] = 0.9 if 60 <= b.reads < 90 else 0.1

    bus.on_read = load
    loop, _, _ = make_loop(bus, safety=SafetyConfig(load_threshold=0.5, backoff_release_dps=100.0))
    trace = []
    source = ListSource(lambda t: (trace.append(loop.command[MCP]), flex(t))[1], 5.0)
    result = loop.run(source)
    assert result.stop_reason == "finished" and result.stats["backoff_events"] == 1
    peak_before = max(trace[:55])
    assert min(trace[60:95]) < peak_before - 20.0     # released toward the open hand
    assert trace[-1] == pytest.approx(60.0)            # and came back once the load was normal


# -- outputs ---------------------------------------------------------------------------------------------
def test_stats_have_the_contract_keys():
    loop, _, _ = make_loop()
    stats = loop.run(ListSource(flex, 0.5)).stats
    for key in ("target_hz", "achieved_hz", "ticks", "missed_deadlines", "period_us", "bus_errors"):
        assert key in stats
    assert set(stats["period_us"]) >= {"p50", "p99", "max"}
    assert stats["achieved_hz"] == pytest.approx(100.0, rel=1e-6)
    assert stats["missed_deadlines"] == 0


def test_recorder_writes_render_columns_goals_and_presents(tmp_path):
    m = shipped_mapping()
    path = tmp_path / "rec.csv"
    hand = FakeHand()
    rec = Recorder(path, m.ids, hand.kinematics.u_from_theta_tick)
    loop, _bus, _ = make_loop(FakeBus(m), recorder=rec, hand=hand, feedback_every=3)
    result = loop.run(ListSource(flex, 0.5))
    rows = list(csv.reader(path.open()))
    assert rows[0] == record_header(m.ids)
    assert rows[0][:3] == ["t", "thumb.cmc.u", "thumb.cmc.deg"] and rows[0][-2:] == ["servo15.goal", "servo15.present"]
    assert len(rows) - 1 == result.stats["ticks"]
    col = rows[0].index("servo4.present")
    presents = [r[col] for r in rows[1:]]
    assert any(p == "" for p in presents) and any(p != "" for p in presents)
    t_col = [float(r[0]) for r in rows[1:]]
    assert t_col == sorted(t_col)
    deg = rows[0].index("index.mcp.deg")
    at_half = next(r for r in rows[1:] if abs(float(r[0]) - 0.5) < 1e-9)
    assert float(at_half[deg]) == pytest.approx(30.0)
    limits = m.limits()
    assert goals_outside_limits(path, limits) == 0
    sid = m.ids[3]
    col = rows[0].index(f"servo{sid}.goal")
    lowest = min(int(r[col]) for r in rows[1:])
    low_goals = sum(1 for r in rows[1:] if int(r[col]) == lowest)
    assert goals_outside_limits(path, {**limits, sid: (lowest + 1, limits[sid][1])}) == low_goals > 0


class _Tty:
    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s

    def flush(self):
        pass

    def isatty(self):
        return True


def test_status_line_only_on_a_tty_and_rewritten_in_place():
    import io

    from controller.play.status import StatusLine

    assert StatusLine.for_stream(io.StringIO()) is None
    tty = _Tty()
    status = StatusLine.for_stream(tty)
    loop, _bus, _m = make_loop()
    loop.status = status
    loop.run(ListSource(flex, 1.0))
    shown = tty.text.split("\r")[1:]
    assert len(shown) >= 4                           # a few updates per second, not one per tick
    assert all("Hz" in s and "bus errors 0" in s and "jitter p99" in s for s in shown)
    assert tty.text.endswith("\n")
