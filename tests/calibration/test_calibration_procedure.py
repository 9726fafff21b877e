"""Calibration routines against firmware_sim's simulated hand (real SDKs over the pty)."""
from __future__ import annotations

import pytest
from play_fakes import CAL, HAND, HAND_FEETECH, on_plant

from controller.bus import open_bus
from controller.calibration.procedure import (
    AutoCalibrator,
    AutoOptions,
    ManualCalibrator,
    ServoOutcome,
    limits_from_stop,
    merged_calibration,
)
from controller.cli import main
from controller.commands.calibrate import parse_ids
from controller.errors import UserError
from controller.play.config import load_play_setup
from controller.transmission.calibration_file import Calibration, ServoCalibration, load_calibration
from firmware_sim import Emulator

TRUE_ZERO = 700   # the emulator's hand is built from the shipped calibration: the open hand is at 700


class Recorder:
    def __init__(self, answers=None, on_prompt=None):
        self.events = []
        self.prompts = []
        self.answers = list(answers or [])
        self.on_prompt = on_prompt

    def event(self, e):
        self.events.append(e)

    def prompt(self, message):
        self.prompts.append(message)
        if self.on_prompt:
            self.on_prompt(len(self.prompts))
        return self.answers.pop(0) if self.answers else ""


def _auto(hand, ids, faults=None, plant="default"):
    setup = load_play_setup(hand)
    rep = Recorder()
    with Emulator(protocol=setup.bus.protocol, hand=hand, faults=faults, plant=on_plant(plant)) as emu:
        bus = open_bus(None, emu.port, None, list(setup.mapping.ids), hand=setup.hand)
        try:
            out = AutoCalibrator(bus, setup.mapping, setup.hand.theta_min_deg, setup.hand.theta_max_deg, rep,
                                 AutoOptions(speed_ticks_s=2500.0, return_speed_ticks_s=5000.0)).run(ids)
        finally:
            bus.close()
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 16)]
        mode = emu.servo(ids[0]).get("operating_mode")
    return setup, out, rep, torque, mode


@pytest.mark.parametrize("hand, plant", [(HAND, "default"), (HAND_FEETECH, "default"), (HAND, "mujoco")],
                         ids=["dynamixel", "feetech", "dynamixel-mujoco"])
def test_auto_finds_the_flexion_stop_and_the_open_hand(hand, plant):
    setup, out, rep, torque, mode = _auto(hand, [4], plant=plant)
    (o,) = out
    assert o.ok, o.message
    cal = o.calibration
    assert abs(cal.zero_ticks - TRUE_ZERO) <= 15, o.message        # ≈ 0.7° of the index mcp
    reel = setup.mapping.reel_in_ticks(list(setup.hand.theta_max_deg))[setup.mapping.index_of(4)]
    expected_stop = TRUE_ZERO + reel
    assert abs(cal.max_ticks - expected_stop) <= 15
    assert cal.min_ticks < cal.zero_ticks < cal.max_ticks
    assert torque == [0] * 15                                       # every servo limp afterwards
    assert mode == (3 if setup.bus.protocol == "dynamixel" else 0)   # back in (plain) position mode
    assert any(e.kind == "progress" for e in rep.events) and rep.events[-1].kind == "found"


def test_manual_reads_what_the_user_set_by_hand():
    setup = load_play_setup(HAND)
    stop = TRUE_ZERO + round(setup.mapping.reel_in_ticks(list(setup.hand.theta_max_deg))[setup.mapping.index_of(5)])
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        def turn_pulleys(n):
            # the "user" turns servo 5's pulley to the flexion stop and holds it there (emulated by the
            # servo holding that goal: a limp gearbox alone would be back-driven by the finger's springs)
            if n == 2:
                emu.set_register(5, "torque_enable", 1)
                emu.set_register(5, "goal_position", stop)
                emu.set_register(5, "present_position", stop)

        rep = Recorder(answers=["", "", "s"], on_prompt=turn_pulleys)
        bus = open_bus(None, emu.port, None, list(setup.mapping.ids), hand=setup.hand)
        try:
            out = ManualCalibrator(bus, setup.mapping, setup.hand.theta_min_deg, setup.hand.theta_max_deg,
                                   rep).run([5, 6])
        finally:
            bus.close()
    five, six = out
    assert five.ok and five.calibration.zero_ticks == TRUE_ZERO
    assert abs(five.calibration.max_ticks - stop) <= 10
    assert not six.ok and "skipped" in six.message
    assert "Press Enter" in rep.prompts[0]


