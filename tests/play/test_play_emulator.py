"""`handctl play` end to end on firmware_sim, through the real vendor SDKs over a pty.

The simulated hand's joint angles (the emulator's trace) are compared with the offline render
(paper eq. (9)), on both protocols; then faults, limits and the startup ramp.
"""
from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from play_fakes import GESTURES, HAND, HAND_FEETECH, PLANTS, eq9_error, on_plant, read_csv_columns, variant_hand
from tracking import aligned_error

from controller.cli import main
from controller.model.hand import load_hand
from controller.model.pose import Pose
from controller.motion.load import load_motion
from controller.names import CHANNELS
from controller.play.config import load_play_setup
from firmware_sim import Emulator

PROTOCOLS = [("dynamixel", HAND), ("feetech", HAND_FEETECH)]
# tracking on both plants: each protocol on the default plant, the Dynamixel hand on MuJoCo too
TRACKING = [("dynamixel", HAND, "default"), ("feetech", HAND_FEETECH, "default"), ("dynamixel", HAND, "mujoco")]


@pytest.mark.parametrize("protocol, hand, plant", TRACKING,
                         ids=[p if plant == "default" else f"{p}-{plant}" for p, _, plant in TRACKING])
def test_play_follows_the_render(tmp_path, protocol, hand, plant):
    trace = tmp_path / "trace.csv"
    stats = tmp_path / "stats.json"
    record = tmp_path / "record.csv"
    speed = 2.0 if protocol == "dynamixel" else 1.0   # the STS3215 hand's joints are slower (120 °/s)
    with Emulator(protocol=protocol, hand=hand, trace=trace, plant=on_plant(plant)) as emu:
        code = main(["play", str(GESTURES / "three.yaml"), "--port", emu.port, "--hand", str(hand),
                     "--speed", str(speed), "--record", str(record), "--stats", str(stats)])
        assert code == 0
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 16)]
    assert torque == [0] * 15
    eps, moving = aligned_error(trace, GESTURES / "three.yaml", load_hand(hand), speed)
    assert len(moving) >= 5          # thumb and little flex in "three"
    print(f"{protocol}: eq. (9) error {eps:.3%} over {len(moving)} joints")
    assert eps < 0.03, f"eq. (9) error {eps:.3%}"
    s = json.loads(stats.read_text())
    # A protocol defect fails most reads; a stall of the emulator's process (a loaded test machine,
    # never a real bus) can lose one read's replies, which the loop rides through and counts.
    assert s["bus_errors"] <= s["feedback_reads"] // 50, s["notes"]
    assert s["stop_reason"] == "finished" and s["ticks"] > 100
    header, rows = read_csv_columns(record)
    assert len(rows) == s["ticks"] and header[-1] == "servo15.present"


@pytest.mark.parametrize("plant", PLANTS)
def test_final_posture_matches_the_render_and_is_held(tmp_path, plant):
    hand_path = variant_hand(tmp_path, on_finish="stay", at_exit="hold")
    gesture = GESTURES / "paper_fig12_three.yaml"
    with Emulator(protocol="dynamixel", hand=hand_path, plant=on_plant(plant)) as emu:
        assert main(["play", str(gesture), "--port", emu.port, "--hand", str(hand_path), "--speed", "3"]) == 0
        time.sleep(0.3)                            # let the servos settle on the last goal
        angles = emu.joint_angles()
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 16)]
    assert torque == [1] * 15                      # at_exit: hold
    hand = load_hand(hand_path)
    motion = load_motion(gesture, hand)
    final, _ = Pose(hand, motion.given).theta_deg_tick(motion.sample(motion.duration))
    measured = [angles[c] for c in CHANNELS]
    assert eq9_error(measured, final) < 0.03
    assert max(abs(m - f) for m, f in zip(measured, final, strict=False)) < 2.0


def _when_playing(emu, delay, action):
    """Run ``action(emu)`` ``delay`` s after the loop switched torque on (the motion is under way)."""
    stop = threading.Event()

    def watch():
        while not stop.is_set():
            if emu.servo(1)["torque_enable"] == 1:
                if not stop.wait(delay):
                    action(emu)
                return
            stop.wait(0.02)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return stop, thread


