"""The shipped gestures of issue 2: each loads cleanly, renders without constraint corrections, and
ends in the posture its `final:` field states; the paper's fig. 4 reaches the paper's numbers."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.model.pose import Pose
from controller.model.posture import check_final, classify_hand
from controller.motion.load import load_motion
from controller.motion.render import clips, render
from controller.names import CHANNEL_INDEX, FINGERS

ROOT = Path(__file__).resolve().parents[2]


SHIPPED = [
    "paper_fig4", "paper_fig5a", "paper_fig5b", "paper_fig5c", "paper_fig10", "paper_fig11_i_love_you",
    "paper_fig12_three", "three", "six", "eight",
    "one", "two", "four", "five", "nine", "ten",
]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_gesture_is_clean_feasible_and_ends_as_described(hand, root, name) -> None:
    g = load_motion(root / "gestures" / f"{name}.yaml", hand)
    assert g.warnings == []
    assert set(g.final) == set(FINGERS), "every shipped gesture states all five fingers' final posture"
    pose = Pose(hand, g.given)
    r = render(g, pose, rate=200)
    assert clips(r, tolerance_deg=1e-6) == []          # the constraints never had to hold a joint back
    for k in range(0, len(r.t), 25):
        assert hand.constraints.violations(r.theta[k]) == []
    assert check_final(g, pose, hand) == []
    assert classify_hand(r.theta[-1], hand.theta_max_deg) == g.final


def test_paper_fig4_reaches_the_papers_contractions_and_angles(hand, root) -> None:
    g = load_motion(root / "gestures" / "paper_fig4.yaml", hand)
    pose = Pose(hand, g.given)
    mcp, pip, dip = (CHANNEL_INDEX[f"index.{j}"] for j in ("mcp", "pip", "dip"))
    t1 = 1.2
    u1 = g.sample(t1)
    assert u1[mcp] == 8 / 11 and u1[pip] == 1 / 3
    theta1, _ = pose.theta_deg_tick(u1)
    assert theta1[mcp] == pytest.approx(70.31, abs=0.01) and theta1[pip] == 0.0
    end = g.sample(g.duration)
    assert end[mcp] == 17 / 22 and end[pip] == 2 / 3
    theta, _ = pose.theta_deg_tick(end)
    assert theta[mcp] == pytest.approx(73.88, abs=0.01)
    assert theta[pip] == pytest.approx(76.15, abs=0.01)
    assert theta[dip] == pytest.approx(2 / 3 * 76.15, abs=0.01)
    # Phase one: fast then slow (log); phase two: the pip's log slows down sooner than the mcp's power.
    ts = np.linspace(0, t1, 50)
    steps = np.diff(g.sample_many(ts)[:, mcp])
    assert np.all(steps > 0) and np.all(np.diff(steps) < 0)


def test_the_back_and_forth_gestures_end_where_they_start(hand, root) -> None:
    for name in ("paper_fig5a", "paper_fig5b", "paper_fig5c"):
        g = load_motion(root / "gestures" / f"{name}.yaml", hand)
        assert g.sample(0.0) == pytest.approx(g.sample(g.duration), abs=1e-15)
        assert max(g.sample_many(np.linspace(0, g.duration, 200))[:, CHANNEL_INDEX["index.mcp"]]) > 0.7
