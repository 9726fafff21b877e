"""Every model handctl has a table for, against firmware_sim's model of it: identification, units,
byte order (SCS is big-endian), and the calls that differ per model."""
from __future__ import annotations

import time

import pytest
from bus_helpers import quiet

from controller.bus import open_bus
from controller.bus.feetech import FeetechBus

MODELS = [("dynamixel", "XL330-M288", 5.0), ("dynamixel", "XC330-T288", 12.0), ("dynamixel", "XM430-W350", 12.0),
          ("feetech", "STS3215", 7.4), ("feetech", "SCS0009", 6.0)]


@pytest.mark.parametrize("protocol,model,volts", MODELS, ids=[m for _, m, _ in MODELS])
def test_model_end_to_end(protocol: str, model: str, volts: float, emulator) -> None:
    emu = emulator(protocol, model=model, ids=[1, 2])
    with open_bus(protocol, emu.port, 1_000_000, [1, 2], models=model, warn=quiet) as bus:
        assert bus.models[1].name == model
        lo, hi = bus.models[1].info.position_range
        states = bus.read_states([1, 2])
        assert states[1].position == emu.servo(1)["present_position"]
        assert states[1].voltage_v == pytest.approx(volts, abs=0.05)
        goal = (lo + hi) // 2 + 100
        bus.set_torque([1, 2], True)
        bus.write_goals({1: goal, 2: goal - 200})
        end = time.monotonic() + 3.0
        while time.monotonic() < end and abs(bus.read_states([1])[1].position - goal) > 2:
            time.sleep(0.01)
        assert abs(bus.read_states([1])[1].position - goal) <= 2
        bus.set_torque([1, 2], False)
        bus.set_position_limits({2: (lo + 10, hi - 10)})
        assert bus.get_position_limits([2]) == {2: (lo + 10, hi - 10)}


def test_scs_is_identified_by_its_big_endian_model_number(emulator) -> None:
    emu = emulator("feetech", model="SCS0009", ids=[3])
    bus = FeetechBus(emu.port, 1_000_000, [], series=None)   # opened as STS: identification still works
    bus.open()
    try:
        info = bus.ping(3)
        assert info is not None and (info.model_name, info.model_number) == ("SCS0009", 1284)
    finally:
        bus.close()
    with open_bus("feetech", emu.port, 1_000_000, [3], models="SCS0009", warn=quiet) as scs:
        assert scs.end == 1
        emu.set_register(3, "present_position", 1000)
        assert scs.read_states([3])[3].position == 1000   # 0x03E8 big-endian


def test_scs_servos_on_an_sts_bus_are_refused_with_the_fix(emulator) -> None:
    from controller.errors import UserError

    emu = emulator("feetech", model="SCS0009", ids=[1])
    with pytest.raises(UserError, match='are SCS \\(big-endian\\), but this bus was opened as STS/SMS.*series="scs"'):
        FeetechBus(emu.port, 1_000_000, [1], series="sts", warn=quiet).open()


def test_xm430_current_unit_on_the_wire(emulator) -> None:
    emu = emulator("dynamixel", model="XM430-W350", ids=[1])
    with open_bus("dynamixel", emu.port, 1_000_000, [1], warn=quiet) as bus:
        bus.set_goal_current({1: 269.0})
        bus.ping(1)
        assert emu.servo(1)["goal_current"] == 100            # 2.69 mA per unit


@pytest.mark.parametrize("hand", ["configs/hand.yaml", "configs/hand-feetech.yaml"])
def test_load_of_a_tendon_against_its_stop_matches_the_servo(hand: str, emulator) -> None:
    """Units end to end: the load handctl reports is the simulated servo's torque / stall torque."""
    import yaml

    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    protocol = yaml.safe_load((root / hand).read_text())["bus"]["protocol"]
    emu = emulator(protocol, model=None, ids=None, hand=str(root / hand))
    with open_bus(port=emu.port, hand=str(root / hand), ids=[4], warn=quiet) as bus:
        start = bus.read_states([4])[4].position
        bus.set_torque([4], True)
        bus.write_goals({4: start + 900})          # well past the index mcp flexion stop
        time.sleep(0.6)
        state = bus.read_states([4])[4]
        truth = emu.servo(4)["load_fraction"]
        bus.set_torque([4], False)
    assert state.load is not None and state.load > 0.05
    assert state.load == pytest.approx(truth, abs=0.01)


@pytest.mark.parametrize("fast_read", [True, False], ids=["fast sync read", "sync read"])
def test_one_read_over_two_models_decodes_each_with_its_own(fast_read: bool, emulator, tmp_path) -> None:
    """A hand with an XC330 (12 V, 800 mA stall current against the XL330's 1470) among XL330s: one
    sync read, each servo's block decoded by its own model's decoder, in id order; an alarmed servo's
    state decoded after the read."""
    from pathlib import Path

    hand = Path(__file__).resolve().parents[2] / "configs" / "hand.yaml"
    text = hand.read_text()
    line = "    - {id: 2,  channel: thumb.mcp, "
    assert line in text
    mixed = tmp_path / "hand-mixed.yaml"
    mixed.write_text(text.replace(line, "    - {id: 2,  model: XC330-T288, channel: thumb.mcp, "))
    emu = emulator("dynamixel", hand=str(mixed), ids=[])
    models = {1: "XL330-M288", 2: "XC330-T288", 3: "XL330-M288"}
    with open_bus("dynamixel", emu.port, 1_000_000, [1, 2, 3], models=models, fast_read=fast_read,
                  warn=quiet) as bus:
        assert bus.fast_read is fast_read
        assert [bus.models[i].name for i in (1, 2, 3)] == ["XL330-M288", "XC330-T288", "XL330-M288"]
        emu.set_register(1, "hardware_error_status", 0b100000)   # overload
        states = bus.read_states([3, 2, 1])
        assert list(states) == [3, 2, 1]
        assert (states[2].current_ma or 0.0) > 0.0      # the hand's preloaded tendons: a load to tell apart
        assert [round(states[i].voltage_v or 0.0) for i in (1, 2, 3)] == [5, 12, 5]
        for sid in (1, 2, 3):
            assert states[sid].position == emu.servo(sid)["present_position"]
            assert states[sid].current_ma == pytest.approx(emu.servo(sid)["present_current"])
            assert states[sid].load == pytest.approx(
                emu.servo(sid)["present_current"] / bus.models[sid].info.stall_current_ma)
        assert states[1].errors == ("overload",) and states[2].errors == () == states[3].errors
