"""The port itself: an adapter that vanishes mid-run, and two programs on one port (issue 12,
defects 2 and 5). Each case runs the real `handctl` command in its own process against
firmware_sim on a pty, as a user would."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from firmware_sim import Emulator

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "configs" / "hand.yaml"
GESTURE = ROOT / "gestures" / "three.yaml"


def _handctl(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "controller", *args], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for_torque(emu: Emulator, proc: subprocess.Popen[str], timeout_s: float = 60.0) -> None:
    """Until the command has switched torque on (its loop is running)."""
    deadline = time.monotonic() + timeout_s
    while emu.servo(1)["torque_enable"] != 1:
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "the command never switched torque on"
        time.sleep(0.01)


def _kill(emu: Emulator) -> None:
    """The adapter vanishes: the emulator process dies at once (SIGKILL), its pty with it."""
    proc = emu._proc
    proc.kill()
    proc.join()
    emu.stop()     # reaps what is left; the process is already gone


# (s after torque on, inject a lost reply just before the kill, so it lands in the failed read's discard)
KILLS = [(0.05, False), (0.2, True), (0.4, False), (0.6, True), (0.9, True), (1.3, False)]


@pytest.mark.parametrize("protocol, hand", [("dynamixel", HAND), ("feetech", ROOT / "configs" / "hand-feetech.yaml")])
def test_a_vanished_port_stops_play_with_exit_3_and_one_line(protocol, hand):
    for delay, drop in KILLS:
        emu = Emulator(protocol=protocol, hand=hand).start()
        proc = _handctl("play", str(GESTURE), "--port", emu.port, "--hand", str(hand), "--loop", "0")
        try:
            _wait_for_torque(emu, proc)
            time.sleep(delay)
            if drop:
                emu.inject("drop:rate=1")
                time.sleep(0.002)
            _kill(emu)
            _, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
            emu.stop()
        where = f"kill {delay} s after torque on{' after a lost reply' if drop else ''}"
        assert "Traceback" not in err, f"{where}:\n{err}"
        assert proc.returncode == 3, f"{where}: exit {proc.returncode}\n{err}"
        reasons = [line for line in err.splitlines() if "port vanished:" in line]   # the one line saying why
        assert len(reasons) == 1 and err.splitlines()[-1] == reasons[0], f"{where}:\n{err}"


def test_a_second_program_on_the_port_gets_one_line_naming_the_first(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        first = _handctl("play", str(GESTURE), "--port", emu.port, "--hand", str(HAND), "--loop", "0")
        try:
            _wait_for_torque(emu, first)
            goals_before = emu.stats()["packets"]
            for command in (["play", str(GESTURE), "--hand", str(HAND)], ["scan"], ["torque", "off"],
                            ["calibrate", "--hand", str(HAND), "--out", str(tmp_path / "cal.yaml")]):
                second = subprocess.run([sys.executable, "-m", "controller", *command, "--port", emu.port],
                                        cwd=ROOT, text=True, capture_output=True, timeout=60)
                lines = second.stderr.strip().splitlines()
                assert second.returncode == 1, f"{command}: {second.stderr}"
                assert lines == [f"handctl: port busy: {emu.port} used by PID {first.pid}"], command
            assert emu.servo(1)["torque_enable"] == 1       # nothing of the second reached the servos
            assert first.poll() is None                     # and the first plays on, undisturbed
            assert emu.stats()["packets"] > goals_before
        finally:
            first.terminate()
            _, err = first.communicate(timeout=60)
        assert first.returncode == 143, err
        assert " 0 bus errors" in err and "corrupt" not in err


def test_a_dead_holder_never_blocks_the_port(tmp_path):
    from controller.bus.portlock import acquire, lock_name

    with Emulator(protocol="dynamixel", ids=[1]) as emu:
        holder = subprocess.Popen([sys.executable, "-c", "import sys, time\n"
                                   "from controller.bus.portlock import acquire\n"
                                   f"acquire({emu.port!r}); print('held', flush=True); time.sleep(60)"],
                                  cwd=ROOT, text=True, stdout=subprocess.PIPE)
        assert holder.stdout.readline().strip() == "held"
        from controller.errors import PortBusy
        with pytest.raises(PortBusy, match=f"used by PID {holder.pid}$"):
            acquire(emu.port)
        holder.kill()                 # no chance to clean up: the kernel drops its flock
        holder.wait()
        lock = acquire(emu.port)
        assert lock.path.name == lock_name(emu.port)
        assert lock.path.read_text().strip() == str(os.getpid())
        lock.release()
        assert not lock.path.exists()
