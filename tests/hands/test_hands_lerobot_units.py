"""LeRobot's motor names and normalised values as a unit: `pose --units lerobot` writes the ticks
LeRobot's FeetechMotorsBus would write, and so does the Python API (`LeRobotUnits`).

The expected ticks are LeRobot 0.4.4's own (``FeetechMotorsBus._unnormalize`` on the owner's file,
tools/lerobot_units_check.py prints them); the check against LeRobot's code itself is
test_hands_lerobot_units_check.py, which needs a Python with LeRobot.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from controller.cli import main
from controller.play.config import load_play_setup
from controller.transmission.lerobot_units import LeRobotUnits, MotorUnit, NormMode

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "configs" / "hopejr-right.yaml"
OWNER = ROOT / "tests" / "data" / "lerobot" / "hopejr_right.json"
# LeRobot 0.4.4, FeetechMotorsBus._unnormalize with the owner's file (RANGE_0_100, drive_mode, clamp)
LEROBOT_TICKS = {("index_radial_flexor", 50.0): 573, ("thumb_cmc", 20.0): 408, ("thumb_mcp", 20.0): 714,
                 ("ring_pip_dip", 0.4): 846, ("index_ulnar_flexor", 130.0): 97, ("pinky_radial_flexor", -12.5): 233,
                 ("middle_pip_dip", 33.333): 456, ("thumb_dip", 99.99): 188}


def _pose(args: list[str], capsys) -> tuple[int, dict, str]:
    code = main(["pose", "--units", "lerobot", *args, "--hand", str(HAND), "--calibration", str(OWNER),
                 "--dry-run", "--goals-json", "-"])
    out = capsys.readouterr()
    return code, json.loads(out.out) if code == 0 else {}, out.err


def test_pose_writes_lerobots_ticks_for_the_named_motors(capsys) -> None:
    code, doc, err = _pose(["index_radial_flexor=50 thumb_cmc=20"], capsys)
    assert code == 0, err
    assert doc["goals"]["5"] == LEROBOT_TICKS[("index_radial_flexor", 50.0)]
    assert doc["goals"]["1"] == LEROBOT_TICKS[("thumb_cmc", 20.0)]
    rest = load_play_setup(HAND, OWNER).mapping.zero_ticks
    assert all(doc["goals"][str(sid)] == rest[sid - 1] for sid in range(2, 17) if sid != 5)   # the open hand
    assert math.isclose(doc["joints"]["thumb.cmc"], -20 + 0.2 * 80, abs_tol=0.3)     # 20 % of its range
    assert "outside the hand config's joint range" in err                           # index.abd, as LeRobot allows


def test_every_value_lerobot_gives(capsys) -> None:
    words = [f"{name}={value}" for name, value in LEROBOT_TICKS]
    code, doc, err = _pose(words, capsys)
    assert code == 0, err
    ids = {u.name: u.servo_id for u in LeRobotUnits.for_mapping(load_play_setup(HAND, OWNER).mapping).motors.values()}
    for (name, _value), ticks in LEROBOT_TICKS.items():
        assert abs(doc["goals"][str(ids[name])] - ticks) <= 1, name


@pytest.mark.parametrize(("words", "message"), [
    (["index_knuckle=50"], "unknown LeRobot motor 'index_knuckle' for this hand; its motors: thumb_cmc, "),
    (["thumb_cmc=lots"], "expected a number"),
    (["thumb_cmc=nan"], "expected a finite value"),
    (["thumb_cmc"], "is not MOTOR=VALUE"),
    (["thumb_cmc=1 thumb_cmc=2"], "thumb_cmc is given twice"),
])
def test_bad_values_are_one_line(capsys, words: list[str], message: str) -> None:
    code, _doc, err = _pose(words, capsys)
    assert code == 1
    assert message in err.strip().splitlines()[-1] and "Traceback" not in err


def test_held_on_the_loop_the_ticks_stay_lerobots(capsys) -> None:
    """Held by the realtime loop (dry run): after the ramp every goal line carries LeRobot's ticks."""
    code = main(["pose", "--units", "lerobot", "index_radial_flexor=50", "thumb_cmc=20", "--hand", str(HAND),
                 "--calibration", str(OWNER), "--dry-run", "--hold", "3"])
    out = capsys.readouterr().out
    assert code == 0
    goals = [dict(item.split(":") for item in line.split("goal ", 1)[1].split()) for line in out.splitlines()
             if " goal " in line]
    held = [g for g in goals if g["5"] == "573" and g["1"] == "408"]
    assert len(held) >= 250                                    # most of the 3 s hold at 100 Hz


def test_the_python_api_is_the_same_unit() -> None:
    units = LeRobotUnits.for_mapping(load_play_setup(HAND, OWNER).mapping)
    assert units.goals({"index_radial_flexor": 50, "thumb_cmc": 20}) == {5: 573, 1: 408}
    values = units.values({5: 573, 1: 408, 2: 842})
    assert math.isclose(values["index_radial_flexor"], 100 * (573 - 236) / (911 - 236), abs_tol=1e-9)
    assert values["thumb_mcp"] == pytest.approx(0.0, abs=1e-12)       # drive_mode 1: range_max is 0
    with pytest.raises(Exception, match="expected a finite LeRobot value"):
        units.goals({"thumb_cmc": float("inf")})


def test_the_other_norm_modes_and_drive_mode() -> None:
    """RANGE_M100_100 and DEGREES as motors_bus.py computes them (clamp, flip, truncation)."""
    m = MotorUnit("x", 1, NormMode.RANGE_M100_100, 0, 1000, 3000, 4096)
    assert [m.ticks(v) for v in (-150, -100, 0, 50, 100)] == [1000, 1000, 2000, 2500, 3000]
    flipped = MotorUnit("x", 1, NormMode.RANGE_M100_100, 1, 1000, 3000, 4096)
    assert flipped.ticks(50) == 1500 and flipped.value(1500) == pytest.approx(50.0)
    deg = MotorUnit("x", 1, NormMode.DEGREES, 1, 1000, 3000, 4096)
    assert deg.ticks(90) == int(90 * 4095 / 360 + 2000)              # neither flipped nor clamped
    assert deg.value(deg.ticks(90)) == pytest.approx(90, abs=360 / 4095)


def test_a_hand_without_lerobot_names(capsys) -> None:
    code = main(["pose", "--units", "lerobot", "thumb_cmc=20", "--dry-run"])
    assert code == 1
    assert "no servo has a `lerobot:` name" in capsys.readouterr().err
