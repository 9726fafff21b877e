"""The CLI dispatcher: usage errors exit 2, user errors exit 1 with one line, no traceback."""
from __future__ import annotations

import subprocess
import sys

from controller.cli import main


def test_no_command_is_a_usage_error(capsys) -> None:
    assert main([]) == 2


def test_unknown_command_is_a_usage_error() -> None:
    proc = subprocess.run([sys.executable, "-m", "controller", "frobnicate"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr


def test_version() -> None:
    proc = subprocess.run([sys.executable, "-m", "controller", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0
    assert proc.stdout.startswith("handctl ")


def test_a_fault_whose_torque_off_failed_is_not_called_safe() -> None:
    from types import SimpleNamespace

    from controller.cli import fault_line
    from controller.errors import BusFault

    fault = BusFault("not following its goal", servo_id=3)
    assert fault_line(fault) == "bus fault, stopped safely: servo 3: not following its goal"
    fault.result = SimpleNamespace(exit_action="torque_off failed: servo 3 timeout")  # type: ignore[attr-defined]
    line = fault_line(fault)
    assert line.startswith("bus fault, torque off NOT confirmed (servo 3 timeout): servo 3: not following")
    assert "stopped safely" not in line and line.endswith("switch the servos' power off")