def _play_with_fault(tmp_path, action=None, delay=0.5, gesture="three.yaml", loops=3, base=HAND, **safety):
    """Play while ``action(emu)`` injects a fault; returns (exit code, stats, record header, rows, torque after)."""
    hand_path = variant_hand(tmp_path, base, stop_ramp_s=0.4, **safety)
    stats, record = tmp_path / "stats.json", tmp_path / "rec.csv"
    protocol = "feetech" if base == HAND_FEETECH else "dynamixel"
    with Emulator(protocol=protocol, hand=hand_path) as emu:
        stop, thread = _when_playing(emu, delay, action) if action else (None, None)
        try:
            code = main(["play", str(GESTURES / gesture), "--port", emu.port, "--hand", str(hand_path),
                         "--speed", "1.5", "--stats", str(stats), "--record", str(record), "--loop", str(loops)])
        finally:
            if stop is not None:
                stop.set()
                thread.join()
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 16)]
    header, rows = read_csv_columns(record)
    return code, json.loads(stats.read_text()), header, rows, torque


def _assert_goals_within_limits(header, rows, hand_path=HAND):
    setup = load_play_setup(hand_path)
    for sid in setup.mapping.ids:
        col = header.index(f"servo{sid}.goal")
        lo, hi = setup.mapping.min_ticks[setup.mapping.index_of(sid)], setup.mapping.max_ticks[setup.mapping.index_of(sid)]
        goals = [int(r[col]) for r in rows]
        assert min(goals) >= lo and max(goals) <= hi, f"servo {sid}: goal outside {lo}..{hi}"


def _poke(name, servo_id, value):
    return lambda emu: emu.set_register(servo_id, name, value)


def _inject(spec):
    return lambda emu: emu.inject(spec)


FATAL_FAULTS = [
    # (name, what happens during the motion, servo named, words in the reason)
    ("silent", _inject("drop:id=5"), 5, "consecutive failed"),
    ("vanish", _inject("vanish:id=9,for=5"), 9, "consecutive failed"),
    ("stuck", _inject("stuck:id=14"), 14, "not following"),
    ("snap", _inject("snap:id=14"), 14, "tendon slack"),
    ("spasm", _inject("spasm:joint=little.pip,from=30,to=80,gain=40"), None, "tendon slack"),
    ("overheat", _poke("present_temperature", 3, 90.0), 3, None),
    ("overload", _poke("hardware_error_status", 13, 0x20), 13, "overload"),
]


@pytest.mark.parametrize("name, action, servo, words", FATAL_FAULTS, ids=[f[0] for f in FATAL_FAULTS])
def test_each_fault_stops_safely_with_exit_3(tmp_path, capsys, name, action, servo, words):
    code, stats, header, rows, torque = _play_with_fault(tmp_path, action)
    err = capsys.readouterr().err
    assert code == 3, err
    assert stats["stop_reason"] == "fault" and stats["exit_action"].startswith("torque_off")
    if name in ("silent", "vanish"):   # the silent servo cannot confirm torque off; every other one is off
        assert f"torque_off failed: servo {servo}" in stats["exit_action"]
        assert all(on == 0 for sid, on in enumerate(torque, start=1) if sid != servo)
        # so the line does not call it safe: it names the servo and says to cut the power
        assert f"bus fault, torque off NOT confirmed (servo {servo}" in err and "switch the servos' power off" in err
    else:
        assert stats["exit_action"] == "torque_off" and torque == [0] * 15
        assert "bus fault, stopped safely" in err
    if servo is not None:
        assert stats["fault_servo"] == servo and f"servo {servo}:" in err
    if words:
        assert words in stats["fault"]
    _assert_goals_within_limits(header, rows)


def test_survivable_faults_are_retried_and_counted(tmp_path):
    code, stats, header, rows, _torque = _play_with_fault(tmp_path, _inject("drop:id=3,rate=0.05;crc:id=7,rate=0.03"),
                                                        delay=0.1, loops=1)
    assert code == 0, stats
    # a lost reply costs one silence and a retry (or that servo's feedback for one tick), never the run
    assert stats["bus_errors"] > 0 and stats["stop_reason"] == "finished"
    assert stats["lost_replies"] > 0 and stats["retried_reads"] > 0
    _assert_goals_within_limits(header, rows)


