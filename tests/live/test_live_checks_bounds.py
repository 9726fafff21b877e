"""Live commands with numbers no float can hold, NaN, infinities, bools and strings: always the
documented ValueError (docs/live.md), never an OverflowError, from the API and from the wire."""
from __future__ import annotations

import json
import math
from fractions import Fraction

import pytest
from live_helpers import HAND

from controller.live import checks, wire

CHANNELS = ("index.mcp", "index.pip")
HOSTILE = [10**400, -10**400, 2**1100, Fraction(10**400, 3), math.nan, math.inf, -math.inf, 1e308, -1e308,
           True, False, "10", "nan", None, [1.0], {"x": 1}, b"1", 1j]


@pytest.mark.parametrize("value", HOSTILE, ids=repr)
def test_every_hostile_number_is_a_value_error_naming_the_channel(value: object) -> None:
    for command in (checks.joint_command, checks.u_command):
        with pytest.raises(ValueError, match=r"^index\.mcp: ") as info:
            command({"index.mcp": value}, CHANNELS)
        assert len(str(info.value)) < 200 and "\n" not in str(info.value)
    if value is not None:                                    # None: no duration (the slew limit's pace)
        with pytest.raises(ValueError, match=r"^duration: "):
            checks.duration(value)
    with pytest.raises(ValueError, match=r"^rate_hz: "):
        checks.rate(value)


def test_in_range_values_pass_and_the_bounds_are_the_stated_ones() -> None:
    assert checks.joint_command({"index.mcp": 360, "index.pip": -360.0}, CHANNELS) == {0: 360.0, 1: -360.0}
    assert checks.u_command({"index.pip": Fraction(1, 2)}, CHANNELS) == {1: 0.5}
    assert checks.duration(3600) == 3600.0 and checks.rate(2000) == 2000.0
    for bad in (360.0001, -361):
        with pytest.raises(ValueError, match="out of range"):
            checks.joint_command({"index.mcp": bad}, CHANNELS)
    for call, bad in ((checks.duration, 3600.5), (checks.duration, 0), (checks.rate, 2000.5), (checks.rate, 0)):
        with pytest.raises(ValueError, match="out of range"):
            call(bad)


@pytest.mark.parametrize("field", ["joints", "u", "duration", "t"])
def test_a_400_digit_integer_from_the_network_is_a_rejected_message(field: str) -> None:
    huge = "1" + "0" * 400
    inner = '{"index.mcp": ' + huge + "}"
    if field in ("joints", "u"):
        text = '{"' + field + '": ' + inner + "}"
    else:
        text = '{"joints": {"index.mcp": 1.0}, "' + field + '": ' + huge + "}"
    json.loads(text)                                         # valid JSON: an int Python's json reads exactly
    with pytest.raises(wire.Rejected) as info:
        wire.parse_pose(text.encode(), CHANNELS)
    assert info.value.kind is wire.Malformed.BAD_VALUE


def test_set_pose_on_an_open_hand_refuses_an_integer_beyond_any_float() -> None:
    from controller import Hand
    from firmware_sim import Emulator

    with Emulator(protocol="dynamixel", hand=HAND) as emu, Hand.open(port=emu.port) as hand:
        for value in (10**400, math.nan, True, "40"):
            with pytest.raises(ValueError, match=r"index\.mcp"):
                hand.set_pose({"index.mcp": value})
        with pytest.raises(ValueError, match="duration"):
            hand.set_pose({"index.mcp": 10.0}, duration=10**400)
