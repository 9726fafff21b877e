"""Golden test: client-side control tables against the vendor manual values (docs/design.md §5)."""
from __future__ import annotations

from pathlib import Path

import pytest

from controller.bus.codecs import Encoding
from controller.bus.tables import (
    Access,
    Area,
    OperatingMode,
    Reg,
    TableRegistry,
    default_registry,
    load_table_file,
)
from controller.errors import UserError

# (register, address, size) from the ROBOTIS X-series e-manual, as quoted in docs/design.md §5.
DYNAMIXEL_X_GOLDEN = [
    (Reg.RETURN_DELAY, 9, 1), (Reg.OPERATING_MODE, 11, 1), (Reg.TORQUE_ENABLE, 64, 1),
    (Reg.HARDWARE_ERROR, 70, 1), (Reg.GOAL_CURRENT, 102, 2), (Reg.PROFILE_VELOCITY, 112, 4),
    (Reg.GOAL_POSITION, 116, 4), (Reg.MOVING, 122, 1), (Reg.PRESENT_CURRENT, 126, 2),
    (Reg.PRESENT_POSITION, 132, 4), (Reg.PRESENT_TEMPERATURE, 146, 1),
    # further e-manual rows the driver uses
    (Reg.MODEL_NUMBER, 0, 2), (Reg.FIRMWARE_VERSION, 6, 1), (Reg.ID, 7, 1), (Reg.BAUD_RATE, 8, 1),
    (Reg.MAX_POSITION_LIMIT, 48, 4), (Reg.MIN_POSITION_LIMIT, 52, 4), (Reg.STATUS_RETURN_LEVEL, 68, 1),
    (Reg.PRESENT_VELOCITY, 128, 4), (Reg.PRESENT_VOLTAGE, 144, 2),
]

# Feetech STS/SMS memory table (STS3215) as quoted in docs/design.md §5; Goal Speed is profile_velocity.
FEETECH_STS_GOLDEN = [
    (Reg.TORQUE_ENABLE, 40, 1), (Reg.PROFILE_ACCELERATION, 41, 1), (Reg.GOAL_POSITION, 42, 2),
    (Reg.PROFILE_VELOCITY, 46, 2), (Reg.LOCK, 55, 1), (Reg.PRESENT_POSITION, 56, 2),
    (Reg.PRESENT_LOAD, 60, 2), (Reg.PRESENT_VOLTAGE, 62, 1), (Reg.PRESENT_TEMPERATURE, 63, 1),
    (Reg.PRESENT_CURRENT, 69, 2),
    (Reg.MODEL_NUMBER, 3, 2), (Reg.ID, 5, 1), (Reg.RETURN_DELAY, 7, 1), (Reg.PRESENT_VELOCITY, 58, 2),
]

MODEL_NUMBERS = {"XL330-M288": 1200, "XC330-T288": 1220, "XM430-W350": 1020, "STS3215": 777, "SCS0009": 1284,
                 "XC430-W150": 1070, "XC430-W240": 1080}

# The XC430-W150/W240 e-manual tables: the X rows without current sensing, Present Load in its place.
XC430_GOLDEN = [row for row in DYNAMIXEL_X_GOLDEN if row[0] not in (Reg.GOAL_CURRENT, Reg.PRESENT_CURRENT)] + [
    (Reg.PRESENT_LOAD, 126, 2), (Reg.PWM_LIMIT, 36, 2)]


@pytest.mark.parametrize("reg,address,size", DYNAMIXEL_X_GOLDEN)
@pytest.mark.parametrize("model", ["XL330-M288", "XC330-T288", "XM430-W350"])
def test_dynamixel_x_addresses(model: str, reg: Reg, address: int, size: int) -> None:
    r = default_registry().model(model).table[reg]
    assert (r.address, r.size) == (address, size)


@pytest.mark.parametrize("reg,address,size", XC430_GOLDEN)
@pytest.mark.parametrize("model", ["XC430-W150", "XC430-W240"])
def test_xc430_addresses(model: str, reg: Reg, address: int, size: int) -> None:
    r = default_registry().model(model).table[reg]
    assert (r.address, r.size) == (address, size)


