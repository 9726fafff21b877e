"""Client-side servo control tables, loaded from ``controller/data/*.yaml``.

Register names are typed (``Reg``), never bare strings, so a typo is an AttributeError at import
time instead of a KeyError on the bus. A ``ControlTable`` is one series' layout (addresses, sizes,
access, EEPROM/RAM, codec), baud and operating-mode codes and error-bit names; a ``ServoModel`` is one
model (number, ticks per revolution, units) together with its table. A ``TableRegistry`` holds the
models of a set of files; ``default_registry()`` is the one built from the package's data files.

These tables are the controller's own and independent of firmware_sim's, so a wrong address cannot
hide on both sides (checked against the vendor manuals in tests/bus/test_bus_tables.py).
"""
from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from importlib import resources
from typing import TypeVar

from controller.bus.codecs import Codec, Encoding
from controller.errors import UserError
from controller.formats.fields import Fields
from controller.formats.yamlio import load_file


class Reg(str, Enum):
    """Every register the controller addresses, by meaning (vendor names differ)."""

    MODEL_NUMBER = "model_number"
    FIRMWARE_VERSION = "firmware_version"
    FIRMWARE_MINOR = "firmware_minor"
    ID = "id"
    BAUD_RATE = "baud_rate"
    RETURN_DELAY = "return_delay"
    DRIVE_MODE = "drive_mode"
    OPERATING_MODE = "operating_mode"
    STATUS_RETURN_LEVEL = "status_return_level"
    HOMING_OFFSET = "homing_offset"
    TEMPERATURE_LIMIT = "temperature_limit"
    MAX_VOLTAGE_LIMIT = "max_voltage_limit"
    MIN_VOLTAGE_LIMIT = "min_voltage_limit"
    CURRENT_LIMIT = "current_limit"
    PWM_LIMIT = "pwm_limit"
    VELOCITY_LIMIT = "velocity_limit"
    MAX_TORQUE = "max_torque"
    MAX_POSITION_LIMIT = "max_position_limit"
    MIN_POSITION_LIMIT = "min_position_limit"
    TORQUE_ENABLE = "torque_enable"
    LED = "led"
    HARDWARE_ERROR = "hardware_error"
    GOAL_CURRENT = "goal_current"
    GOAL_VELOCITY = "goal_velocity"
    PROFILE_ACCELERATION = "profile_acceleration"
    PROFILE_VELOCITY = "profile_velocity"
    GOAL_POSITION = "goal_position"
    GOAL_TIME = "goal_time"
    TORQUE_LIMIT = "torque_limit"
    LOCK = "lock"
    MOVING = "moving"
    PRESENT_PWM = "present_pwm"
    PRESENT_CURRENT = "present_current"
    PRESENT_VELOCITY = "present_velocity"
    PRESENT_POSITION = "present_position"
    PRESENT_LOAD = "present_load"
    PRESENT_VOLTAGE = "present_voltage"
    PRESENT_TEMPERATURE = "present_temperature"


class OperatingMode(str, Enum):
    """Control modes by meaning; each table maps the ones its series has onto register values."""

    POSITION = "position"
    CURRENT_POSITION = "current_position"   # position control with a current (torque) limit
    EXTENDED_POSITION = "extended_position"
    VELOCITY = "velocity"
    CURRENT = "current"
    PWM = "pwm"
    STEP = "step"


class Access(str, Enum):
    R = "r"
    RW = "rw"


class Area(str, Enum):
    EEPROM = "eeprom"
    RAM = "ram"


@dataclass(frozen=True)
class Register:
    reg: Reg
    address: int
    size: int
    access: Access
    area: Area
    codec: Codec

    @property
    def writable(self) -> bool:
        return self.access is Access.RW

    @property
    def end(self) -> int:
        return self.address + self.size


@dataclass(frozen=True)
class Units:
    return_delay_us: float = 2.0
    velocity_rpm: float | None = None          # Dynamixel: velocity unit in rpm
    velocity_ticks_per_s: float | None = None  # Feetech: velocity unit in ticks per second
    voltage_v: float = 0.1
    load_fraction: float | None = None         # Feetech: Present Load unit as a fraction of stall


@dataclass(frozen=True)
class ModelInfo:
    name: str
    model_number: int
    ticks_per_rev: float
    position_range: tuple[int, int]
    current_unit_ma: float | None = None
    stall_current_ma: float | None = None
    stall_torque_nm: float | None = None
    max_rpm: float | None = None
    baud_codes: tuple[int, ...] = ()


