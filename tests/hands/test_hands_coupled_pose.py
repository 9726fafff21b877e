"""A posture a coupled servo cannot form (HopeJr's pip+dip servos, dip = 2/3 pip) is said in one
line with the posture it forms instead: `pose` prints it, `Hand.set_pose` warns (`UnformablePosture`)."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

from controller import Hand
from controller.cli import main
from controller.play.config import load_play_setup
from controller.transmission import coupled
from controller.transmission.coupled import UnformablePosture

ROOT = Path(__file__).resolve().parents[2]
HOPEJR = ROOT / "configs" / "hopejr-right.yaml"
LINE = ("index.pip 0°, index.dip 30° cannot be formed: servo 7 moves them together (index.dip = 0.6667·index.pip); "
        "it forms index.pip 13.85°, index.dip 9.231°")


def test_pose_says_what_the_coupled_servo_forms_instead(capsys) -> None:
    assert main(["pose", "index.dip=30", "--hand", str(HOPEJR), "--dry-run", "--goals-json", "-"]) == 0
    captured = capsys.readouterr()
    assert f"handctl: note: {LINE}" in captured.err.splitlines()
    doc = json.loads(captured.out)
    q = 2 / 3 * 30 / (1 + 4 / 9)                 # least squares on the line dip = 2/3 pip
    assert doc["formed"] == pytest.approx({"index.pip": q, "index.dip": 2 / 3 * q}, abs=1e-9)
    setup = load_play_setup(HOPEJR)
    formed = [doc["formed"].get(c, doc["joints"][c]) for c in setup.hand.channels]
    assert setup.mapping.goal_ticks(formed)[setup.mapping.index_of(7)] == doc["goals"]["7"]   # what the ticks form


def test_a_posture_on_the_line_is_no_note(capsys) -> None:
    assert main(["pose", "index.pip=60", "--hand", str(HOPEJR), "--dry-run", "--goals-json", "-"]) == 0
    captured = capsys.readouterr()
    assert "cannot be formed" not in captured.err and "formed" not in json.loads(captured.out)


def test_the_check_by_itself() -> None:
    servos = coupled.coupled_servos(load_play_setup(HOPEJR).specs)
    assert [s.servo_id for s in servos] == [7, 10, 13, 16]
    assert coupled.unformable(servos, {"index.pip": 45.0, "index.dip": 30.0}) == []
    assert coupled.unformable(servos, {"index.dip": 30.0}) == []           # pip unknown: no claim
    off = coupled.unformable(servos, {"index.pip": 0.0, "index.dip": 30.0})
    assert [u.line() for u in off] == [LINE]
    assert coupled.from_info([s.as_info() for s in servos]) == servos
    assert coupled.from_info([{"id": 1}, {"id": 2, "joints": {"a.b": 0}}, "x", {"id": "z", "joints": {}}]) == ()
    assert coupled.from_info(None) == ()


def test_set_pose_on_a_local_hand_warns_with_what_it_forms() -> None:
    with Hand.open(hand=str(HOPEJR)) as hand:
        assert [c["id"] for c in hand.info()["coupled"]] == [7, 10, 13, 16]
        with pytest.warns(UnformablePosture) as seen:
            hand.set_pose({"index.dip": 30.0})
        assert [str(w.message) for w in seen] == [LINE]
        with warnings.catch_warnings():
            warnings.simplefilter("error", UnformablePosture)
            hand.set_pose({"thumb.mcp": 10.0})       # index still off its line, but not named: not said again
            hand.set_pose({"index.pip": 45.0, "index.dip": 30.0})
