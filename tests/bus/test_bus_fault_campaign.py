"""Fault campaign: `handctl play` through every fault class firmware_sim has, then the servos'
registers read back through the vendor SDK (dynamixel_sdk over the emulator's pty, not handctl's
driver) to check what the hand was left in: torque, operating mode, position limit registers and
the last goals (issue 12).

Reply faults (drop, crc, truncate, garbage, late) at a few percent are ridden through: exit 0,
every servo limp, modes and limits as before the run, every goal within the calibrated limits.
A servo that leaves the bus for a moment (vanish) is ridden through the same way. A port that
vanishes (the link between the host and the servos dies; here a relay process between them is
killed) ends the run at once with exit 3: no byte can reach the servos any more, so they keep
their last goal with torque on, which must be within the calibrated limits.
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import dynamixel_sdk as dxl
import pytest

from controller.bus.tables import Reg, default_registry
from controller.cli import main
from controller.play.config import load_play_setup
from firmware_sim import Emulator

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "configs" / "hand.yaml"
GESTURE = ROOT / "gestures" / "three.yaml"
IDS = list(range(1, 16))
TABLE = default_registry().model("XL330-M288").table
REGISTERS = (Reg.TORQUE_ENABLE, Reg.OPERATING_MODE, Reg.MIN_POSITION_LIMIT, Reg.MAX_POSITION_LIMIT,
             Reg.GOAL_POSITION)

RIDE_THROUGH = [
    ("drop", "drop:rate=0.03"),
    ("crc", "crc:rate=0.03"),
    ("truncate", "truncate:rate=0.02"),
    ("garbage", "garbage:rate=0.02"),
    ("late", "late:rate=0.01,ms=20"),
    ("vanish", "vanish:id=7,for=0.03"),        # servo 7 off the bus for a moment, once torque is on
]


def _when_playing(emu: Emulator, action) -> threading.Thread:
    """Run ``action()`` once the run has switched torque on (the loop is under way)."""
    def watch() -> None:
        deadline = time.monotonic() + 60.0
        while emu.servo(1)["torque_enable"] != 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        action()
    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def read_back(port: str) -> dict[int, dict[Reg, int]]:
    """The registers of every servo, read with dynamixel_sdk's own PortHandler and PacketHandler."""
    handler, packets = dxl.PortHandler(port), dxl.PacketHandler(2.0)
    assert handler.openPort() and handler.setBaudRate(1_000_000)
    try:
        out: dict[int, dict[Reg, int]] = {}
        for sid in IDS:
            regs: dict[Reg, int] = {}
            for reg in REGISTERS:
                r = TABLE[reg]
                read = {1: packets.read1ByteTxRx, 2: packets.read2ByteTxRx, 4: packets.read4ByteTxRx}[r.size]
                for _ in range(5):
                    value, result, _error = read(handler, sid, r.address)
                    if result == dxl.COMM_SUCCESS:
                        break
                assert result == dxl.COMM_SUCCESS, f"servo {sid}: {packets.getTxRxResult(result)}"
                regs[reg] = r.codec.decode(value.to_bytes(r.size, "little"))
            out[sid] = regs
        return out
    finally:
        handler.closePort()


def calibrated_limits() -> dict[int, tuple[int, int]]:
    m = load_play_setup(HAND).mapping
    return {sid: (m.min_ticks[i], m.max_ticks[i]) for i, sid in enumerate(m.ids)}


def assert_left_as_play_expects(before: dict[int, dict[Reg, int]], after: dict[int, dict[Reg, int]],
                                torque: int) -> None:
    limits = calibrated_limits()
    for sid in IDS:
        assert after[sid][Reg.TORQUE_ENABLE] == torque, f"servo {sid} torque"
        for reg in (Reg.OPERATING_MODE, Reg.MIN_POSITION_LIMIT, Reg.MAX_POSITION_LIMIT):
            assert after[sid][reg] == before[sid][reg], f"servo {sid}: {reg.value} changed"
        lo, hi = limits[sid]
        assert lo <= after[sid][Reg.GOAL_POSITION] <= hi, f"servo {sid}: last goal outside {lo}..{hi}"


def _play(port: str, tmp_path: Path) -> int:
    return main(["play", str(GESTURE), "--port", port, "--hand", str(HAND), "--speed", "1.5",
                 "--stats", str(tmp_path / "stats.json"), "--force"])


@pytest.mark.parametrize("name, spec", RIDE_THROUGH, ids=[n for n, _ in RIDE_THROUGH])
def test_reply_and_servo_faults_are_ridden_through_and_leave_the_hand_limp(tmp_path, name, spec):
    import json

    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        before = read_back(emu.port)
        if name == "vanish":   # a servo fault's window is in emulator time: open it mid-run
            watcher = _when_playing(emu, lambda: emu.inject(f"{spec},at={emu.now() + 0.3:.3f}"))
        else:                  # reply faults from the first byte: the bring-up rides through them too
            emu.inject(spec)
            watcher = None
        code = _play(emu.port, tmp_path)
        if watcher is not None:
            watcher.join()
        emu.clear_faults()
        after = read_back(emu.port)
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert code == 0, stats
    assert stats["stop_reason"] == "finished" and stats["exit_action"] == "torque_off"
    if name != "late":     # a late reply may still make it within the wait; the others are counted
        assert stats["lost_replies"] > 0 or stats["bus_errors"] > 0
    assert_left_as_play_expects(before, after, torque=0)


RELAY = """
import os, pty, select, sys, tty
target = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
tty.setraw(target)
master, slave = pty.openpty()
tty.setraw(slave)
print(os.ttyname(slave), flush=True)
while True:
    ready, _, _ = select.select([master, target], [], [])
    for fd in ready:
        try:
            data = os.read(fd, 4096)
        except OSError:
            continue     # the client has not opened the slave yet (or closed it): nothing to pass on
        os.write(target if fd == master else master, data)
"""


@contextmanager
def relay(port: str) -> Iterator[tuple[str, subprocess.Popen[str]]]:
    """A process passing bytes between a new pty and ``port``: the host's link to the servos."""
    proc = subprocess.Popen([sys.executable, "-c", RELAY, port], text=True, stdout=subprocess.PIPE)
    try:
        yield proc.stdout.readline().strip(), proc
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.slow
def test_a_vanished_port_ends_at_once_and_leaves_the_last_goals_within_limits(tmp_path, capsys):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        before = read_back(emu.port)
        with relay(emu.port) as (link, proc):

            def cut() -> None:
                time.sleep(0.5)
                os.kill(proc.pid, 9)

            watcher = _when_playing(emu, cut)
            code = _play(link, tmp_path)
            watcher.join()
        time.sleep(0.2)                  # the servos settle on their last goal
        after = read_back(emu.port)
    err = capsys.readouterr().err
    assert code == 3, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].count("port vanished") == 1
    assert_left_as_play_expects(before, after, torque=1)
