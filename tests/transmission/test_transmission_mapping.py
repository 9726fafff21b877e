"""Tendon-pulley mapping: each conversion's round trip, the folded tick path, config errors."""
from __future__ import annotations

import math

import pytest
from floats import assert_ticks_agree
from hypothesis import given, settings
from hypothesis import strategies as st
from play_fakes import HAND, shipped_mapping

from controller.config.servos import parse_servos
from controller.errors import UserError
from controller.formats import yamlio
from controller.names import CHANNEL_INDEX, CHANNELS
from controller.transmission.calibration_file import Calibration, ServoCalibration
from controller.transmission.mapping import PulleyMap, RoutingMap, TendonMapping, TickMap

angles = st.lists(st.floats(-30.0, 120.0, allow_nan=False), min_size=15, max_size=15)


def random_specs_strategy():
    """A random routing per finger: each tendon crosses its joint and any proximal ones."""
    arm = st.floats(1.0, 20.0)

    @st.composite
    def build(draw):
        lines = ["servos:", "  defaults: {model: XL330-M288, pulley_radius_mm: 9.0}", "  list:"]
        for sid, name in enumerate(CHANNELS, start=1):
            finger, _ = name.split(".")
            own = CHANNEL_INDEX[name]
            joints = [c for c in CHANNELS if c.startswith(finger + ".") and CHANNEL_INDEX[c] < own]
            crossed = [j for j in joints if draw(st.booleans())] + [name]
            routing = ", ".join(f"{j}: {draw(arm):.4f}" for j in crossed)
            radius = draw(st.floats(4.0, 20.0))
            direction = draw(st.sampled_from([1, -1]))
            lines.append(f"    - {{id: {sid}, channel: {name}, routing: {{{routing}}}, "
                         f"pulley_radius_mm: {radius:.3f}, direction: {direction}}}")
        raw = yamlio.loads("\n".join(lines) + "\n", "random.yaml")
        specs = parse_servos(raw, "random.yaml")
        zero = draw(st.integers(-2000, 4000))
        # limits beyond any goal here (3 arms of 20 mm/rad at 120° on a 4 mm pulley: under 21,000 ticks)
        # and within the 16 turns a mapping takes (controller/formats/bounds.py)
        cal = Calibration({s.id: ServoCalibration(zero, zero - 30000, zero + 30000) for s in specs})
        return specs, cal

    return build()


@settings(max_examples=40, deadline=None)
@given(random_specs_strategy(), angles)
def test_each_stage_round_trips(specs_cal, theta):
    specs, cal = specs_cal
    routing, pulley, ticks = RoutingMap(specs), PulleyMap(specs), TickMap(specs, cal)
    e = routing.forward(theta)
    back = routing.inverse(e)
    assert all(math.isclose(a, b, abs_tol=1e-9) for a, b in zip(theta, back, strict=False))
    shaft = pulley.forward(e)
    assert all(math.isclose(a, b, abs_tol=1e-9) for a, b in zip(e, pulley.inverse(shaft), strict=False))
    t = ticks.forward(shaft)
    assert all(math.isclose(a, b, abs_tol=1e-9) for a, b in zip(shaft, ticks.inverse(t), strict=False))


@settings(max_examples=40, deadline=None)
@given(random_specs_strategy(), angles)
def test_folded_tick_path_equals_composition_and_inverts(specs_cal, theta):
    specs, cal = specs_cal
    m = TendonMapping(specs, cal)
    composed = m.ticks.forward(m.pulley.forward(m.routing.forward(theta)))
    folded = m.goal_ticks_float(theta)
    assert all(math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-7) for a, b in zip(composed, folded, strict=False))
    assert_ticks_agree(m.goal_ticks(theta), folded)     # goal_ticks sums in its own order: ±1 only at a .5
    back = m.theta_from_ticks(folded)
    assert all(math.isclose(a, b, abs_tol=1e-7) for a, b in zip(theta, back, strict=False))


@settings(max_examples=30, deadline=None)
@given(angles)
def test_rounding_error_of_feedback_is_within_one_tick(theta):
    """Rounded ticks back to angles: off by at most what half a tick per servo can explain."""
    m = shipped_mapping()
    back = m.theta_from_ticks(m.goal_ticks(theta))
    # half a tick of a 12 mm pulley is 0.0092 mm; the smallest arm 6 mm/rad → 0.09°, and the
    # forward substitution adds up to three servos' errors along a finger
    assert all(abs(a - b) < 0.5 for a, b in zip(theta, back, strict=False))


def test_shipped_numbers_match_the_routing():
    """index.mcp: 12.49 mm/rad on a 12 mm pulley: 90° → 1066 ticks above zero (700)."""
    m = shipped_mapping()
    theta = [0.0] * 15
    assert m.goal_ticks(theta) == list(m.zero_ticks)
    theta[CHANNEL_INDEX["index.mcp"]] = 90.0
    ticks = m.goal_ticks(theta)
    i = m.index_of(4)
    expected = 700 + 12.49 * (math.pi / 2) / 12.0 * 4096 / (2 * math.pi)
    assert ticks[i] == round(expected) == 1766
    # the FDS (servo 5) and FDP (servo 6) tendons cross the mcp too: they move with it
    assert ticks[m.index_of(5)] == round(700 + 12.1 * (math.pi / 2) / 12.0 * 4096 / (2 * math.pi))
    assert ticks[m.index_of(6)] > 700


