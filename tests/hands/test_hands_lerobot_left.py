"""HopeJr's left hand is LeRobot's own left build: `handctl mirror` follows the maker's data
(`servos.other_side`) where the config carries it, and plain flipping where it does not."""
from __future__ import annotations

from pathlib import Path

from controller.cli import main
from controller.play.config import load_play_setup

ROOT = Path(__file__).resolve().parents[2]
RIGHT, LEFT = ROOT / "configs" / "hopejr-right.yaml", ROOT / "configs" / "hopejr-left.yaml"
# lerobot hope_jr_hand.py LEFT_HAND_INVERSIONS (pinky_pip_dip commented out), by name
LEFT_INVERSIONS = {"thumb_cmc", "thumb_mcp", "thumb_dip", "index_radial_flexor", "index_pip_dip",
                   "middle_radial_flexor", "middle_pip_dip", "ring_radial_flexor", "ring_pip_dip",
                   "pinky_radial_flexor"}


def _reversed(path: Path) -> set[str]:
    return {s.lerobot_name for s in load_play_setup(path).specs if s.direction < 0}


def test_the_shipped_left_hand_has_lerobots_inversions() -> None:
    assert _reversed(LEFT) == LEFT_INVERSIONS
    assert load_play_setup(LEFT).hand.side.value == "left"


def test_mirror_uses_the_makers_left_data(tmp_path: Path) -> None:
    out = tmp_path / "left.yaml"
    assert main(["mirror", str(RIGHT), "--out", str(out)]) == 0
    assert _reversed(out) == LEFT_INVERSIONS
    mirrored, shipped = load_play_setup(out), load_play_setup(LEFT)
    assert mirrored.calibration.servos == shipped.calibration.servos
    back = tmp_path / "right.yaml"
    assert main(["mirror", str(out), "--out", str(back)]) == 0
    assert _reversed(back) == _reversed(RIGHT)
    assert load_play_setup(back).calibration.servos == load_play_setup(RIGHT).calibration.servos


def test_without_the_makers_data_mirror_flips_every_servo(tmp_path: Path) -> None:
    """Dropping `other_side` gives what the old mirror gave: differing from LeRobot on 2, 3, 4, 13."""
    text = "\n".join(line for line in RIGHT.read_text().splitlines() if "other_side:" not in line)
    plain = tmp_path / "hopejr-plain.yaml"
    plain.write_text(text.replace("calibration: hopejr-right.calibration.yaml",
                                  f"calibration: {ROOT / 'configs' / 'hopejr-right.calibration.yaml'}"))
    out = tmp_path / "left.yaml"
    assert main(["mirror", str(plain), "--out", str(out)]) == 0
    ids = {s.lerobot_name: s.id for s in load_play_setup(out).specs}
    assert {ids[n] for n in _reversed(out) ^ LEFT_INVERSIONS} == {2, 3, 4, 13}


def test_a_bad_other_side_is_one_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(RIGHT.read_text().replace("reversed: [1, 2, 4,", "reversed: [1, 99, 4,").replace(
        "calibration: hopejr-right.calibration.yaml", f"calibration: {ROOT / 'configs' / 'hopejr-right.calibration.yaml'}"))
    assert main(["validate", str(bad)]) == 1
    captured = capsys.readouterr()
    assert "servos.other_side.reversed[1] is 99; expected a servo id of servos.list" in captured.out + captured.err