@dataclass(frozen=True)
class ControlTable:
    """A series' register layout and codes, in one byte order: a model whose firmware stores
    words in the other order gets its own copy (``ServoModel.table`` is always the model's)."""

    series: str
    protocol: str
    big_endian: bool
    registers: Mapping[Reg, Register]
    baud_rates: Mapping[int, int]
    operating_modes: Mapping[OperatingMode, int | None]
    error_bits: Mapping[int, str]
    units: Units
    source: str = ""

    def __repr__(self) -> str:
        return f"ControlTable({self.series!r}, {len(self.registers)} registers, {self.source!r})"

    def __getitem__(self, reg: Reg) -> Register:
        try:
            return self.registers[reg]
        except KeyError:
            raise KeyError(f"{self.series} servos have no {reg.value} register") from None

    def has(self, reg: Reg) -> bool:
        return reg in self.registers

    def error_names(self, bits: int) -> tuple[str, ...]:
        """Names of the set error bits; an unnamed bit is reported as ``bit<N>``."""
        names = []
        for bit in range(8):
            if bits & (1 << bit):
                names.append(self.error_bits.get(bit, f"bit{bit}"))
        return tuple(names)

    def baud_code(self, bps: int) -> int | None:
        for code, rate in self.baud_rates.items():
            if rate == bps:
                return code
        return None

    def span(self, regs: Iterable[Reg]) -> tuple[int, int]:
        """(start address, length) of the smallest contiguous block holding every register."""
        picked = [self[r] for r in regs]
        if not picked:
            raise ValueError("span of no registers")
        start = min(r.address for r in picked)
        end = max(r.end for r in picked)
        return start, end - start


@dataclass(frozen=True)
class ServoModel:
    """A model with its control table: everything a driver needs to talk to it."""

    info: ModelInfo
    table: ControlTable

    @property
    def name(self) -> str:
        return self.info.name

    @property
    def protocol(self) -> str:
        return self.table.protocol

    @property
    def velocity_ticks_per_s(self) -> float:
        """Ticks per second of one velocity register unit."""
        units = self.table.units
        if units.velocity_ticks_per_s is not None:
            return units.velocity_ticks_per_s
        if units.velocity_rpm is not None:
            return units.velocity_rpm * self.info.ticks_per_rev / 60.0
        raise KeyError(f"{self.name}: no velocity unit in {self.table.source}")

    @property
    def baud_rates(self) -> tuple[int, ...]:
        """Bits per second this model can be set to, highest first."""
        codes = self.info.baud_codes or tuple(self.table.baud_rates)
        return tuple(sorted((self.table.baud_rates[c] for c in codes), reverse=True))

    def supports(self, mode: OperatingMode) -> bool:
        return mode in self.table.operating_modes


_REGISTER_FIELDS = ("address", "size", "access", "area", "encoding", "sign_bit")
_TOP_FIELDS = ("series", "protocol", "byte_order", "registers", "baud_rates", "operating_modes",
               "error_bits", "units", "models")
_MODEL_FIELDS = ("model_number", "byte_order", "ticks_per_rev", "position_range", "current_unit_ma",
                 "stall_current_ma", "stall_torque_nm", "max_rpm", "baud_codes", "without", "registers",
                 "operating_modes", "load_fraction")


_E = TypeVar("_E", bound=Enum)


def _enum_value(enum: type[_E], value: object, where: Fields, key: str) -> _E:
    try:
        return enum(value)
    except ValueError:
        names = ", ".join(str(m.value) for m in enum)
        raise where.error(f"unknown {key} {value!r}; expected one of: {names}", key) from None


def _load_register(reg: Reg, data: object, source: str, big_endian: bool) -> Register:
    f = Fields(data, source, f"register {reg.value}")
    f.reject_unknown(_REGISTER_FIELDS)
    encoding = _enum_value(Encoding, f.string("encoding", "unsigned"), f, "encoding")
    sign_bit = f.integer("sign_bit", None, lo=1, hi=31)
    if encoding is Encoding.SIGN_MAGNITUDE and sign_bit is None:
        raise f.error("sign_magnitude needs sign_bit")
    size = f.integer("size", lo=1, hi=4)
    try:
        codec = Codec(size=size, encoding=encoding, sign_bit=sign_bit, big_endian=big_endian)
    except ValueError as err:
        raise f.error(str(err)) from None
    return Register(
        reg=reg,
        address=f.integer("address", lo=0, hi=0xFFFF),
        size=size,
        access=_enum_value(Access, f.string("access"), f, "access"),
        area=_enum_value(Area, f.string("area"), f, "area"),
        codec=codec,
    )


def _int_keyed(f: Fields, key: str, what: str) -> dict[int, object]:
    section = f.mapping(key, what=what)
    out: dict[int, object] = {}
    for k, v in section.data.items():
        if isinstance(k, bool) or not isinstance(k, int):
            raise section.error(f"{what} keys must be integers, got {k!r}", k)
        out[k] = v
    return out


