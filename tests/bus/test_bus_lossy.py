"""A lossy line through the real vendor SDKs: what a sync read that loses a reply still gives.

A read that fails part-way raises BusError with ``partial``: the checked states of the servos that
did answer, so the loop can use them (issue 12, defect 6). Fast Sync Read is one packet whose
parts chain one CRC: a lost part makes the part right behind it uncheckable, the later ones are
checked again from the CRC bytes before them.
"""
from __future__ import annotations

import pytest

from controller.bus import open_bus
from controller.bus.base import BusError, StateField

IDS = list(range(1, 16))
FIELDS = (StateField.POSITION, StateField.LOAD, StateField.TEMPERATURE)


def _bus(protocol, emu, **kw):
    model = "XL330-M288" if protocol == "dynamixel" else "STS3215"
    return open_bus(protocol, emu.port, 1_000_000, IDS, models=model, warn=lambda m: None, **kw)


@pytest.mark.parametrize("fault", ["drop", "crc"])
def test_fast_sync_read_keeps_every_checked_part_after_a_lost_one(emulator, fault):
    emu = emulator("dynamixel", ids=IDS)
    with _bus("dynamixel", emu) as bus:
        assert bus.fast_read
        clean = bus.read_states(IDS, FIELDS)
        emu.inject(f"{fault}:id=5,count=1")
        with pytest.raises(BusError) as info:
            bus.read_states(IDS, FIELDS)
        err = info.value
        assert err.servo_id == 5
        # 5 lost; 6's CRC chains through 5's bytes, so it cannot be checked; all the others are
        assert sorted(err.partial) == [i for i in IDS if i not in (5, 6)]
        assert all(err.partial[i] == clean[i] for i in err.partial)
        assert bus.read_states(IDS, FIELDS) == clean          # the next read is whole again


@pytest.mark.parametrize("protocol, fast", [("dynamixel", False), ("feetech", None)])
def test_one_reply_per_servo_keeps_the_replies_before_the_lost_one(emulator, protocol, fast):
    emu = emulator(protocol, ids=IDS)
    kw = {"fast_read": fast} if protocol == "dynamixel" else {}
    with _bus(protocol, emu, **kw) as bus:
        clean = bus.read_states(IDS, FIELDS)
        emu.inject("drop:id=9,count=1")
        with pytest.raises(BusError) as info:
            bus.read_states(IDS, FIELDS)
        assert info.value.servo_id == 9
        partial = info.value.partial
        if protocol == "feetech":   # the driver takes every later packet it can check
            assert sorted(partial) == [i for i in IDS if i != 9]
        else:                       # the SDK's readRx reads past (and drops) the later ones
            assert sorted(partial) == list(range(1, 9))
        assert all(partial[i] == clean[i] for i in partial)
        assert bus.read_states(IDS, FIELDS) == clean


def test_a_lost_single_reply_is_a_timeout_not_a_port_fault(emulator):
    emu = emulator("dynamixel", ids=IDS)
    with _bus("dynamixel", emu) as bus:
        emu.inject("drop:id=3,count=1")
        with pytest.raises(BusError) as info:
            bus.read_states([3], FIELDS)
        assert info.value.kind == "timeout" and info.value.partial == {}
        assert bus.read_states([3], FIELDS)[3].id == 3


def test_play_rides_through_a_lossy_line(tmp_path):
    """Issue 12's lossy line (1 % of the replies dropped, 0.5 % corrupted, from the first byte) for
    about 10 s of play at 300 Hz: no stop, losses counted and retried, every goal within limits.
    (How many deadlines it meets is benchmarks/bench_lossy.py's business, not a test's.)"""
    import json
    from pathlib import Path

    from controller.cli import main
    from controller.play.config import load_play_setup
    from controller.play.recorder import goals_outside_limits

    root = Path(__file__).resolve().parents[2]
    stats, record = tmp_path / "stats.json", tmp_path / "record.csv"
    code = main(["play", str(root / "gestures" / "three.yaml"), "--rate", "300", "--loop", "4",
                 "--sim-faults", "drop:rate=0.01;crc:rate=0.005", "--stats", str(stats), "--record", str(record)])
    s = json.loads(stats.read_text())
    assert code == 0 and s["stop_reason"] == "finished", s
    assert s["lost_replies"] > 0 and s["retried_reads"] > 0 and s["bus_retries"] >= s["retried_reads"]
    assert goals_outside_limits(record, load_play_setup(None).mapping.limits()) == 0


@pytest.mark.parametrize("protocol, fault, lost", [
    # a garbled Feetech reply is skipped and the replies after it are taken
    ("feetech", "crc:id=4,count=1", {4}),
    # 7 bytes before servo 5's part shift it and all after it; each is found again and checked from
    # the last sound part's CRC bytes (the garbage is no part of the packet's CRC), the last one too
    # (its tail, past the packet's length, is read until the line is quiet)
    ("dynamixel", "garbage:id=5,count=1,bytes=7", set()),
], ids=["feetech-garbled-reply", "dynamixel-garbage-before-a-part"])
def test_a_damaged_sync_read_keeps_every_reply_it_can_check(emulator, protocol, fault, lost):
    emu = emulator(protocol, ids=IDS)
    with _bus(protocol, emu) as bus:
        clean = bus.read_states(IDS, FIELDS)
        emu.inject(fault)
        with pytest.raises(BusError) as info:
            bus.read_states(IDS, FIELDS)
        if lost:
            assert info.value.servo_id == min(lost) and info.value.kind == "corrupt"
        assert info.value.partial == {i: clean[i] for i in IDS if i not in lost}
