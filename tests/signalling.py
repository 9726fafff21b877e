"""Ending a command run in a subprocess with a signal, the way a user's Ctrl-C or a service manager
would, once the emulated hand shows it is moving (shared by the play and teleop signal tests)."""
from __future__ import annotations

import subprocess
import time

from firmware_sim import Emulator


def signal_once_moving(proc: subprocess.Popen[str], emu: Emulator, sig: int, joint: str = "little.mcp",
                       past_deg: float = 30.0, timeout_s: float = 20.0) -> tuple[dict[str, float], list[int], str]:
    """Send ``sig`` once ``joint`` of the emulated hand is past ``past_deg``; wait for the command to
    end. Returns the joint angles and every servo's torque_enable 0.1 s after, and its stderr."""
    try:
        deadline = time.monotonic() + timeout_s
        while emu.joint_angles()[joint] < past_deg:      # the motion is under way
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    time.sleep(0.1)
    angles = emu.joint_angles()
    torque = [emu.servo(sid)["torque_enable"] for sid in emu.ids()]
    return angles, torque, err