def load_table_file(path: str | os.PathLike[str]) -> tuple[ControlTable, list[ServoModel]]:
    """Parse one control-table file; every problem is a ``FILE:LINE: message`` UserError."""
    source = os.fspath(path)
    f = Fields(load_file(source), source, "control table")
    f.reject_unknown(_TOP_FIELDS)
    # The file's byte_order is its models' default; a model may give its own (the order is a
    # property of the model's firmware, not of the series: docs/scs0009-byte-order.md).
    order = f.string("byte_order", choices=("little", "big"))
    big_endian = order == "big"
    registers = _load_registers(f, source, big_endian)
    baud_rates = _load_baud_rates(f)
    modes = _load_operating_modes(f, registers)
    error_bits = _load_error_bits(f)
    units = _load_units(f)
    table = ControlTable(
        series=f.string("series"),
        protocol=f.string("protocol", choices=("dynamixel", "feetech")),
        big_endian=big_endian,
        registers=registers,
        baud_rates=baud_rates,
        operating_modes=modes,
        error_bits=error_bits,
        units=units,
        source=source,
    )
    models_f = f.mapping("models")
    models = [_load_model(str(name), data, source, table, order) for name, data in models_f.data.items()]
    return table, models


def _load_registers(f: Fields, source: str, big_endian: bool) -> dict[Reg, Register]:
    """The file's ``registers:``, none overlapping another."""
    registers: dict[Reg, Register] = {}
    regs = f.mapping("registers")
    for key, data in regs.data.items():
        reg = _enum_value(Reg, key, regs, "register")
        registers[reg] = _load_register(reg, data, source, big_endian)
    for a in registers.values():
        for b in registers.values():
            if a is not b and a.address < b.end and b.address < a.end:
                raise regs.error(f"registers {a.reg.value} and {b.reg.value} overlap", a.reg.value)
    return registers


def _load_baud_rates(f: Fields) -> dict[int, int]:
    """``baud_rates:``: register code → bits per second."""
    baud_rates: dict[int, int] = {}
    for code, rate in _int_keyed(f, "baud_rates", "baud_rates").items():
        if isinstance(rate, bool) or not isinstance(rate, int) or rate <= 0:
            raise f.error(f"baud rate for code {code} must be a positive integer, got {rate!r}", "baud_rates")
        baud_rates[code] = rate
    return baud_rates


def _load_operating_modes(f: Fields, registers: dict[Reg, Register]) -> dict[OperatingMode, int | None]:
    """``operating_modes:``: mode → its register value (None: the model has the mode but no register for it)."""
    modes_f = f.mapping("operating_modes")
    modes: dict[OperatingMode, int | None] = {}
    for key, value in modes_f.data.items():
        mode = _enum_value(OperatingMode, key, modes_f, "operating mode")
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise modes_f.error(f"operating mode {key} must be an integer register value or null", key)
        modes[mode] = value
    if any(v is not None for v in modes.values()) and Reg.OPERATING_MODE not in registers:
        raise modes_f.error("operating mode values given but there is no operating_mode register")
    return modes


def _load_error_bits(f: Fields) -> dict[int, str]:
    """``error_bits:``: bit 0..7 → its name."""
    error_bits: dict[int, str] = {}
    for bit, name in _int_keyed(f, "error_bits", "error_bits").items():
        if not 0 <= bit <= 7 or not isinstance(name, str):
            raise f.error(f"error bit {bit} must be 0..7 with a name", "error_bits")
        error_bits[bit] = name
    return error_bits


def _load_units(f: Fields) -> Units:
    """``units:``: what one register unit is worth (defaults where the file gives none)."""
    u = f.mapping("units")
    u.reject_unknown(("return_delay_us", "velocity_rpm", "velocity_ticks_per_s", "voltage_v", "load_fraction"))
    return Units(
        return_delay_us=u.number("return_delay_us", 2.0, lo=0),
        velocity_rpm=u.number("velocity_rpm", None, lo=0, lo_open=True),
        velocity_ticks_per_s=u.number("velocity_ticks_per_s", None, lo=0, lo_open=True),
        voltage_v=u.number("voltage_v", 0.1, lo=0, lo_open=True),
        load_fraction=u.number("load_fraction", None, lo=0, lo_open=True),
    )


