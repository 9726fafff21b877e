"""What `play`, `session` and `calibrate` say and do when they open a hand, on the emulator.

Servo modes left behind are put back (or refused with `bus: {write_eeprom: false}`), the Return Delay
write is a note, a nominal calibration is said once, `--bench` turns the slack check off and says
so, and flags that would make a run endless are refused. Registers are read back with the vendor
SDKs (dynamixel_sdk, scservo_sdk), at the addresses of the servos' manuals.
"""
from __future__ import annotations

from pathlib import Path

import dynamixel_sdk as dxl
import pytest
import scservo_sdk as scs
from play_fakes import CAL, GESTURES, HAND, HAND_FEETECH

from controller.cli import main
from firmware_sim import Emulator

ONE = str(GESTURES / "one.yaml")


def sdk_read(sdk, protocol, port: str, sid: int, address: int, size: int) -> int:
    """One register read with a vendor SDK (``dxl`` with 2.0, ``scs`` with 0), as another program would."""
    handler = sdk.PortHandler(port)
    assert handler.openPort() and handler.setBaudRate(1_000_000)
    try:
        packets = sdk.PacketHandler(protocol)
        read = packets.read1ByteTxRx if size == 1 else packets.read2ByteTxRx
        value, result, _ = read(handler, sid, address)
        assert result == sdk.COMM_SUCCESS, packets.getTxRxResult(result)
        return value
    finally:
        handler.closePort()


def dxl_read(port: str, sid: int, address: int, size: int) -> int:
    return sdk_read(dxl, 2.0, port, sid, address, size)


def sts_read(port: str, sid: int, address: int, size: int) -> int:
    return sdk_read(scs, 0, port, sid, address, size)


def hand_with(tmp_path: Path, base: Path = HAND, bus_extra: str = "", calibration: Path | None = None) -> Path:
    """A copy of a shipped hand config: ``bus_extra`` lines added to its ``bus:`` section, and its
    calibration file named by an absolute path (or ``calibration``)."""
    text = base.read_text()
    line = text[text.index("calibration: "):].splitlines()[0]
    cal = calibration or (base.parent / line.split(":", 1)[1].split("#")[0].strip()).resolve()
    text = text.replace(line, f"calibration: {cal}")
    if bus_extra:
        key = bus_extra.split(":")[0]
        lines = [ln for ln in text.splitlines(keepends=True) if not ln.startswith(f"  {key}:")]
        text = "".join(lines).replace("bus:\n", f"bus:\n  {bus_extra}\n", 1)
    out = tmp_path / base.name
    out.write_text(text)
    return out


# -- mode hygiene ----------------------------------------------------------------------------------
def test_play_puts_a_servo_left_in_current_mode_back_and_says_so(capsys):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        emu.set_register(3, "operating_mode", 5)             # what a killed calibration leaves
        code = main(["play", ONE, "--port", emu.port, "--speed", "4"])
        mode = dxl_read(emu.port, 3, 11, 1)
    err = capsys.readouterr().err
    assert code == 0, err
    assert "servo 3 was in current-based position mode (5), set back to position mode (3)" in err
    assert mode == 3


def test_feetech_reduced_torque_limit_is_put_back(capsys):
    with Emulator(protocol="feetech", hand=HAND_FEETECH) as emu:
        emu.set_register(6, "torque_limit", 120)             # 12 %: a killed Feetech calibration
        code = main(["play", ONE, "--port", emu.port, "--hand", str(HAND_FEETECH), "--speed", "2"])
        limit = sts_read(emu.port, 6, 48, 2)
    err = capsys.readouterr().err
    assert code == 0, err
    assert "servo 6: torque limit was 12 % (a reduced force limit), set back to its maximum torque (100 %)" in err
    assert limit == 1000


def test_write_eeprom_false_refuses_a_mode_change_with_the_fix(tmp_path, capsys):
    hand = hand_with(tmp_path, bus_extra="write_eeprom: false")
    with Emulator(protocol="dynamixel", hand=hand) as emu:
        emu.set_register(3, "operating_mode", 5)
        code = main(["play", ONE, "--port", emu.port, "--hand", str(hand)])
        mode, delay = dxl_read(emu.port, 3, 11, 1), dxl_read(emu.port, 1, 9, 1)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert "servo 3 was in current-based position mode (5); handctl needs position mode (3)" in err[-1]
    assert "bus.write_eeprom is false" in err[-1] and "write_eeprom: true" in err[-1]
    assert mode == 5 and delay == 250                        # EEPROM left alone: mode and Return Delay


def test_write_eeprom_false_leaves_return_delay_and_says_what_it_costs(tmp_path, capsys):
    hand = hand_with(tmp_path, bus_extra="write_eeprom: false")
    with Emulator(protocol="dynamixel", hand=hand) as emu:
        code = main(["play", ONE, "--port", emu.port, "--hand", str(hand), "--speed", "4"])
        delay = dxl_read(emu.port, 1, 9, 1)
    err = capsys.readouterr().err
    assert code == 0, err
    assert delay == 250
    assert "note: servo 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15: Return Delay Time is 500 us, not 0 us " \
           "(bus.return_delay_us), left as it is (bus.write_eeprom is false)" in err
    assert "Return Delay Time was" not in err


