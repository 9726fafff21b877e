"""Wire timing: bytes × 10 / baud plus Return Delay Time, computed (no wall-clock assertions)."""
from __future__ import annotations

import dynamixel_sdk as dxl
import pytest
from fsim_helpers import dxl_port

from firmware_sim import Emulator
from firmware_sim.server import wire_schedule


def test_schedule_of_a_sync_read_at_1_mbps() -> None:
    byte_s = 10 / 1_000_000
    replies = [(250 * 2e-6, 0.0, b"r" * 15), (250 * 2e-6, 0.0, b"s" * 15)]   # default Return Delay 250
    (t1, c1), (t2, c2) = wire_schedule(replies, 14, byte_s)
    assert t1 == pytest.approx(14e-5 + 500e-6 + 15e-5)
    assert t2 == pytest.approx(t1 + 500e-6 + 15e-5)
    assert (c1, c2) == (b"r" * 15, b"s" * 15)


def test_dropped_reply_takes_no_wire_time_and_late_holds_up_the_next() -> None:
    out = wire_schedule([(0.0, 0.0, b""), (0.0, 0.05, b"ab"), (0.0, 0.0, b"cd")], 0, 0.0)
    assert out == [(0.05, b"ab"), (0.05, b"cd")]


def test_without_wire_timing_everything_is_immediate() -> None:
    assert wire_schedule([(0.0, 0.0, b"x"), (0.0, 0.0, b"y")], 40, 0.0) == [(0.0, b"x"), (0.0, b"y")]


def test_wire_timed_emulator_still_serves_the_sdk() -> None:
    with Emulator(protocol="dynamixel", ids=[1, 2, 3], wire_timing=True) as emu, dxl_port(emu.port) as (p, ph):
        for sid in (1, 2, 3):
            assert ph.write1ByteTxRx(p, sid, 9, 0)[0] == dxl.COMM_SUCCESS      # Return Delay 0
        gsr = dxl.GroupSyncRead(p, ph, 132, 4)
        for sid in (1, 2, 3):
            gsr.addParam(sid)
        assert gsr.txRxPacket() == dxl.COMM_SUCCESS
        assert ph.ping(p, 2) == (1200, 0, 0)


@pytest.mark.parametrize("wire", [False, True])
def test_physics_waits_for_the_wires_quiet_time(wire: bool) -> None:
    """With wire timing physics steps only while replies are queued and the last is >= 0.8 ms away
    (never into a reply the client waits on, never on an idle line); without it, whenever no request
    is waiting."""
    import select
    import time

    from firmware_sim.options import SimOptions
    from firmware_sim.server import WIRE_PHYSICS_LEAD_S, Server

    server = Server(SimOptions(protocol="dynamixel", ids=[1], wire_timing=wire))
    try:
        idle = select.poll()
        idle.register(server.master, select.POLLIN)
        assert server._quiet_for_physics(idle) is (not wire)          # idle line
        server.outq = [(time.monotonic() + 0.2 * WIRE_PHYSICS_LEAD_S, b"x")]
        assert server._quiet_for_physics(idle) is (not wire)          # the last reply is due soon
        server.outq = [(time.monotonic() + 5 * WIRE_PHYSICS_LEAD_S, b"x")]
        assert server._quiet_for_physics(idle) is True                # due far enough ahead
    finally:
        server.close()


def test_physics_waits_for_the_read_that_follows_a_sync_write() -> None:
    """A sync write gets no reply and the client's read usually follows at once: for FOLLOW_UP_S
    physics does not start (a step then would hold that read up); a packet with a reply, or a
    read that never comes, ends the wait."""
    import time

    from firmware_sim import dxl_codec as c
    from firmware_sim.options import SimOptions
    from firmware_sim.server import FOLLOW_UP_S, Server

    server = Server(SimOptions(protocol="dynamixel", ids=[1, 2], strict_baud=False))
    try:
        goals = bytes((116, 0, 4, 0, 1)) + (2100).to_bytes(4, "little") + bytes((2,)) + (2000).to_bytes(4, "little")
        read = bytes((132, 0, 4, 0, 1, 2))
        assert server._follow_up_left() == 0.0                       # nothing came yet
        before = time.monotonic()
        server._on_input(c.encode_instruction(c.BROADCAST_ID, c.SYNC_WRITE, goals))
        since = server.unanswered_at                                 # the read may be on its way
        assert since is not None and before <= since <= time.monotonic()
        server.unanswered_at = time.monotonic() + 60.0               # (a clock that cannot run out here)
        assert server._follow_up_left() > 60.0
        server._on_input(c.encode_instruction(c.BROADCAST_ID, c.SYNC_READ, read))
        assert server.stats["replies"] == 2
        assert server._follow_up_left() == 0.0                       # answered: physics may step
        server._on_input(c.encode_instruction(c.BROADCAST_ID, c.SYNC_WRITE, goals))
        time.sleep(FOLLOW_UP_S * 1.5)
        assert server._follow_up_left() == 0.0                       # no read came: the wait is over
    finally:
        server.close()
