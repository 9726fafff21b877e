"""The emulated SCS0009 keeps the SCS series' rules that HopeJr's calibration is built around (no
current sensing, no torque limit in RAM, one 0..1023 position mode), and shows a mechanical stop the
way the calibration looks for it: the shaft stays, Present Load climbs, the position error grows."""
from __future__ import annotations

import scservo_sdk as scs
from fsim_helpers import fee_port

from firmware_sim import Emulator

OK = scs.COMM_SUCCESS
ERR_INSTRUCTION = 0x40      # the emulator's refused-instruction bit (docs/firmware_sim.md)


def test_no_current_no_ram_torque_limit_no_extended_mode() -> None:
    with Emulator(protocol="feetech", model="SCS0009", ids=[1]) as emu, fee_port(emu.port, end=1) as (p, ph):
        regs = emu.servo(1)
        assert "present_current" not in regs and "torque_limit" not in regs and "operating_mode" not in regs
        assert regs["max_torque_limit"] == 1000                         # the EEPROM Max Torque is all there is
        data, result, err = ph.readTxRx(p, 1, 69, 2)                    # where an STS has Present Current
        assert (result, err) == (OK, ERR_INSTRUCTION) and len(data) < 2  # refused: no such register
        assert ph.write2ByteTxRx(p, 1, 42, 1024) == (OK, ERR_INSTRUCTION)   # past 0..1023: refused


def test_a_goal_past_a_stop_stalls_with_the_load_climbing_and_the_error_growing() -> None:
    """HopeJr's 1:1 thumb.cmc (its extension stop at tick 212): a goal 20 ticks past it."""
    with Emulator(protocol="feetech", hand="configs/hopejr-right.yaml", step_mode=True) as emu, \
            fee_port(emu.port, end=1) as (p, ph):
        assert ph.write1ByteTxRx(p, 1, 40, 1) == (OK, 0)                 # torque on holds where it is
        assert ph.write2ByteTxRx(p, 1, 42, 300) == (OK, 0)
        emu.advance(0.5)
        free_load = ph.read2ByteTxRx(p, 1, 60)[0] & 0x3FF
        assert abs(ph.read2ByteTxRx(p, 1, 56)[0] - 300) <= 1 and free_load < 300
        assert ph.write2ByteTxRx(p, 1, 42, 192) == (OK, 0)
        emu.advance(0.5)
        position = ph.read2ByteTxRx(p, 1, 56)[0]
        load = ph.read2ByteTxRx(p, 1, 60)[0] & 0x3FF                     # magnitude (bit 10: direction)
        assert abs(position - 212) <= 2 and position - 192 >= 18         # the shaft stays at the stop
        assert load >= 900 > free_load                                   # pushing with all it has
