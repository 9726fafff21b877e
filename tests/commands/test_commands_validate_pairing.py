"""`handctl validate` pairs session scripts with profiles and says what a profile will limit."""
from __future__ import annotations

import subprocess
import sys


def _validate(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "controller", "validate", *args],
                          capture_output=True, text=True)


def test_profile_flag_reports_the_limits_it_will_apply() -> None:
    proc = _validate("sessions/cpm-fist.yaml", "--profile", "profiles/post-surgery.yaml")
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stdout.splitlines() if "warning: with profile" in line]
    assert lines, proc.stdout
    assert any("allows 60°" in line and "limited to 60°" in line for line in lines)
    assert all(line.startswith("sessions/cpm-fist.yaml:") for line in lines)


def test_profile_among_files_is_paired_too() -> None:
    proc = _validate("sessions/cpm-fist.yaml", "profiles/post-surgery.yaml")
    assert proc.returncode == 0, proc.stderr
    assert "with profile profiles/post-surgery.yaml" in proc.stdout


def test_profile_flag_rejects_a_non_profile() -> None:
    proc = _validate("sessions/cpm-fist.yaml", "--profile", "gestures/three.yaml")
    assert proc.returncode == 1
    assert "--profile expects a rehab profile" in proc.stdout
    assert "Traceback" not in proc.stderr


def test_hand_validation_covers_the_servo_sections(tmp_path) -> None:
    text = open("configs/hand.yaml").read().replace("pulley_radius_mm: 12.0", "pulley_radius_mm: -1", 1)
    assert "pulley_radius_mm: -1" in text
    (tmp_path / "hand.yaml").write_text(text)
    (tmp_path / "hand.calibration.yaml").write_text(open("configs/hand.calibration.yaml").read())
    proc = _validate(str(tmp_path / "hand.yaml"))
    assert proc.returncode == 1
    assert "pulley_radius_mm must be > 0" in proc.stdout
    lineno = int(proc.stdout.split(":")[1])
    assert "pulley_radius_mm: -1" in text.splitlines()[lineno - 1]


def test_hand_validation_reports_a_missing_calibration_file(tmp_path) -> None:
    (tmp_path / "hand.yaml").write_text(open("configs/hand.yaml").read())
    proc = _validate(str(tmp_path / "hand.yaml"))
    assert proc.returncode == 1
    assert "hand.calibration.yaml" in proc.stdout
