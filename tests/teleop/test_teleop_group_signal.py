"""`handctl teleop` on the built-in emulator, ended by a signal to its whole process group (a
terminal hang-up, `timeout`, a service manager): the ramp to rest and its exit code, no traceback."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from skeleton import forward
from teleop_clips import ROOT, write_jsonl

from controller.names import CHANNELS


def _moving(record: Path) -> bool:
    try:
        rows = record.read_text().splitlines()[1:]
    except FileNotFoundError:
        return False
    return len(rows) > 60      # past the startup ramp's first ticks, the clip's frames are being sent


@pytest.mark.slow     # ~35 s each on a busy 2-CPU machine; play, pose and session check the same in the default run
@pytest.mark.parametrize(("sig", "code", "word"), [(signal.SIGTERM, 143, "terminated"),
                                                   (signal.SIGHUP, 129, "hung_up")])
def test_teleop_ends_safely_on_a_signal_to_its_group(tmp_path: Path, sig: int, code: int, word: str) -> None:
    t = np.arange(0.0, 60.0, 1 / 30)
    pose = {n: np.full(t.size, 0.0) for n in CHANNELS}
    pose["index.mcp"] = np.full(t.size, 40.0)
    clip = write_jsonl(tmp_path / "long.jsonl", t, forward(pose), "Right")
    record = tmp_path / "run.csv"
    proc = subprocess.Popen([sys.executable, "-m", "controller", "teleop", str(clip), "--record", str(record)],
                            cwd=ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not _moving(record):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        os.killpg(proc.pid, sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, err
    assert f"handctl: {word}:" in err and "torque_off" in err, err
    assert "Traceback" not in err and "port vanished" not in err, err