def test_direction_minus_one_reels_in_with_lower_ticks():
    text = HAND.read_text().replace("{id: 4,  channel: index.mcp,  routing: {index.mcp: 12.49}}",
                                    "{id: 4,  channel: index.mcp,  routing: {index.mcp: 12.49}, direction: -1}")
    specs = parse_servos(yamlio.loads(text, "h.yaml"), "h.yaml")
    cal = Calibration({s.id: ServoCalibration(2000, 0, 4000) for s in specs})
    m = TendonMapping(specs, cal)
    theta = [0.0] * 15
    theta[CHANNEL_INDEX["index.mcp"]] = 45.0
    assert m.goal_ticks(theta)[m.index_of(4)] < 2000 < m.goal_ticks(theta)[m.index_of(5)]


def test_clamp_is_to_the_calibrated_limits():
    m = shipped_mapping()
    lo, hi = m.min_ticks, m.max_ticks
    ticks = [lo[0] - 50, hi[1] + 50, *list(m.zero_ticks[2:])]
    out, moved = m.clamp(ticks)
    assert out[0] == lo[0] and out[1] == hi[1] and out[2:] == list(m.zero_ticks[2:]) and moved == 2


def test_shipped_calibration_covers_the_joint_ranges():
    m = shipped_mapping()
    raw = yamlio.load_file(HAND)
    lo, hi = [], []
    for name in CHANNELS:
        finger, joint = name.split(".")
        spec = raw["fingers"][finger]["joints"][joint]
        lo.append(float(spec["min_deg"]))
        hi.append(float(spec["max_deg"]))
    assert m.range_problems(lo, hi) == []
    wide = [x + 40 for x in hi]
    assert any("servo 4" in p for p in m.range_problems(lo, wide))


BASE = """servos:
  defaults: {model: XL330-M288, pulley_radius_mm: 12.0}
  list:
"""


@pytest.mark.parametrize("entry, message, line", [
    ("    - {id: 1, channel: index.mcp, routing: {index.mcp: 10}}\n"
     "    - {id: 1, channel: index.pip, routing: {index.pip: 8}}\n", "servo id 1 is used twice", 5),
    ("    - {id: 1, channel: index.knuckle, routing: {index.mcp: 10}}\n", "unknown channel 'index.knuckle'", 4),
    ("    - {id: 1, channel: index.mcp, routing: {index.pip: 10}}\n", "distal to its own joint", 4),
    ("    - {id: 1, channel: index.pip, routing: {middle.mcp: 10, index.pip: 8}}\n", "another finger", 4),
    ("    - {id: 1, channel: index.mcp, routing: {index.mcp: 0}}\n", "must be > 0", 4),
    ("    - {id: 1, channel: index.mcp, routing: {index.mcp: .nan}}\n", "finite", 4),
    ("    - {id: 1, channel: index.mcp, routing: {index.mcp: 10}, direction: 2}\n", "direction must be 1 or -1", 4),
    ("    - {id: 1, channel: index.mcp, routing: {index.mcp: 10}, pulley: 3}\n", "unknown field 'pulley'", 4),
    ("    - {id: 1, channel: index.pip, routing: {index.mcp: 10}}\n", "must include its own joint", 4),
    ("    - {id: 1, channel: index.pip, routing: {index.mcp: 10, index.pip: 8}}\n", "has no servo of its own", 4),
    ("    - {id: 300, channel: index.mcp, routing: {index.mcp: 10}}\n", "id must be <= 252", 4),
])
def test_bad_servo_sections_name_file_and_line(entry, message, line):
    with pytest.raises(UserError) as info:
        parse_servos(yamlio.loads(BASE + entry, "bad.yaml"), "bad.yaml")
    assert message in str(info.value)
    assert str(info.value).startswith(f"bad.yaml:{line}:")


def test_missing_pulley_radius_without_defaults():
    text = "servos:\n  list:\n    - {id: 1, channel: index.mcp, routing: {index.mcp: 10}, model: X}\n"
    with pytest.raises(UserError, match="pulley_radius_mm"):
        parse_servos(yamlio.loads(text, "bad.yaml"), "bad.yaml")


def test_mapping_needs_every_servo_calibrated():
    raw = yamlio.load_file(HAND)
    specs = parse_servos(raw, str(HAND))
    cal = Calibration({1: ServoCalibration(700, 500, 900)}, source="cal.yaml")
    with pytest.raises(UserError, match=r"cal.yaml: calibration has no entry for servo\(s\) 2, 3"):
        TendonMapping(specs, cal)


def test_a_model_only_hand_says_why_it_cannot_play():
    with pytest.raises(UserError, match="no servos: section") as info:
        parse_servos(yamlio.loads("name: x\nfingers: {}\n", "small.yaml"), "small.yaml")
    assert str(info.value).startswith("small.yaml:1:")
