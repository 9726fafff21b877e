"""An emulator never outlives the process that started it, even when that process is SIGKILLed."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

CHILD = """
import time
from firmware_sim import Emulator
emu = Emulator(protocol="dynamixel", model="XL330-M288", ids=range(1, 4)).start()
print(emu._proc.pid, flush=True)
time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purpose (only its parent, init, has to reap it)
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux-only")
def test_emulator_dies_with_a_killed_parent() -> None:
    proc = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    try:
        emu_pid = int(proc.stdout.readline())
        assert _alive(emu_pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 10
        while _alive(emu_pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(emu_pid), "the emulator outlived its SIGKILLed parent"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_parents_stop_signals_are_left_to_the_parent() -> None:
    """A signal to the whole process group (a hang-up, `timeout`, a service manager) reaches the
    emulator too: it keeps serving, so the parent can ramp its hand to rest on it, then stops it;
    an interpreter that exits with it still running stops it on the way out."""
    from firmware_sim import Emulator

    with Emulator(protocol="dynamixel", model="XL330-M288", ids=range(1, 4)) as emu:
        pid = emu._proc.pid
        for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGINT):
            os.kill(pid, sig)
        time.sleep(0.2)          # a signal is handled at once; give a dying child the time to die
        assert emu.running and emu.ids() == [1, 2, 3]
    assert not _alive(pid)

    script = CHILD.replace("time.sleep(60)", "import sys; sys.exit(0)")   # exits with it running
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30)
    emu_pid = int(done.stdout.split()[0])
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert not _alive(emu_pid)