def test_xc430_has_no_current_control_and_shares_the_x_series() -> None:
    xc = default_registry().model("XC430-W240")
    assert not xc.table.has(Reg.GOAL_CURRENT) and not xc.table.has(Reg.CURRENT_LIMIT)
    assert not xc.supports(OperatingMode.CURRENT_POSITION) and not xc.supports(OperatingMode.CURRENT)
    assert xc.table.operating_modes[OperatingMode.EXTENDED_POSITION] == 4
    assert xc.table.units.load_fraction == 0.001          # Present Load: 0.1 %
    assert xc.table.series == default_registry().model("XC330-T288").table.series   # one bus with the fingers


@pytest.mark.parametrize("reg,address,size", FEETECH_STS_GOLDEN)
def test_feetech_sts_addresses(reg: Reg, address: int, size: int) -> None:
    r = default_registry().model("STS3215").table[reg]
    assert (r.address, r.size) == (address, size)


@pytest.mark.parametrize("name,number", sorted(MODEL_NUMBERS.items()))
def test_model_numbers(name: str, number: int) -> None:
    model = default_registry().model(name)
    assert model.info.model_number == number
    assert default_registry().by_number(model.protocol, number) is model


def test_ticks_and_byte_order() -> None:
    reg = default_registry()
    for name in ("XL330-M288", "XC330-T288", "XM430-W350", "STS3215"):
        assert reg.model(name).info.ticks_per_rev == 4096
    assert reg.model("SCS0009").info.position_range == (0, 1023)
    assert reg.model("SCS0009").table.big_endian
    assert not reg.model("STS3215").table.big_endian
    assert not reg.model("XL330-M288").table.big_endian


def test_signed_encodings() -> None:
    x = default_registry().model("XL330-M288").table
    assert x[Reg.PRESENT_POSITION].codec.encoding is Encoding.TWOS_COMPLEMENT
    assert x[Reg.PRESENT_CURRENT].codec.encoding is Encoding.TWOS_COMPLEMENT
    sts = default_registry().model("STS3215").table
    assert (sts[Reg.PRESENT_POSITION].codec.encoding, sts[Reg.PRESENT_POSITION].codec.sign_bit) == (
        Encoding.SIGN_MAGNITUDE, 15)
    assert sts[Reg.PRESENT_LOAD].codec.sign_bit == 10
    assert sts[Reg.GOAL_POSITION].codec.decode(b"\x01\x80") == -1


def test_access_and_area() -> None:
    x = default_registry().model("XL330-M288").table
    assert x[Reg.PRESENT_POSITION].access is Access.R
    assert x[Reg.GOAL_POSITION].access is Access.RW
    assert x[Reg.OPERATING_MODE].area is Area.EEPROM
    assert x[Reg.TORQUE_ENABLE].area is Area.RAM


def test_operating_modes_and_bauds() -> None:
    x = default_registry().model("XL330-M288")
    assert x.table.operating_modes[OperatingMode.CURRENT_POSITION] == 5
    assert x.table.operating_modes[OperatingMode.POSITION] == 3
    assert x.table.baud_code(1_000_000) == 3
    assert x.baud_rates[0] == 4_000_000
    sts = default_registry().model("STS3215")
    assert not sts.supports(OperatingMode.CURRENT_POSITION)
    assert sts.table.baud_code(1_000_000) == 0


def test_error_names() -> None:
    x = default_registry().model("XL330-M288").table
    assert x.error_names(0b100100) == ("overheat", "overload")
    sts = default_registry().model("STS3215").table
    assert sts.error_names(0b100001) == ("voltage", "overload")
    assert sts.error_names(0b1000000) == ("bit6",)


def test_velocity_units() -> None:
    x = default_registry().model("XL330-M288")
    assert x.velocity_ticks_per_s == pytest.approx(0.229 * 4096 / 60)
    assert default_registry().model("STS3215").velocity_ticks_per_s == 1.0


def test_span() -> None:
    x = default_registry().model("XL330-M288").table
    assert x.span([Reg.PRESENT_POSITION]) == (132, 4)
    assert x.span([Reg.MOVING, Reg.PRESENT_TEMPERATURE]) == (122, 25)


def test_unknown_model_is_a_clear_user_error() -> None:
    with pytest.raises(UserError, match="unknown servo model 'XL999'.*known models"):
        default_registry().model("XL999")
    assert default_registry().model("xl330-m288").name == "XL330-M288"