def _load_model(name: str, data: object, source: str, table: ControlTable, order: str) -> ServoModel:
    """One entry of ``models:``, with its own variant of the series' table (``_model_table``)."""
    m = Fields(data, source, f"model {name}")
    m.reject_unknown(_MODEL_FIELDS)
    rng = m.sequence("position_range")
    if len(rng) != 2 or not all(isinstance(x, int) and not isinstance(x, bool) for x in rng) or rng[0] >= rng[1]:
        raise m.error("position_range must be [min, max] integers with min < max", "position_range")
    codes = tuple(m.sequence("baud_codes", []))
    for code in codes:
        if code not in table.baud_rates:
            raise m.error(f"baud code {code!r} is not in baud_rates", "baud_codes")
    model_big = m.string("byte_order", order, choices=("little", "big")) == "big"
    info = ModelInfo(
        name=name,
        model_number=m.integer("model_number", lo=0, hi=0xFFFF),
        ticks_per_rev=m.number("ticks_per_rev", lo=1),
        position_range=(rng[0], rng[1]),
        current_unit_ma=m.number("current_unit_ma", None, lo=0, lo_open=True),
        stall_current_ma=m.number("stall_current_ma", None, lo=0, lo_open=True),
        stall_torque_nm=m.number("stall_torque_nm", None, lo=0, lo_open=True),
        max_rpm=m.number("max_rpm", None, lo=0, lo_open=True),
        baud_codes=codes,
    )
    own = table if model_big == table.big_endian else _with_byte_order(table, model_big)
    return ServoModel(info=info, table=_model_table(own, m, source, model_big))


def _model_table(table: ControlTable, m: Fields, source: str, big_endian: bool) -> ControlTable:
    """A model's own variant of its series' table (the same series, so it shares a bus): registers
    it lacks (``without``), registers of its own (``registers``), its own operating modes and
    Present Load unit (``load_fraction``). The XC430 is one: no current sensing, Present Load instead."""
    if not any(m.has(k) for k in ("without", "registers", "operating_modes", "load_fraction")):
        return table
    registers = dict(table.registers)
    for name in m.sequence("without", []):
        reg = _enum_value(Reg, name, m, "register")
        if reg not in registers:
            raise m.error(f"without: {name} is not a register of the series", "without")
        del registers[reg]
    if m.has("registers"):
        own = m.mapping("registers")
        for key, data in own.data.items():
            reg = _enum_value(Reg, key, own, "register")
            registers[reg] = _load_register(reg, data, source, big_endian)
    modes = dict(table.operating_modes)
    if m.has("operating_modes"):
        mf = m.mapping("operating_modes")
        modes = {}
        for key, value in mf.data.items():
            if isinstance(value, bool) or not isinstance(value, int):
                raise mf.error(f"operating mode {key} must be an integer register value", key)
            modes[_enum_value(OperatingMode, key, mf, "operating mode")] = value
    units = table.units
    if m.has("load_fraction"):
        units = dataclasses.replace(units, load_fraction=m.number("load_fraction", lo=0, lo_open=True))
    return dataclasses.replace(table, registers=registers, operating_modes=modes, units=units)


def _with_byte_order(table: ControlTable, big_endian: bool) -> ControlTable:
    """The same table with every register's codec in the other byte order (one model's override)."""
    registers = {reg: dataclasses.replace(r, codec=dataclasses.replace(r.codec, big_endian=big_endian))
                 for reg, r in table.registers.items()}
    return dataclasses.replace(table, big_endian=big_endian, registers=registers)


DEFAULT_TABLE_FILES: tuple[str, ...] = ("dynamixel_x.yaml", "feetech_sts.yaml", "feetech_scs.yaml")


@dataclass
class TableRegistry:
    """The models of a set of control-table files, looked up by name or by (protocol, number)."""

    models: dict[str, ServoModel] = field(default_factory=dict)

    @classmethod
    def from_files(cls, paths: Sequence[str | os.PathLike[str]]) -> TableRegistry:
        registry = cls()
        for path in paths:
            _, models = load_table_file(path)
            for model in models:
                key = model.name.upper()
                if key in registry.models:
                    raise UserError(f"servo model {model.name} is defined twice", os.fspath(path))
                registry.models[key] = model
        return registry

    def model(self, name: str) -> ServoModel:
        try:
            return self.models[name.upper()]
        except KeyError:
            known = ", ".join(sorted(m.name for m in self.models.values()))
            raise UserError(f"unknown servo model {name!r}; known models: {known}") from None

    def by_number(self, protocol: str, number: int) -> ServoModel | None:
        for model in self.models.values():
            if model.protocol == protocol and model.info.model_number == number:
                return model
        return None

    def of_protocol(self, protocol: str) -> list[ServoModel]:
        return [m for m in self.models.values() if m.protocol == protocol]


@functools.lru_cache(maxsize=1)
def default_registry() -> TableRegistry:
    """The registry of the package's own control tables (loaded once; it is immutable data)."""
    base = resources.files("controller") / "data"
    return TableRegistry.from_files([str(base / name) for name in DEFAULT_TABLE_FILES])
