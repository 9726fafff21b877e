"""`handctl serve` and `Hand.connect`: client → serve → wire, in separate processes on loopback
(Zenoh peer mode, explicit endpoints, scouting off), the hand on firmware_sim through the SDK."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from live_helpers import HAND, IDS, MALFORMED, ROOT, RawClient, Served, free_port, needs_zenoh, sdk_torque

from controller import Hand
from controller.play.config import load_play_setup
from firmware_sim import Emulator

pytestmark = needs_zenoh


def goals_of(setup, theta):
    goals, _ = setup.mapping.clamp(setup.mapping.goal_ticks(theta))
    return dict(zip(setup.mapping.ids, goals, strict=True))


def test_client_to_serve_to_wire_and_sigterm_ramps_to_rest(tmp_path):
    setup = load_play_setup(HAND)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served:
            with Hand.connect(served.endpoint, name="h1", timeout_s=20) as hand:
                info = hand.info()
                assert info["channels"] == list(hand.channels) and info["rate_hz"] == 100.0
                assert {s["id"] for s in info["servos"]} == set(IDS)
                seq = hand.set_pose({"index.mcp": 45.0, "middle.pip": 60.0, "thumb.ip": 30.0})
                want = [0.0] * len(hand.channels)
                for ch, deg in {"index.mcp": 45.0, "middle.pip": 60.0, "thumb.ip": 30.0}.items():
                    want[hand.channels.index(ch)] = deg
                target, _ = setup.hand.constraints.apply_tick(want)
                goals = goals_of(setup, target)
                hand_states = []
                hand.on_state(hand_states.append)
                deadline = time.monotonic() + 30
                while not (hand_states and hand_states[-1].seq >= 1 and dict(hand_states[-1].goals) == goals):
                    assert time.monotonic() < deadline, hand_states[-1:]
                    time.sleep(0.02)
                # on the wire: the emulated servos hold exactly those goals
                assert {sid: emu.servo(sid)["goal_position"] for sid in IDS} == goals
                assert seq == 1 and hand.state().extra["counts"]["accepted"] >= 1
                with pytest.raises(ValueError, match="^unknown gesture 'no-such-gesture'$"):
                    hand.play("no-such-gesture")
                seq = hand.play("one")                                     # waits for its end
                assert hand.state().extra["motion"] == {"client": hand.client, "client_id": hand.client_id,
                                                        "seq": seq, "gesture": "one", "done": True}
            code = served.stop(signal.SIGTERM)
        assert code == 143, served.stderr
        stats = served.stats()
        assert stats["stop_reason"] == "terminated" and stats["exit_action"] == "torque_off"
        assert set(sdk_torque(emu.port).values()) == {0}
        rest = goals_of(setup, [0.0] * 15)
        assert {sid: emu.servo(sid)["goal_position"] for sid in IDS} == rest   # ramped to rest first


def test_serve_killed_with_sigkill_still_leaves_the_hand_at_rest_with_torque_off(tmp_path):
    # the loop's own process sees the pipe close and ends as on a hang-up: ramp to rest, torque off
    setup = load_play_setup(HAND)
    rest = goals_of(setup, [0.0] * 15)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served, \
                Hand.connect(served.endpoint, name="h1", timeout_s=20) as hand:
            hand.set_pose({"index.mcp": 60.0, "little.pip": 50.0})
            _wait(lambda: hand.state().commanded["index.mcp"] == 60.0 and emu.servo(4)["goal_position"] != rest[4])
            served.proc.kill()
            served.proc.wait()
            _wait(lambda: {emu.servo(sid)["torque_enable"] for sid in IDS} == {0})
            served._reader.join(timeout=30)       # the loop's process shares serve's stderr: read to its end
        assert {sid: emu.servo(sid)["goal_position"] for sid in IDS} == rest
    # the loop's process says how the run ended, in the lines play would print, and nothing else
    err = served.stderr
    assert "Traceback" not in err and "Error" not in err, err
    assert "the serving process is gone" in err and "hung_up:" in err and "torque_off" in err, err


def test_a_killed_loop_process_ends_serve_in_one_line_with_exit_3(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served:
            children = _children(served.proc.pid)
            assert children, "serve has no loop process"
            for pid in children:
                os.kill(pid, signal.SIGKILL)
            code = served.proc.wait(timeout=30)
    err = served.stderr
    assert code == 3, err
    assert "Traceback" not in err and "killed by signal 9" in err, err
    after = err.split("handctl: serving", 1)[1].splitlines()[1:]
    assert len(after) == 1, err           # after the serving line, only the one saying the loop process died


def _children(pid):
    out = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/children") as fh:
            out += [int(x) for x in fh.read().split()]
    return out


def test_a_busy_port_and_a_busy_endpoint_are_one_line_and_move_nothing(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served:
            base = [sys.executable, "-m", "controller", "serve", "--name", "h2", "--port", emu.port]
            for listen, words in ((f"tcp/127.0.0.1:{free_port()}", "port busy: "),   # the pty is taken
                                  (served.endpoint, "Address already in use")):
                run = subprocess.run([*base, "--listen", listen], capture_output=True, text=True, cwd=ROOT,
                                     timeout=120)
                assert run.returncode == 1, run.stderr
                assert words in run.stderr and run.stderr.count("\n") == 1, run.stderr
                assert "Traceback" not in run.stderr
            assert served.proc.poll() is None       # the first serve goes on


def test_a_remote_states_seq_is_the_one_its_client_gave(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served, RawClient(served.endpoint) as raw:
            raw.command({"joints": {"index.mcp": 12.0}, "seq": 41})
            state = raw.states.wait_for(lambda s: s["commanded"]["index.mcp"] == 12.0)
            assert state["seq"] == 41
            raw.command({"joints": {"index.mcp": 14.0}, "seq": 42})
            assert raw.states.wait_for(lambda s: s["commanded"]["index.mcp"] == 14.0)["seq"] == 42


def test_a_flood_of_valid_commands_reaches_the_loop_coalesced(tmp_path):
    # 10,000 valid commands as fast as Zenoh takes them: each is checked and counted, only the newest
    # posture matters, so the loop's process gets at most one per forwarding gap (a quarter of a
    # 100 Hz period) and ends at the last one, with the channels of all of them
    n = 10_000
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served, RawClient(served.endpoint) as raw:
            started = time.monotonic()
            for k in range(1, n + 1):
                raw.command({"joints": {"index.mcp": 10.0 + k % 7, "middle.pip": 20.0}, "seq": k})
            raw.command({"joints": {"index.mcp": 30.0}, "seq": n + 1})
            last = raw.states.wait_for(lambda s: s["seq"] == n + 1 and s["commanded"]["index.mcp"] == 30.0,
                                       timeout=60)
            assert last["commanded"]["middle.pip"] == 20.0          # merged from the commands before
            assert last["extra"]["counts"]["accepted"] == n + 1
        stats = served.stats()
        elapsed = time.monotonic() - started
    assert stats["serve"]["accepted"] == n + 1
    assert stats["serve"]["forwarded"] <= elapsed / 0.0025 + 10, (stats["serve"], elapsed)


CLIENT = """
import sys, time
from controller import Hand
hand = Hand.connect(sys.argv[1], name="h1", timeout_s=20)
print("connected", flush=True)
while True:
    hand.set_pose({"index.mcp": 50.0, "ring.pip": 60.0})
    time.sleep(0.02)