def test_return_delay_write_is_a_note_said_once(capsys):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        assert main(["play", ONE, "--port", emu.port, "--speed", "4"]) == 0
        first = capsys.readouterr().err
        assert main(["play", ONE, "--port", emu.port, "--speed", "4"]) == 0
        second = capsys.readouterr().err
    assert "handctl: note: servo 1-15: Return Delay Time was 500 us; set to 0 us (EEPROM, kept; " \
           "bus.return_delay_us)" in first
    assert "warning" not in first
    assert "Return Delay" not in second


def test_return_delay_comes_from_the_hand_config_and_is_written_only_where_it_differs(tmp_path, capsys):
    hand = hand_with(tmp_path, bus_extra="return_delay_us: 20")
    with Emulator(protocol="dynamixel", hand=hand) as emu:
        emu.set_register(3, "return_delay_time", 10)         # already 20 us: left alone
        assert main(["play", ONE, "--port", emu.port, "--hand", str(hand), "--speed", "4"]) == 0
        first = capsys.readouterr().err
        delays = {sid: dxl_read(emu.port, sid, 9, 1) for sid in (1, 3, 15)}
        assert main(["play", ONE, "--port", emu.port, "--hand", str(hand), "--speed", "4"]) == 0
        second = capsys.readouterr().err
    assert delays == {1: 10, 3: 10, 15: 10}                  # 2 us units
    lines = [line for line in first.splitlines() if "Return Delay" in line]
    assert lines == ["handctl: note: servo 1, 2, 4-15: Return Delay Time was 500 us; set to 20 us (EEPROM, kept; "
                     "bus.return_delay_us)"], first
    assert "Return Delay" not in second


def test_return_delay_out_of_range_is_one_line(tmp_path, capsys):
    hand = hand_with(tmp_path, bus_extra="return_delay_us: 600")
    assert main(["play", ONE, "--hand", str(hand), "--dry-run"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{hand}:" in err[0] and "return_delay_us" in err[0], err


def test_write_eeprom_must_be_a_boolean(tmp_path, capsys):
    hand = hand_with(tmp_path, bus_extra="write_eeprom: maybe")
    assert main(["play", ONE, "--hand", str(hand), "--dry-run"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{hand}:" in err[0] and "write_eeprom" in err[0], err


# -- what a first run on a real port says ------------------------------------------------------------
def test_nominal_calibration_is_said_once_with_the_command(tmp_path, capsys):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        assert main(["play", ONE, "--port", emu.port, "--speed", "4"]) == 0
        err = capsys.readouterr().err
        measured = tmp_path / "measured.yaml"
        measured.write_text(CAL.read_text().replace("format: 1", "format: 1\nmethod: auto"))
        assert main(["play", ONE, "--port", emu.port, "--speed", "4", "--calibration", str(measured)]) == 0
        err2 = capsys.readouterr().err
    assert err.count("holds nominal values") == 1
    assert f"measure it: handctl calibrate --port {emu.port}" in err
    assert "nominal" not in err2


def test_bench_turns_the_slack_check_off_on_servos_without_tendons(capsys):
    # bare servos (no hand attached): no tendon load, so the slack check sees a "broken tendon"
    with Emulator(protocol="dynamixel", model="XL330-M288", ids=range(1, 16)) as emu:
        code = main(["play", ONE, "--port", emu.port, "--speed", "2"])
        err = capsys.readouterr().err
        assert code == 3 and "broken tendon?" in err, err
        code = main(["play", ONE, "--port", emu.port, "--speed", "2", "--bench"])
        err = capsys.readouterr().err
    assert code == 0, err
    assert err.count("bench mode: the slack check (broken tendon) is off (safety.slack_load 0.03 -> 0)") == 1


# -- flags that would make a run endless -------------------------------------------------------------------
@pytest.mark.parametrize("argv, words", [
    (["play", ONE, "--dry-run", "--speed", "1e-300"], "--speed must be within 0.01..100"),
    (["session", "sessions/cpm-fist.yaml", "--profile", "profiles/healthy.yaml", "--speed", "1e-300"],
     "--speed must be within 0.01..100"),
    (["session", "sessions/cpm-fist.yaml", "--profile", "profiles/healthy.yaml", "--speed", "500"],
     "--speed must be within 0.01..100"),
    (["calibrate", "--out", "/tmp/never.yaml", "--speed", "1e-300"], "--speed must be within 10..5000 ticks/s"),
])
def test_endless_speeds_are_refused_in_one_line(argv, words, capsys, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_calibrate_empty_ids_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["calibrate", "--out", "/tmp/never.yaml", "--ids", ""])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --ids: empty" in err and "leave --ids out for every servo" in err


def test_builtin_emulator_is_a_configured_hand(capsys):
    """Without --port every run is on fresh emulated servos: they start as a hand set up before,
    so no run repeats the note of a first run on real servos."""
    assert main(["play", ONE, "--speed", "4"]) == 0
    err = capsys.readouterr().err
    assert "Return Delay" not in err and "warning" not in err, err
