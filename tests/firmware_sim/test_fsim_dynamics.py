"""Servo dynamics on fixed simulated steps: speed limits, trapezoid profiles, modes, limits."""
from __future__ import annotations

import math

import dynamixel_sdk as dxl
import pytest
from fsim_helpers import dxl_port

from firmware_sim import Emulator

OK = dxl.COMM_SUCCESS
XL330_TPS = 445 * 0.229 * 4096 / 60          # velocity limit 445 × 0.229 rpm → ticks/s


@pytest.fixture()
def rig():
    with Emulator(protocol="dynamixel", model="XL330-M288", ids=[1, 2], step_mode=True) as emu:
        with dxl_port(emu.port) as (p, ph):
            yield emu, p, ph


def _pos(ph, p, sid: int) -> int:
    value, result, _ = ph.read4ByteTxRx(p, sid, 132)
    assert result == OK
    return value - (1 << 32) if value >= 1 << 31 else value


def test_reaches_goal_in_the_time_its_speed_allows(rig) -> None:
    emu, p, ph = rig
    assert ph.write1ByteTxRx(p, 1, 64, 1) == (OK, 0)
    start = _pos(ph, p, 1)
    assert ph.write4ByteTxRx(p, 1, 116, start + 2000) == (OK, 0)
    need = 2000 / XL330_TPS                                   # ≈ 0.288 s
    emu.advance(need * 0.5)
    half = _pos(ph, p, 1) - start
    assert abs(half - 1000) < 40                              # not instant: half-way at half the time
    assert ph.read1ByteTxRx(p, 1, 122)[0] == 1                # Moving
    vel = ph.read4ByteTxRx(p, 1, 128)[0]
    assert abs(vel - 445) <= 1                                # present velocity at the limit (0.229 rpm units)
    emu.advance(need * 0.5 + 0.02)
    assert _pos(ph, p, 1) == start + 2000
    assert ph.read1ByteTxRx(p, 1, 122)[0] == 0
    assert ph.read1ByteTxRx(p, 1, 123)[0] & 0x01              # in position


def test_trapezoid_profile_timing(rig) -> None:
    emu, p, ph = rig
    assert ph.write4ByteTxRx(p, 1, 112, 100) == (OK, 0)       # profile velocity 22.9 rpm
    assert ph.write4ByteTxRx(p, 1, 108, 50) == (OK, 0)        # profile acceleration
    assert ph.write1ByteTxRx(p, 1, 64, 1) == (OK, 0)
    start = _pos(ph, p, 1)
    v = 100 * 0.229 * 4096 / 60                                # ticks/s
    a = 50 * 214.577 * 4096 / 3600                             # ticks/s^2
    dist = 1500
    t_total = dist / v + v / a                                 # trapezoid: cruise + one ramp
    assert ph.write4ByteTxRx(p, 1, 116, start + dist) == (OK, 0)
    ramp = v / a
    emu.advance(ramp / 2)
    early = _pos(ph, p, 1) - start
    assert abs(early - 0.5 * a * (ramp / 2) ** 2) < 15        # accelerating: s = a t²/2
    emu.advance(t_total - ramp / 2 - 0.05)
    assert 0 < dist - (_pos(ph, p, 1) - start) < 0.5 * a * 0.05 ** 2 + v * 0.01 + 5
    emu.advance(0.06)
    assert _pos(ph, p, 1) == start + dist
    assert ph.read1ByteTxRx(p, 1, 123)[0] & 0x30 == 0x30        # trapezoidal profile type


def test_torque_off_means_no_motion(rig) -> None:
    emu, p, ph = rig
    start = _pos(ph, p, 2)
    assert ph.write4ByteTxRx(p, 2, 116, start + 1500) == (OK, 0)
    emu.advance(1.0)
    assert _pos(ph, p, 2) == start
    assert ph.read1ByteTxRx(p, 2, 122)[0] == 0


def test_goal_moves_within_position_limits(rig) -> None:
    emu, p, ph = rig
    assert ph.write4ByteTxRx(p, 1, 48, 3000) == (OK, 0)       # max position limit
    assert ph.write4ByteTxRx(p, 1, 52, 1000) == (OK, 0)       # min position limit
    assert ph.write1ByteTxRx(p, 1, 64, 1) == (OK, 0)
    assert ph.write4ByteTxRx(p, 1, 116, 3000) == (OK, 0)      # the limit itself is a goal
    emu.advance(1.0)
    assert _pos(ph, p, 1) == 3000
    assert ph.write4ByteTxRx(p, 1, 116, 10) == (OK, dxl.ERRNUM_DATA_LIMIT)   # outside: refused
    emu.advance(1.0)
    assert _pos(ph, p, 1) == 3000                              # (test_fsim_xseries_rules.py)


def test_velocity_mode(rig) -> None:
    emu, p, ph = rig
    assert ph.write1ByteTxRx(p, 1, 11, 1) == (OK, 0)          # velocity mode
    assert ph.write1ByteTxRx(p, 1, 64, 1) == (OK, 0)
    start = _pos(ph, p, 1)
    assert ph.write4ByteTxRx(p, 1, 104, (-200) & 0xFFFFFFFF) == (OK, 0)
    emu.advance(0.5)
    moved = _pos(ph, p, 1) - start
    assert math.isclose(moved, -200 * 0.229 * 4096 / 60 * 0.5, rel_tol=0.02)


def test_current_based_position_limits_torque_without_a_hand(rig) -> None:
    emu, p, ph = rig
    assert ph.write1ByteTxRx(p, 1, 11, 5) == (OK, 0)          # current-based position
    assert ph.write2ByteTxRx(p, 1, 102, 200) == (OK, 0)
    assert ph.write1ByteTxRx(p, 1, 64, 1) == (OK, 0)
    start = _pos(ph, p, 1)
    assert ph.write4ByteTxRx(p, 1, 116, start + 5000) == (OK, 0)   # multi-turn in this mode: no clamp
    emu.advance(1.0)
    assert _pos(ph, p, 1) == start + 5000                       # a free shaft needs no current
    assert emu.servo(1)["present_current"] == 0
