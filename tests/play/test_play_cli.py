"""`handctl play` as a user runs it: dry run, flags, bad input, Ctrl-C and SIGTERM in a subprocess."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest
from play_fakes import GESTURES, ROOT, variant_hand
from signalling import signal_once_moving

from controller.cli import main
from firmware_sim import Emulator


def test_dry_run_prints_goals_and_sends_nothing(capsys, tmp_path):
    stats = tmp_path / "s.json"
    assert main(["play", str(GESTURES / "three.yaml"), "--dry-run", "--rate", "50", "--stats", str(stats)]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert lines[0].split()[1] == "goal" and "torque on" in lines[1] and "torque off" in lines[-1]
    goals = [line for line in lines if " goal " in f" {line} "]
    first = dict(pair.split(":") for pair in goals[0].split()[2:])
    assert sorted(map(int, first)) == list(range(1, 16))
    assert "dry run (nothing is sent)" in err and "finished" in err
    s = json.loads(stats.read_text())
    assert s["target_hz"] == 50 and s["achieved_hz"] == pytest.approx(50.0)
    # 2.5 s of motion at 50 Hz plus the ramps
    assert s["ticks"] >= 125 and len(goals) == s["ticks"] + 1   # + the hold-in-place write before torque on


@pytest.mark.parametrize("flags, message", [
    (["--rate", "0"], "--rate must be in (0, 10000] Hz"),
    (["--speed", "-1"], "--speed must be within 0.01..100"),
    (["--speed", "1e-300"], "--speed must be within 0.01..100"),
    (["--speed", "1e9"], "--speed must be within 0.01..100"),
    (["--loop", "-2"], "--loop must be >= 0"),
    (["--feedback-every", "0"], "--feedback-every must be >= 1"),
    (["--cpu", "1"], "--cpu only applies with --rt"),
    (["--dry-run", "--port", "/dev/null"], "--dry-run sends nothing"),
    (["--port", "/dev/null", "--sim-faults", "drop:id=1"], "--sim-faults is for the built-in emulator"),
])
def test_bad_flags_give_one_line_and_exit_1(capsys, flags, message):
    assert main(["play", str(GESTURES / "three.yaml"), *flags]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_bad_gesture_file_names_file_and_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nchannels:\n  index.mcp:\n    - {shape: linear, to: 2.0, duration: 1}\n")
    assert main(["play", str(bad), "--dry-run"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"{bad}:4:") and "Traceback" not in err


def test_missing_calibration_is_a_user_error(tmp_path, capsys):
    hand = variant_hand(tmp_path)
    text = hand.read_text()
    hand.write_text(text.replace(text[text.index("calibration: "):].splitlines()[0], "calibration: nowhere.yaml"))
    assert main(["play", str(GESTURES / "three.yaml"), "--hand", str(hand), "--dry-run"]) == 1
    assert "nowhere.yaml: cannot read file" in capsys.readouterr().err


def test_builtin_emulator_with_sim_faults_exits_3(capsys):
    code = main(["play", str(GESTURES / "three.yaml"), "--sim-faults", "snap:id=14,at=0.5", "--speed", "2"])
    err = capsys.readouterr().err
    assert code == 3 and "built-in emulator" in err and "servo 14:" in err


def _play_subprocess(port, hand, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "controller", "play", str(GESTURES / "three.yaml"), "--port", port,
                             "--hand", str(hand), "--loop", "0", *extra],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_signal_ramps_to_rest_then_torque_off(tmp_path, sig, code, word):
    hand = variant_hand(tmp_path, stop_ramp_s=0.5)
    with Emulator(protocol="dynamixel", hand=hand) as emu:
        stats = tmp_path / "stats.json"
        proc = _play_subprocess(emu.port, hand, "--stats", str(stats))
        angles, torque, err = signal_once_moving(proc, emu, sig)
    assert proc.returncode == code, err
    assert f"handctl: {word}:" in err and "torque_off" in err and "Traceback" not in err
    assert torque == [0] * 15
    assert max(abs(a) for a in angles.values()) < 3.0, angles     # at the open hand, not limp mid-gesture
    s = json.loads(stats.read_text())
    assert s["stop_reason"] == word and 0.5 <= s["stop_ramp_s"] <= 0.5 + 0.1   # the configured ramp, in schedule time