def test_alarm_hold_policy_keeps_torque_on_the_others(tmp_path):
    code, stats, _header, _rows, torque = _play_with_fault(tmp_path, _poke("hardware_error_status", 13, 0x20),
                                                        alarm_policy="hold")
    assert code == 3 and stats["exit_action"] == "hold"
    assert torque.count(1) >= 14


def test_feetech_faults_stop_the_same_way(tmp_path, capsys):
    code, stats, header, rows, torque = _play_with_fault(tmp_path, _inject("snap:id=14"), base=HAND_FEETECH)
    assert code == 3 and stats["fault_servo"] == 14 and "tendon slack" in stats["fault"], capsys.readouterr().err
    assert torque == [0] * 15
    _assert_goals_within_limits(header, rows, HAND_FEETECH)


def test_alarm_reboot_and_resume_when_the_policy_allows(tmp_path):
    code, stats, header, rows, _torque = _play_with_fault(tmp_path, _poke("hardware_error_status", 13, 0x20),
                                                        loops=1, reboot_on_alarm="true", max_reboots=1)
    assert code == 0 and stats["stop_reason"] == "finished" and stats["reboots"] == 1
    assert any("servo 13: alarm: overload (reboot 1 of at most 1)" in n for n in stats["notes"])
    _assert_goals_within_limits(header, rows)


def test_load_above_threshold_backs_off_instead_of_pushing(tmp_path):
    # a spasm in the little finger's pip raises its tendons' load past a low threshold: the loop
    # releases toward the open hand and comes back, instead of pushing on (slack detection off here)
    code, stats, header, rows, _torque = _play_with_fault(tmp_path, _inject("spasm:joint=little.pip,from=30,to=80,gain=40"),
                                                        loops=1, delay=0.3, load_threshold=0.3, slack_load=0.0)
    assert code == 0 and stats["backoff_events"] >= 1 and stats["stop_reason"] == "finished"
    deg = header.index("little.pip.deg")
    targets = [float(r[deg]) for r in rows]
    # the commanded little pip never stays deep in the spasm zone: back-off keeps pulling it out
    assert max(targets) < 80.0
    _assert_goals_within_limits(header, rows)


def test_startup_ramps_from_the_present_posture(tmp_path):
    setup = load_play_setup(HAND)
    record = tmp_path / "rec.csv"
    flexed = {4: 1400, 5: 1900, 13: 1300}
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        for sid, ticks in flexed.items():
            emu.set_register(sid, "present_position", ticks)
        time.sleep(0.1)   # the limp hand's springs back-drive the shafts part of the way
        flexed = {sid: emu.servo(sid)["present_position"] for sid in flexed}
        assert all(ticks > 800 for ticks in flexed.values())
        code = main(["play", str(GESTURES / "one.yaml"), "--port", emu.port, "--speed", "4",
                     "--record", str(record)])
    assert code == 0
    header, rows = read_csv_columns(record)
    t = [float(r[0]) for r in rows]
    dt = np.diff(t)     # loop time between recorded ticks: longer where a busy machine skipped slots
    for sid, ticks in flexed.items():
        goals = [int(r[header.index(f"servo{sid}.goal")]) for r in rows]
        assert abs(goals[0] - ticks) <= 25, (sid, goals[:3])           # starts where the servo is
        steps = np.abs(np.diff(goals))
        spec = setup.mapping.specs[setup.mapping.index_of(sid)]
        # no jump: never faster than all crossed joints at the hand's top speed (300 °/s) over the
        # time that really passed (the slew limit is max speed x elapsed time, not per slot)
        arm_sum = sum(r for _, r in spec.routing)
        per_second = 300.0 * np.pi / 180 * arm_sum / spec.pulley_radius_mm * 4096 / (2 * np.pi)
        assert np.all(steps <= per_second * dt + 2), (sid, int(np.argmax(steps - per_second * dt)))
    assert t[0] < 0.0        # the ramp runs before motion time 0
