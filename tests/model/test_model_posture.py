"""Posture letters from angles (thresholds as fractions of each joint's range) and the final: check."""
from __future__ import annotations

import textwrap
from pathlib import Path

from controller.formats import yamlio
from controller.model.pose import Pose
from controller.model.posture import BENT_FROM, STRAIGHT_BELOW, check_final, classify_finger, classify_hand
from controller.motion.gesture import parse_gesture
from controller.names import CHANNEL_INDEX

ROOT = Path(__file__).resolve().parents[2]


def posture(hand, **angles: float) -> list[float]:
    theta = [0.0] * 15
    for name, value in angles.items():
        theta[CHANNEL_INDEX[name.replace("_", ".")]] = value
    return theta


def test_letters_of_a_long_finger(hand) -> None:
    tmax = hand.theta_max_deg
    assert classify_finger("index", posture(hand), tmax) == "E"
    assert classify_finger("index", posture(hand, index_mcp=80, index_pip=90, index_dip=60), tmax) == "F"
    assert classify_finger("index", posture(hand, index_pip=95, index_dip=63), tmax) == "H"
    assert classify_finger("index", posture(hand, index_mcp=70), tmax) == "T"
    assert classify_finger("index", posture(hand, index_mcp=40, index_pip=40), tmax) == "?"   # half-way
    assert classify_finger("index", posture(hand, index_mcp=-15, index_pip=-5), tmax) == "E"  # hyperextended


def test_thresholds_are_fractions_of_each_joints_range(hand) -> None:
    tmax = hand.theta_max_deg
    mcp_max = tmax[CHANNEL_INDEX["index.mcp"]]
    just_straight = STRAIGHT_BELOW * mcp_max - 1e-9
    assert classify_finger("index", posture(hand, index_mcp=just_straight), tmax) == "E"
    assert classify_finger("index", posture(hand, index_mcp=STRAIGHT_BELOW * mcp_max), tmax) == "?"
    assert classify_finger("index", posture(hand, index_mcp=BENT_FROM * mcp_max), tmax) == "T"


def test_thumb_letters(hand) -> None:
    tmax = hand.theta_max_deg
    assert classify_finger("thumb", posture(hand), tmax) == "E"
    assert classify_finger("thumb", posture(hand, thumb_cmc=38, thumb_mcp=53, thumb_ip=65), tmax) == "F"
    assert classify_hand(posture(hand), tmax) == dict.fromkeys(("thumb", "index", "middle", "ring", "little"), "E")


def test_check_final_reports_a_mismatch_at_the_final_line(hand) -> None:
    text = textwrap.dedent("""\
        name: wrong
        final: {index: E, middle: F}
        channels:
          index.mcp: [{shape: linear, to: 0.8, duration: 1}]
          index.pip: [{shape: linear, to: 0.8, duration: 1}]
        """)
    g = parse_gesture(yamlio.loads(text, "w.yaml"), "w.yaml", hand)
    problems = [str(p) for p in check_final(g, Pose(hand, g.given), hand)]
    assert len(problems) == 2
    assert problems[0].startswith("w.yaml:2: final posture of the index is F (flexed: mcp 7")
    assert problems[0].endswith("but final: says E (extended)")
    assert problems[1].startswith("w.yaml:2: final posture of the middle is E (extended: mcp 0°, pip 0°, dip 0°)")
