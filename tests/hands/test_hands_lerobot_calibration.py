"""LeRobot's calibration files: `handctl import lerobot` then `export lerobot` gives the same file; a
LeRobot file is a calibration wherever one is read; what its fields mean (docs/hands.md "LeRobot").

tests/data/lerobot/hopejr_{right,left}.json were written by LeRobot 0.4.4 itself (its
MotorCalibration and draccus.dump, as HopeJrHand._save_calibration does) with ranges a HopeJr owner
could have recorded and drive_mode 1 on LeRobot's RIGHT_/LEFT_HAND_INVERSIONS.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from controller.cli import main
from controller.play.config import load_play_setup
from controller.transmission.calibration_file import load_calibration

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "lerobot"
HAND = {"right": ROOT / "configs" / "hopejr-right.yaml", "left": ROOT / "configs" / "hopejr-left.yaml"}


def _run(args: list[str], capsys) -> tuple[int, str]:
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("side", ["right", "left"])
def test_import_then_export_gives_the_same_file(tmp_path: Path, side: str, capsys) -> None:
    owner = DATA / f"hopejr_{side}.json"
    cal, back = tmp_path / "hand.calibration.yaml", tmp_path / "back.json"
    code, err = _run(["import", "lerobot", owner, "--hand", HAND[side], "--out", cal], capsys)
    assert code == 0, err
    assert f"wrote {cal} (16 servos from 16 LeRobot motors)" in err
    assert "drive_mode" not in err                      # the inversions agree with the config's directions
    code, err = _run(["export", "lerobot", "--hand", HAND[side], "--calibration", cal, "--out", back], capsys)
    assert code == 0, err
    assert back.read_bytes() == owner.read_bytes()      # byte for byte, as LeRobot writes it
    direct = tmp_path / "direct.json"                   # and from the LeRobot file itself
    assert main(["export", "lerobot", "--hand", str(HAND[side]), "--calibration", str(owner), "--out", str(direct)]) == 0
    assert direct.read_bytes() == owner.read_bytes()


def test_what_the_fields_mean(tmp_path: Path) -> None:
    """Limits = the range; zero (the open hand) = the end LeRobot's 0 stands for: range_max where
    drive_mode is 1; drive_mode and homing_offset are kept for the way back."""
    owner = json.loads((DATA / "hopejr_right.json").read_text())
    cal = load_calibration(DATA / "hopejr_right.json", list(range(1, 17)))
    for motor in owner.values():
        c = cal.servos[motor["id"]]
        assert (c.min_ticks, c.max_ticks) == (motor["range_min"], motor["range_max"])
        assert c.zero_ticks == (motor["range_max"] if motor["drive_mode"] else motor["range_min"])
        assert (c.lerobot.drive_mode, c.lerobot.homing_offset) == (motor["drive_mode"], motor["homing_offset"])
    assert cal.method == "manual"
    setup = load_play_setup(HAND["right"], DATA / "hopejr_right.json")      # accepted where a calibration is
    assert setup.mapping.limits()[5] == (owner["index_radial_flexor"]["range_min"],
                                         owner["index_radial_flexor"]["range_max"])


def test_homing_offset_and_an_edited_range_come_back(tmp_path: Path, capsys) -> None:
    owner = json.loads((DATA / "hopejr_right.json").read_text())
    owner["thumb_pip"]["homing_offset"] = -1500
    owner["thumb_pip"]["range_max"] = 700
    src = tmp_path / "edited.json"
    src.write_text(json.dumps(owner, indent=4))
    cal, back = tmp_path / "c.yaml", tmp_path / "back.json"
    assert _run(["import", "lerobot", src, "--hand", HAND["right"], "--out", cal], capsys)[0] == 0
    assert "3: {zero_ticks: 251, min_ticks: 251, max_ticks: 700, lerobot: {drive_mode: 0, homing_offset: -1500}}" \
        in cal.read_text()
    assert _run(["export", "lerobot", "--hand", HAND["right"], "--calibration", cal, "--out", back], capsys)[0] == 0
    assert json.loads(back.read_text()) == owner


def test_a_handctl_calibration_exports_with_the_configs_directions(tmp_path: Path, capsys) -> None:
    out = tmp_path / "nominal.json"
    assert _run(["export", "lerobot", "--hand", HAND["right"], "--out", out], capsys)[0] == 0
    doc = json.loads(out.read_text())
    inverted = {name for name, m in doc.items() if m["drive_mode"] == 1}
    assert inverted == {"thumb_mcp", "thumb_dip", "index_ulnar_flexor", "middle_ulnar_flexor", "ring_ulnar_flexor",
                        "ring_pip_dip", "pinky_ulnar_flexor", "pinky_pip_dip"}     # RIGHT_HAND_INVERSIONS
    assert [m["id"] for m in doc.values()] == list(range(1, 17))
    assert all(m["homing_offset"] == 0 for m in doc.values())


def test_validate_knows_a_lerobot_file(capsys) -> None:
    code = main(["validate", str(DATA / "hopejr_left.json")])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "ok (calibration)" in out.out + out.err


def _owner(tmp_path: Path, edit) -> Path:
    doc = json.loads((DATA / "hopejr_right.json").read_text())
    edit(doc)
    path = tmp_path / "owner.json"
    path.write_text(json.dumps(doc, indent=4))
    return path


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.__setitem__("index_knuckle", d.pop("index_radial_flexor")),
     "motor 'index_knuckle' is not a servo of"),
    (lambda d: d["thumb_pip"].__setitem__("id", 9),
     "motor middle_ulnar_flexor: id 9 is thumb_pip's too"),
    (lambda d: d["thumb_cmc"].__setitem__("id", 17), "motor thumb_cmc: id 17, but"),
    (lambda d: d.pop("pinky_pip_dip"), "no entry for motor(s) pinky_pip_dip"),
    (lambda d: d["ring_pip_dip"].__setitem__("range_min", 900), "range_min (900) must be below range_max (849)"),
    (lambda d: d["ring_pip_dip"].__setitem__("drive_mode", 2), "drive_mode"),
    (lambda d: d["ring_pip_dip"].__setitem__("gear", 2), "gear"),
    (lambda d: d["ring_pip_dip"].__setitem__("range_max", "far"), "range_max"),
])
def test_a_bad_file_is_one_line(tmp_path: Path, capsys, edit, message: str) -> None:
    src = _owner(tmp_path, edit)
    code, err = _run(["import", "lerobot", src, "--hand", HAND["right"], "--out", tmp_path / "c.yaml"], capsys)
    assert code == 1
    assert err.count("\n") == 1 and "Traceback" not in err
    assert message in err and str(src) in err
    assert not (tmp_path / "c.yaml").exists()


def test_a_drive_mode_against_the_config_is_said(tmp_path: Path, capsys) -> None:
    src = _owner(tmp_path, lambda d: d["index_radial_flexor"].__setitem__("drive_mode", 1))
    code, err = _run(["import", "lerobot", src, "--hand", HAND["right"], "--out", tmp_path / "c.yaml"], capsys)
    assert code == 0
    assert "motor index_radial_flexor: drive_mode 1, but in" in err and "LeRobot's 0 is its flexed end" in err
    cal = load_calibration(tmp_path / "c.yaml")
    assert cal.servos[5].zero_ticks == 236                  # the config's open end, not LeRobot's 0


def test_not_a_lerobot_file(tmp_path: Path, capsys) -> None:
    code, err = _run(["import", "lerobot", ROOT / "configs" / "hopejr-right.calibration.yaml", "--hand",
                      HAND["right"], "--out", tmp_path / "c.yaml"], capsys)
    assert code == 1 and "not a LeRobot calibration" in err
    code, err = _run(["import", "lerobot", DATA / "hopejr_right.json", "--hand", ROOT / "configs" / "hand.yaml",
                      "--out", tmp_path / "c.yaml"], capsys)
    assert code == 1 and "names no LeRobot motors" in err


def test_the_emulator_starts_a_hand_in_a_lerobot_calibration() -> None:
    """`firmware_sim --calibration CAL.json`: each shaft at the open end of its range."""
    from firmware_sim import Emulator

    owner = json.loads((DATA / "hopejr_right.json").read_text())
    with Emulator(protocol="feetech", hand=HAND["right"], calibration=DATA / "hopejr_right.json",
                  step_mode=True) as emu:
        for motor in owner.values():
            open_end = motor["range_max"] if motor["drive_mode"] else motor["range_min"]
            assert emu.servo(motor["id"])["shaft_ticks"] == pytest.approx(open_end, abs=0.5)