def test_limits_from_stop_follow_direction():
    up = limits_from_stop(1, 1300, reel_min=-200.0, reel_max=600.0, margin_ticks=20)
    assert up == ServoCalibration(700, 480, 1300)
    down = limits_from_stop(-1, 100, reel_min=-200.0, reel_max=600.0, margin_ticks=20)
    assert down == ServoCalibration(700, 100, 920)


def test_reel_in_ticks_match_the_mapping():
    """The calibration-free travel equals the calibrated mapping's ticks minus zero, in the reel-in sense."""
    setup = load_play_setup(HAND)
    theta = list(setup.hand.theta_max_deg)
    reel = setup.mapping.reel_in_ticks(theta)
    goal = setup.mapping.goal_ticks_float(theta)
    for i, spec in enumerate(setup.mapping.specs):
        assert reel[i] == pytest.approx((goal[i] - setup.mapping.zero_ticks[i]) * spec.direction, abs=1e-9)


def test_merge_keeps_old_entries_of_failed_servos():
    old = Calibration({1: ServoCalibration(5, 0, 9), 2: ServoCalibration(5, 0, 9)})
    new = ServoCalibration(6, 1, 10)
    outcomes = [ServoOutcome(1, "thumb.cmc", True, "", new), ServoOutcome(2, "thumb.mcp", False, "broken")]
    cal, kept = merged_calibration(old, outcomes, "auto", "h")
    assert cal.servos == {1: new, 2: old.servos[2]} and kept == [2]
    cal, kept = merged_calibration(None, outcomes, "auto", "h")
    assert cal is None


def test_parse_ids():
    assert parse_ids("4-6,1", tuple(range(1, 16))) == [4, 5, 6, 1]
    with pytest.raises(UserError, match="servo 20 is not in the hand"):
        parse_ids("20", tuple(range(1, 16)))
    with pytest.raises(UserError, match="expected servo ids like 1-15"):
        parse_ids("x", tuple(range(1, 16)))


def test_cli_writes_the_measured_servo_and_keeps_the_others(tmp_path, capsys):
    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        code = main(["calibrate", "--port", emu.port, "--out", str(out), "--ids", "4", "--speed", "2500", "--yes"])
    assert code == 0, capsys.readouterr().err
    cal = load_calibration(out, list(range(1, 16)))
    shipped = load_calibration(CAL)
    assert abs(cal.servos[4].zero_ticks - TRUE_ZERO) <= 15 and cal.method == "auto"
    assert all(cal.servos[i] == shipped.servos[i] for i in range(1, 16) if i != 4)
    assert "# index.mcp" in out.read_text() and [p.name for p in tmp_path.iterdir()] == ["cal.yaml"]


def test_cli_snapped_tendon_exits_3_and_keeps_the_old_entry(tmp_path, capsys):
    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND, faults="snap:id=6") as emu:
        code = main(["calibrate", "--port", emu.port, "--out", str(out), "--ids", "6", "--speed", "5000", "--yes"])
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 16)]
    err = capsys.readouterr().err
    assert code == 3 and "servo 6 (index.dip): no hard stop" in err and "broken" in err
    assert torque == [0] * 15
    assert load_calibration(out).servos[6] == load_calibration(CAL).servos[6]
    assert "keep their previous values" in out.read_text()


def test_cli_needs_out_without_port(capsys):
    assert main(["calibrate", "--yes"]) == 1
    assert "give --out FILE" in capsys.readouterr().err


def test_sigterm_mid_calibration_leaves_every_servo_limp(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        proc = subprocess.Popen([sys.executable, "-m", "controller", "calibrate", "--port", emu.port, "--out", str(out),
                                 "--ids", "6", "--speed", "200", "--yes"], cwd=HAND.parent.parent,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"))
        try:
            deadline = time.monotonic() + 20
            while emu.servo(6)["torque_enable"] != 1:          # reeling in
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
                time.sleep(0.05)
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 16)]
        mode = emu.servo(6)["operating_mode"]
    assert proc.returncode == 143 and "nothing written" in err, err
    assert torque == [0] * 15 and mode == 3 and not out.exists()
