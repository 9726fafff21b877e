"""The hand model API other parts code against (docs/architecture.md "Hand model API")."""
from __future__ import annotations

import numpy as np
import pytest

from controller.model.hand import default_hand_path, load_hand
from controller.names import CHANNEL_INDEX, CHANNELS


@pytest.fixture(scope="module")
def hand():
    return load_hand(default_hand_path())


def test_arrays_have_one_value_per_channel(hand):
    for arr in (hand.u0, hand.theta_min_deg, hand.theta_max_deg, hand.max_speed_dps):
        assert arr.shape == (len(CHANNELS),)
        assert not arr.flags.writeable
    assert hand.u0[CHANNEL_INDEX["index.mcp"]] == pytest.approx(3 / 11)
    assert hand.theta_max_deg[CHANNEL_INDEX["index.pip"]] == 110


def test_other_sections_are_in_the_config(hand):
    assert hand.config.has_servos and hand.config.bus.protocol == "dynamixel"
    assert hand.source.endswith("hand.yaml")


def test_open_hand_is_zero_degrees_and_feasible(hand):
    theta = hand.kinematics.theta_deg(hand.u0)
    assert np.array_equal(theta, np.zeros(len(CHANNELS)))   # exact on any CPU: asin(sqrt(0)) = 0
    out, active = hand.constraints.apply_tick([0.0] * len(CHANNELS))
    assert out == [0.0] * len(CHANNELS) and active == ()


def test_tick_and_vectorized_paths_agree(hand):
    rng = np.random.default_rng(7)
    u = rng.uniform(0, 1, size=(200, len(CHANNELS)))
    theta = hand.kinematics.theta_deg(u)
    out, active = hand.constraints.apply(theta)
    for i in range(len(u)):
        th_tick = hand.kinematics.theta_deg_tick(list(u[i]))
        assert np.allclose(th_tick, theta[i], rtol=0, atol=1e-12)
        o, names = hand.constraints.apply_tick(list(theta[i]))
        assert np.allclose(o, out[i], rtol=0, atol=1e-12)
        assert names == tuple(hand.constraints.names[j] for j in np.nonzero(active[i])[0])