def test_unsupported_register_is_named() -> None:
    with pytest.raises(KeyError, match="feetech_scs servos have no present_current"):
        default_registry().model("SCS0009").table[Reg.PRESENT_CURRENT]


BAD_TABLES = [
    ("registers:\n  not_a_reg: {address: 1, size: 1, access: r, area: ram}\n", "unknown register 'not_a_reg'"),
    ("registers:\n  id: {address: 1, size: 3, access: r, area: ram}\n", "size must be 1, 2 or 4 bytes, got 3"),
    ("registers:\n  id: {address: 1, size: 1, access: x, area: ram}\n", "unknown access 'x'"),
    ("registers:\n  id: {address: 1, size: 2, access: r, area: ram}\n  baud_rate: {address: 2, size: 1, access: r, area: ram}\n",
     "overlap"),
    ("registers:\n  id: {address: 1, size: 2, access: r, area: ram, encoding: sign_magnitude}\n", "needs sign_bit"),
    ("registers:\n  id: {address: 1, size: 1, access: r, area: ram, colour: red}\n", "unknown field 'colour'"),
]


@pytest.mark.parametrize("registers,message", BAD_TABLES)
def test_bad_table_files_name_file_and_line(tmp_path: Path, registers: str, message: str) -> None:
    text = ("series: t\nprotocol: dynamixel\nbyte_order: little\n" + registers +
            "baud_rates: {0: 9600}\noperating_modes: {}\nerror_bits: {}\nunits: {}\nmodels: {}\n")
    path = tmp_path / "t.yaml"
    path.write_text(text)
    with pytest.raises(UserError) as info:
        load_table_file(path)
    assert message in str(info.value)
    assert str(info.value).startswith(f"{path}:")
    assert info.value.line is not None


def test_registry_refuses_duplicate_models(tmp_path: Path) -> None:
    text = ("series: t\nprotocol: dynamixel\nbyte_order: little\nregisters:\n"
            "  present_position: {address: 1, size: 4, access: r, area: ram}\n"
            "baud_rates: {0: 9600}\noperating_modes: {}\nerror_bits: {}\nunits: {}\n"
            "models:\n  M1: {model_number: 1, ticks_per_rev: 4096, position_range: [0, 4095]}\n")
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(text)
    b.write_text(text)
    with pytest.raises(UserError, match="defined twice"):
        TableRegistry.from_files([a, b])


def test_byte_order_is_per_model(tmp_path: Path) -> None:
    """One series file, two models of opposite byte order: each model's table encodes in its own."""
    text = ("series: t\nprotocol: feetech\nbyte_order: big\nregisters:\n"
            "  model_number: {address: 3, size: 2, access: r, area: eeprom}\n"
            "  present_position: {address: 56, size: 2, access: r, area: ram}\n"
            "baud_rates: {0: 1000000}\noperating_modes: {}\nerror_bits: {}\nunits: {}\n"
            "models:\n"
            "  BIG: {model_number: 1284, ticks_per_rev: 1024, position_range: [0, 1023]}\n"
            "  LITTLE: {model_number: 1285, byte_order: little, ticks_per_rev: 1024, position_range: [0, 1023]}\n")
    path = tmp_path / "t.yaml"
    path.write_text(text)
    _, (big, little) = load_table_file(path)
    assert big.table.big_endian and not little.table.big_endian
    assert big.table[Reg.PRESENT_POSITION].codec.encode(512) == b"\x02\x00"
    assert little.table[Reg.PRESENT_POSITION].codec.encode(512) == b"\x00\x02"
    assert big.table.series == little.table.series == "t"


def test_bad_model_byte_order_names_file_and_line(tmp_path: Path) -> None:
    text = ("series: t\nprotocol: feetech\nbyte_order: big\nregisters:\n"
            "  present_position: {address: 56, size: 2, access: r, area: ram}\n"
            "baud_rates: {0: 1000000}\noperating_modes: {}\nerror_bits: {}\nunits: {}\n"
            "models:\n  M: {model_number: 1, byte_order: middle, ticks_per_rev: 1024, position_range: [0, 1023]}\n")
    path = tmp_path / "t.yaml"
    path.write_text(text)
    with pytest.raises(UserError, match="byte_order must be one of little, big") as info:
        load_table_file(path)
    assert str(info.value).startswith(f"{path}:")
