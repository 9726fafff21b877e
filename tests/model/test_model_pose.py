"""The pose pipeline: kinematics, the dip rule, constraints; tick == vectorized; feasibility."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from floats import tied_rows
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from controller.model.hand import loads_hand
from controller.model.pose import DIP_RATIO, Pose
from controller.names import CHANNEL_INDEX, CHANNELS

ROOT = Path(__file__).resolve().parents[2]


I = CHANNEL_INDEX
u_rows = arrays(np.float64, (15,), elements=st.floats(0.0, 1.0))


def test_dip_follows_two_thirds_of_pip_where_the_motion_has_no_dip(hand) -> None:
    pose = Pose(hand, {"index.mcp", "index.pip"})
    u = list(hand.u0)
    u[I["index.pip"]] = 2 / 3
    u[I["middle.pip"]] = 0.8
    u[I["index.dip"]] = 0.9          # ignored: the motion does not write index.dip
    theta, active = pose.theta_deg_tick(u)
    assert theta[I["index.pip"]] == pytest.approx(76.1505, abs=1e-4)
    assert theta[I["index.dip"]] == DIP_RATIO * theta[I["index.pip"]]
    assert theta[I["middle.dip"]] == DIP_RATIO * theta[I["middle.pip"]]
    assert theta[I["thumb.ip"]] == 0.0   # the thumb has no dip rule
    assert active == ()


def test_a_written_dip_channel_is_used_as_given(hand) -> None:
    pose = Pose(hand, {"index.dip"})
    u = list(hand.u0)
    u[I["index.dip"]] = 0.9
    u[I["index.pip"]] = 0.5
    theta, _ = pose.theta_deg_tick(u)
    assert theta[I["index.dip"]] == pytest.approx(hand.kinematics.theta_deg_tick(u)[I["index.dip"]])
    assert theta[I["index.dip"]] != pytest.approx(DIP_RATIO * theta[I["index.pip"]])
    assert pose.ruled_fingers == ("middle", "ring", "little")


@settings(max_examples=200, deadline=None)
@given(st.lists(u_rows, min_size=1, max_size=8), st.sets(st.sampled_from(CHANNELS)))
def test_tick_and_vectorized_agree_and_the_output_is_feasible(hand, rows, given_channels) -> None:
    pose = Pose(hand, given_channels)
    U = np.array(rows)
    theta, active = pose.theta_deg_many(U)
    # the paths' θ* differ by numpy's SIMD asin vs libm's: a constraint flag may differ only at a tie
    lo, hi = hand.theta_min_deg, hand.theta_max_deg
    tied = tied_rows(pose.desired_many(U), theta, lo, hi)
    for k, u in enumerate(rows):
        tick, names = pose.theta_deg_tick(list(u))
        assert np.max(np.abs(np.array(tick) - theta[k])) <= 1e-9
        if not (tied[k] or tied_rows(pose.desired_tick(list(u)), tick, lo, hi)[0]):
            assert set(names) == set(pose.active_names(active[k]))
        assert hand.constraints.violations(tick) == []
        for f in pose.ruled_fingers:
            assert tick[I[f"{f}.dip"]] == pytest.approx(DIP_RATIO * tick[I[f"{f}.pip"]], abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(u_rows)
def test_the_pipeline_is_idempotent_on_its_own_output(hand, u) -> None:
    pose = Pose(hand, frozenset())
    theta, _ = pose.theta_deg_tick(list(u))
    again, _active = pose.theta_deg_tick(pose.u_from_theta_tick(theta))
    # Equal up to round-off (the kinematics' u -> θ -> u round trip is exact to a few ulps; the
    # constraint engine may report a bound as active for a clamp of one ulp, so `active` is not compared).
    assert np.max(np.abs(np.array(again) - np.array(theta))) <= 1e-7
    assert np.max(np.abs(np.array(again) - np.array(pose.desired_tick(pose.u_from_theta_tick(theta))))) <= 1e-7


def test_a_feasible_posture_comes_out_unchanged(hand) -> None:
    pose = Pose(hand, frozenset())
    u = list(hand.u0)
    u[I["index.mcp"]] = 8 / 11
    u[I["ring.pip"]] = 0.6
    theta, active = pose.theta_deg_tick(u)
    assert theta == pose.desired_tick(u) and active == ()


def test_when_constraints_stop_a_pip_the_dip_follows_the_stopped_pip(hand, root) -> None:
    text = (root / "configs" / "hand.yaml").read_text()
    text = text.replace("  list:\n", "  list:\n    - {joint: index.pip, by: middle.pip, hi: [[-10, 38], [0, 40], [110, 60]], "
                                      "name: pip-held}\n", 1)
    held = loads_hand(text, "held.yaml")
    pose = Pose(held, {"index.pip"})
    u = list(held.u0)
    u[I["index.pip"]] = 0.9          # asks ~101°, the coupling allows 40° with the middle straight
    theta, active = pose.theta_deg_tick(u)
    assert theta[I["index.pip"]] == pytest.approx(40.0)
    assert theta[I["index.dip"]] == pytest.approx(DIP_RATIO * 40.0)
    assert "pip-held" in active
    many, act = pose.theta_deg_many(np.array([u]))
    assert many[0] == pytest.approx(theta)
    assert act[0, held.constraints.index_of("pip-held")]
