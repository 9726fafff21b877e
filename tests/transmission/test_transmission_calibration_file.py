"""Calibration files: parsing with FILE:LINE errors, and atomic writes."""
from __future__ import annotations

import os

import pytest
from play_fakes import CAL, HAND

from controller.config.calibration import calibration_path
from controller.errors import UserError
from controller.formats import yamlio
from controller.transmission import calibration_file as calmod
from controller.transmission.calibration_file import (
    Calibration,
    ServoCalibration,
    format_calibration,
    load_calibration,
    parse_calibration,
    save_calibration,
)


def test_shipped_calibration_loads_for_all_servos():
    cal = load_calibration(CAL, list(range(1, 16)))
    assert sorted(cal.servos) == list(range(1, 16))
    assert cal.servos[4] == ServoCalibration(700, 443, 1786)


def test_calibration_path_is_relative_to_the_config():
    raw = yamlio.load_file(HAND)
    assert calibration_path(raw, str(HAND)) == HAND.parent / "hand.calibration.yaml"


@pytest.mark.parametrize("text, message, line", [
    ("servos:\n  1: {zero_ticks: 700, min_ticks: 900, max_ticks: 800}\n", "min_ticks (900) must be below", 2),
    ("servos:\n  1: {zero_ticks: 100, min_ticks: 500, max_ticks: 800}\n", "zero_ticks (100) must lie within", 2),
    ("servos:\n  1: {zero_ticks: 600, min_ticks: 500, max_ticks: 800, offset: 3}\n", "unknown field 'offset'", 2),
    ("servos:\n  one: {zero_ticks: 600, min_ticks: 500, max_ticks: 800}\n", "must be an integer servo id", 2),
    ("servos:\n  1: {zero_ticks: 600.5, min_ticks: 500, max_ticks: 800}\n", "zero_ticks must be an integer", 2),
    ("format: 2\nservos: {}\n", "format 2 is not supported", 1),
    ("servos:\n  1: {zero_ticks: 600, min_ticks: 500}\n", "missing required field 'max_ticks'", 2),
    ("servos:\n  1: {zero_ticks: 600, min_ticks: 500, max_ticks: 800}\n  2: {zero_ticks: 600, min_ticks: 500, "
     "max_ticks: 800}\n  9: {zero_ticks: 600, min_ticks: 500, max_ticks: 800}\n", "servo 9 is not a servo", 4),
])
def test_bad_calibrations_name_file_and_line(text, message, line):
    with pytest.raises(UserError) as info:
        parse_calibration(yamlio.loads(text, "c.yaml"), "c.yaml", expected_ids=[1, 2])
    assert message in str(info.value)
    assert str(info.value).startswith(f"c.yaml:{line}:")


def test_missing_servo_is_named():
    with pytest.raises(UserError, match=r"no calibration for servo\(s\) 2"):
        parse_calibration(yamlio.loads("servos:\n  1: {zero_ticks: 6, min_ticks: 5, max_ticks: 8}\n", "c"), "c", [1, 2])


def test_save_round_trips_and_leaves_no_temp_files(tmp_path):
    cal = Calibration({2: ServoCalibration(10, -5, 20), 1: ServoCalibration(700, 400, 1800)}, method="auto")
    path = tmp_path / "hand.calibration.yaml"
    path.write_text("old\n")
    save_calibration(cal, path, comments={1: "thumb.cmc"}, header="measured today")
    text = path.read_text()
    assert text.startswith("# measured today\n") and "# thumb.cmc" in text
    back = load_calibration(path, [1, 2])
    assert back.servos == cal.servos and back.method == "auto"
    assert os.listdir(tmp_path) == ["hand.calibration.yaml"]


def test_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "c.yaml"
    path.write_text("the old calibration\n")

    def broken_fsync(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(calmod.os, "fsync", broken_fsync)
    with pytest.raises(UserError, match="No space left"):
        save_calibration(Calibration({1: ServoCalibration(1, 0, 2)}), path)
    assert path.read_text() == "the old calibration\n"
    assert os.listdir(tmp_path) == ["c.yaml"]


def test_refuses_to_save_an_inconsistent_calibration(tmp_path):
    with pytest.raises(UserError, match="min_ticks"):
        save_calibration(Calibration({1: ServoCalibration(5, 9, 2)}), tmp_path / "c.yaml")
    assert not (tmp_path / "c.yaml").exists()


def test_format_is_stable_and_sorted():
    cal = Calibration({3: ServoCalibration(1, 0, 2), 1: ServoCalibration(5, 4, 6)})
    text = format_calibration(cal)
    assert text.index("  1:") < text.index("  3:")