"""


def test_watchdog_brings_the_hand_to_rest_when_the_client_is_killed(tmp_path):
    watchdog = 0.5
    setup = load_play_setup(HAND)
    rest = goals_of(setup, [0.0] * 15)
    want = [0.0] * 15
    want[3], want[10] = 50.0, 60.0          # index.mcp, ring.pip
    flexed = goals_of(setup, setup.hand.constraints.apply_tick(want)[0])
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", str(watchdog), emulator=emu) as served, \
                RawClient(served.endpoint) as watcher:
            client = subprocess.Popen([sys.executable, "-c", CLIENT, served.endpoint], stdout=subprocess.PIPE,
                                      text=True, cwd=ROOT)
            try:
                assert client.stdout.readline().strip() == "connected"
                watcher.states.wait_for(lambda s: {int(k): v for k, v in s["goals"].items()} == flexed)
            finally:
                client.kill()
                client.wait()
            tripped = watcher.states.wait_for(lambda s: s["extra"]["counts"]["watchdog"] == 1)
            before = [s for s in watcher.states.items if s["extra"]["counts"]["watchdog"] == 0]
            last_command = before[-1]["cmd_t"]     # when the killed client's last command took effect
            at_rest = watcher.states.wait_for(lambda s: {int(k): v for k, v in s["goals"].items()} == rest)
            assert {emu.servo(sid)["torque_enable"] for sid in IDS} == {1}   # resting, torque on, ready again
        assert "watchdog: no command from client" in served.stderr
    # loop time from the client's last command taking effect to the hand at rest: the watchdog,
    # the ramp to rest (the stop ramp, speed limits allowing) and one state period of latency
    ramp = setup.safety.stop_ramp_s
    assert at_rest["t"] - last_command <= watchdog + ramp + 0.3 + 1 / 50
    assert tripped["extra"]["writer"] is None


def test_a_second_client_is_refused_until_the_first_releases(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served:
            first = Hand.connect(served.endpoint, name="h1", timeout_s=20)
            second = Hand.connect(served.endpoint, name="h1", timeout_s=20)
            try:
                first.set_pose({"index.mcp": 20.0})
                _wait(lambda: first.state().extra["writer"] == first.client
                      and first.state().commanded["index.mcp"] == 20.0)
                second.set_pose({"index.mcp": 70.0})
                # the refusal reaches each client in its own copy of the state: the second client
                # raises once *its* latest state shows it (first's may show it a moment earlier)
                _wait(lambda: (first.state().extra["refused"] or {}).get("client") == second.client)
                _wait(lambda: ((second._latest.extra or {}).get("refused") or {}).get("client") == second.client)
                with pytest.raises(PermissionError, match="driven by client"):
                    second.set_pose({"index.mcp": 70.0})
                assert first.state().commanded["index.mcp"] == 20.0
                assert first.state().extra["counts"]["refused"] >= 1
                first.close()
                _wait(lambda: second._latest.extra["writer"] is None)
                seq = second.set_pose({"index.mcp": 70.0})
                _wait(lambda: second.state().seq >= 2 and second.state().commanded["index.mcp"] == 70.0)
                assert seq >= 1
            finally:
                first.close()
                second.close()
        assert "commands from" in served.stderr and served.stderr.count("are refused") == 1


def test_takeover_gives_the_hand_to_the_newest_client(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with (Served(tmp_path, "--watchdog", "0", "--takeover", emulator=emu) as served,
              Hand.connect(served.endpoint, name="h1", timeout_s=20) as first,
              Hand.connect(served.endpoint, name="h1", timeout_s=20) as second):
            first.set_pose({"index.mcp": 20.0})
            _wait(lambda: first.state().extra["writer"] == first.client)
            second.set_pose({"index.mcp": 70.0})
            _wait(lambda: first.state().extra["writer"] == second.client
                  and first.state().commanded["index.mcp"] == 70.0)
        assert "took over" in served.stderr


def test_malformed_and_stale_commands_are_dropped_counted_and_said_once(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served, RawClient(served.endpoint) as raw:
            for _ in range(2):
                for _, payload in MALFORMED:
                    raw.pose.put(payload)
            raw.command({"gesture": "no-such-gesture"}, "play")
            raw.pose.put(json.dumps({"joints": {"index.mcp": 33.0}}).encode())      # no token: whose is it?
            raw.command({"joints": {"index.mcp": 33.0}, "t": time.time() - 5.0})
            state = raw.states.wait_for(lambda s: s["extra"]["counts"]["malformed_total"] == 2 * len(MALFORMED) + 2
                                        and s["extra"]["counts"]["stale"] == 1)
            assert state["seq"] == 0 and state["commanded"]["index.mcp"] == 0.0   # nothing was applied
            assert state["extra"]["writer"] is None    # not even the writer: an unknown gesture is malformed
            counts = state["extra"]["counts"]["malformed"]
            assert counts == {"too_large": 2, "not_json": 2, "not_object": 2, "unknown_field": 2,
                              "unknown_channel": 2, "bad_value": 6, "bad_gesture": 1, "no_token": 1}
            flooded = _flood(raw, state)
            raw.command({"joints": {"index.mcp": 33.0}, "t": time.time(), "seq": 1})
            after = raw.states.wait_for(lambda s: s["commanded"]["index.mcp"] == 33.0)   # and a good one still works
        stats = served.stats()
    assert after["seq"] == 1 and after["extra"]["counts"]["accepted"] == 1 and stats["serve"]["accepted"] == 1
    assert stats["serve"]["malformed_total"] == flooded["extra"]["counts"]["malformed_total"]
    err = served.stderr
    for kind in counts:
        assert err.count(f"({kind}:") == 1, err        # said once per kind, the flood included
    assert err.count("ms old") == 1


def _flood(raw, before):
    """The timing-free half of the flood check (the missed-deadline comparison is the slow test below
    and ``benchmarks/bench_live.py``): 10,000 malformed messages, as fast as Zenoh takes them, are
    every one refused and counted by kind, and none reaches the loop's process -- all through the
    flood the loop writes the posture it had and applies no command. Returns the last state."""
    bad = MALFORMED[:-1]            # the 10 MB one is measured unread; 10,000 of it would only be slow
    want = dict(before["extra"]["counts"]["malformed"])
    for i in range(10_000):
        kind, payload = bad[i % len(bad)]
        want[kind] += 1
        raw.pose.put(payload)
    total = before["extra"]["counts"]["malformed_total"] + 10_000
    flooded = raw.states.wait_for(lambda s: s["extra"]["counts"]["malformed_total"] == total, timeout=60)
    assert flooded["extra"]["counts"]["malformed"] == want
    assert flooded["extra"]["counts"]["accepted"] == 0 and flooded["seq"] == 0      # nothing reached the loop
    during = [s for s in raw.states.items if before["t"] <= s["t"] <= flooded["t"]]
    assert len(during) >= 2
    for s in during:
        assert s["seq"] == 0 and s["goals"] == before["goals"] and s["fault"] is None
    return flooded


def _wait(pred, timeout=30.0):
    deadline = time.monotonic() + timeout
    while True:
        try:
            if pred():
                return
        except (KeyError, AttributeError, TypeError, RuntimeError):
            pass
        assert time.monotonic() < deadline, "condition not met"
        time.sleep(0.02)


def test_a_loop_slower_than_the_state_rate_is_raised_to_it_and_said(tmp_path):
    """Issue 26 item 7: a state is a read, so a 100 Hz loop cannot publish 200 states a second:
    serve runs its loop at the state rate then, says so in one line at start and in ``info``."""
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", "--rate", "100", "--state-hz", "200", emulator=emu) as served:
            with Hand.connect(served.endpoint, name="h1", timeout_s=20) as hand:
                info = hand.info()
            notes = [line for line in served.lines if "loop at 200 Hz, not 100" in line]
            assert len(notes) == 1 and notes[0].startswith("handctl: note: "), served.stderr
            assert "200 Hz" in next(x for x in served.lines if "handctl: serving" in x)
        assert info["rate_hz"] == 200.0 and "--state-hz 200" in info["rate_rule"]


def test_reads_rate_keeps_a_loop_that_reads_often_enough():
    from controller.live.local import reads_rate

    assert reads_rate(100.0, 1, 50.0) == (100.0, "")
    assert reads_rate(100.0, 1, None) == (100.0, "")
    rate, rule = reads_rate(300.0, 4, 100.0)          # reads at 75 Hz: the loop goes to 400 Hz
    assert rate == 400.0 and "every 4 ticks" in rule
