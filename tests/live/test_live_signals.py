"""A program driving a hand through ``Hand.open`` ends safe on every stop signal it can catch.

Each case is a real program in its own process (a script below) on an emulator this test starts;
the signal is sent once the emulated hand shows it is moving, and afterwards every servo's Torque
Enable is read back through dynamixel_sdk and the hand's posture from the emulator. A process that
ends by a signal's default action shows as ``-signum`` (a shell shows 128 + signum: 143, 129, 131).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from live_helpers import HAND, IDS, ROOT, sdk_torque

from firmware_sim import Emulator

WAIT_S = 60.0
MOVING_DEG = 30.0        # little.mcp past this: the startup ramp is over and the pose is being taken

OUTSIDE_WITH = """
import sys, time
from controller import Hand
hand = Hand.open(port=sys.argv[1])
hand.set_pose({"little.mcp": 60.0, "index.mcp": 50.0})
while True:                       # a control loop: a command every 20 ms
    hand.set_pose({"little.mcp": 60.0})
    time.sleep(0.02)
"""

INSIDE_WITH = """
import sys, time
from controller import Hand
with Hand.open(port=sys.argv[1]) as hand:
    hand.set_pose({"little.mcp": 60.0, "index.mcp": 50.0})
    time.sleep(3600)              # blocked in a sleep when the signal comes
"""

USER_HANDLER = """
import signal, sys, time
from controller import Hand

def mine(signum, frame):          # the program's own handler, installed before the hand
    print(f"mine: {signum} closed={hand._closed}", flush=True)
    sys.exit(7)

signal.signal(signal.SIGTERM, mine)
hand = Hand.open(port=sys.argv[1])
hand.set_pose({"little.mcp": 60.0, "index.mcp": 50.0})
while True:
    time.sleep(0.05)
"""

FROM_A_THREAD = """
import sys, threading, time
from controller import Hand
Hand.handle_signals()             # the main thread installs the handler; a worker opens the hand
def work():
    hand = Hand.open(port=sys.argv[1])
    hand.set_pose({"little.mcp": 60.0, "index.mcp": 50.0})
    while True:
        time.sleep(0.05)
threading.Thread(target=work, daemon=True).start()
while True:
    time.sleep(0.1)
"""


def _default_dispositions() -> None:
    """The program starts as one started from a terminal does: every stop signal at its default and
    none blocked. Both are inherited across exec, and a pytest worker need not have them so: a shell
    that runs a job in the background without job control starts it with SIGINT and SIGQUIT
    ignored, and a signal ignored or blocked at start is one handctl leaves alone (docs/live.md), so
    the signal sent below would do nothing at all."""
    stop = (signal.SIGINT, signal.SIGQUIT, signal.SIGTERM, signal.SIGHUP)
    for sig in stop:
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, stop)


def run_until_signalled(tmp_path: Path, script: str, sig: int) -> tuple[int, str, str, dict, list]:
    """Start ``script`` on an emulated hand, send ``sig`` once the hand moves; (exit code, stdout,
    stderr, joint angles after, Torque Enable of every servo after)."""
    path = tmp_path / "program.py"
    # SIGUSR2 dumps every thread's stack: a program that does not end is shown where it waits
    path.write_text("import faulthandler as _fh, signal as _sig\n_fh.register(_sig.SIGUSR2, all_threads=True)\n"
                    + script)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        proc = subprocess.Popen([sys.executable, str(path), emu.port], cwd=ROOT, text=True,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"), stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_default_dispositions)
        try:
            deadline = time.monotonic() + WAIT_S
            while emu.joint_angles()["little.mcp"] < MOVING_DEG:
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
                time.sleep(0.05)
            proc.send_signal(sig)
            try:
                out, err = proc.communicate(timeout=WAIT_S)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGUSR2)
                time.sleep(1.0)
                proc.kill()
                out, err = proc.communicate()
                pytest.fail(f"the program did not end within {WAIT_S:g} s of {signal.Signals(sig).name}; "
                            f"its threads:\n{err}")
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        angles = emu.joint_angles()
        torque = [sdk_torque(emu.port)[sid] for sid in IDS]
    return proc.returncode, out, err, angles, torque


def assert_at_rest_and_limp(angles: dict, torque: list) -> None:
    assert torque == [0] * len(IDS), torque
    assert max(abs(a) for a in angles.values()) < 5.0, angles     # ramped to the open hand, not dropped


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT], ids=["TERM", "HUP", "QUIT"])
def test_a_stop_signal_ramps_to_rest_then_ends_the_program_by_it(tmp_path, sig):
    code, _, err, angles, torque = run_until_signalled(tmp_path, OUTSIDE_WITH, sig)
    assert code == -sig, err             # the signal's default action, once the hand is safe
    assert "Traceback" not in err, err
    assert_at_rest_and_limp(angles, torque)


def test_sigint_ramps_to_rest_then_raises_keyboard_interrupt(tmp_path):
    code, _, err, angles, torque = run_until_signalled(tmp_path, OUTSIDE_WITH, signal.SIGINT)
    assert code == -signal.SIGINT and err.rstrip().endswith("KeyboardInterrupt"), err   # as Python does
    assert_at_rest_and_limp(angles, torque)


def test_inside_with_blocked_in_a_sleep(tmp_path):
    code, _, err, angles, torque = run_until_signalled(tmp_path, INSIDE_WITH, signal.SIGTERM)
    assert code == -signal.SIGTERM and "Traceback" not in err, err
    assert_at_rest_and_limp(angles, torque)


def test_the_programs_own_handler_runs_after_the_hand_is_safe_and_decides(tmp_path):
    code, out, err, angles, torque = run_until_signalled(tmp_path, USER_HANDLER, signal.SIGTERM)
    assert out.strip() == f"mine: {int(signal.SIGTERM)} closed=True", (out, err)
    assert code == 7, err
    assert_at_rest_and_limp(angles, torque)


def test_a_hand_opened_in_another_thread_after_handle_signals(tmp_path):
    code, _, err, angles, torque = run_until_signalled(tmp_path, FROM_A_THREAD, signal.SIGTERM)
    assert code == -signal.SIGTERM and "Traceback" not in err, err
    assert_at_rest_and_limp(angles, torque)


def test_a_thread_without_the_main_threads_handler_is_told(tmp_path):
    """Python lets only the main thread install handlers: said once, with the fix."""
    script = FROM_A_THREAD.replace("Hand.handle_signals()", "pass")
    _, _, err, angles, torque = run_until_signalled(tmp_path, script, signal.SIGINT)   # Python's own: safe
    assert "handctl: note: Hand.open outside the main thread" in err and "Hand.handle_signals()" in err, err
    assert err.count("Hand.open outside the main thread") == 1
    assert_at_rest_and_limp(angles, torque)
