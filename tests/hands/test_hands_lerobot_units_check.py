"""tools/lerobot_units_check.py against LeRobot's own code: run when a Python with LeRobot is at hand
(``$HANDCTL_LEROBOT_PYTHON``, or this interpreter imports lerobot), skipped with the reason otherwise.

LeRobot needs torch, which handctl's environment does not have: CI gives it its own venv and points
``HANDCTL_LEROBOT_PYTHON`` at it (docs/hands.md "LeRobot").
"""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "lerobot_units_check.py"


def _has_lerobot() -> bool:
    """LeRobot itself importable here: a package with files, not the namespace that tests/lerobot/
    makes of the name while tests/ is on sys.path."""
    spec = importlib.util.find_spec("lerobot")
    return spec is not None and spec.origin not in (None, "namespace")


def _lerobot_python() -> str | None:
    given = os.environ.get("HANDCTL_LEROBOT_PYTHON")
    if given:
        return given
    return sys.executable if _has_lerobot() else None


@pytest.mark.slow
def test_handctl_units_are_lerobots() -> None:
    python = _lerobot_python()
    if python is None:
        pytest.skip("no LeRobot to check against: set HANDCTL_LEROBOT_PYTHON to a Python with lerobot installed")
    done = subprocess.run([sys.executable, str(TOOL), "--lerobot-python", python], capture_output=True, text=True,
                          timeout=900, check=False)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    last = done.stdout.strip().splitlines()[-1]
    assert last.endswith(": ok") and "largest difference 0 ticks" in last, last


def test_the_tool_says_when_there_is_no_lerobot() -> None:
    env = {k: v for k, v in os.environ.items() if k != "HANDCTL_LEROBOT_PYTHON"}
    if _has_lerobot():
        pytest.skip("this interpreter has LeRobot")
    done = subprocess.run([sys.executable, str(TOOL)], capture_output=True, text=True, timeout=120, env=env,
                          check=False)
    assert done.returncode == 2
    assert "no LeRobot" in done.stderr
