"""Device-side control tables: one YAML file per servo model in `firmware_sim/tables/`.

A `ControlTable` knows every register's address, size, access, area (EEPROM/RAM), default and
range, and how to encode/decode values in the model's byte order and sign convention. Lookups used
on the serving hot path (`reg_at`, `write_plan`) are precomputed or cached.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from functools import cache
from pathlib import Path
from typing import Any, Literal, cast

from firmware_sim.yamlfile import SimConfigError, line_of, load_yaml

TABLE_DIR = Path(__file__).resolve().parent / "tables"
SIGN_KINDS = ("none", "twos", "magnitude10", "magnitude11", "magnitude15")


@dataclass(frozen=True)
class Register:
    """One control-table entry."""

    name: str
    addr: int
    size: int
    writable: bool
    eeprom: bool
    default: int
    min: int | None
    max: int | None
    sign: str = "none"
    choices: tuple[int, ...] | None = None
    limit: str | None = None          # name of a register whose value bounds |value| (Data Limit)

    def in_range(self, value: int) -> bool:
        if self.choices is not None:
            return value in self.choices
        if self.min is not None and value < self.min:
            return False
        return not (self.max is not None and value > self.max)


def _sign_bit(sign: str) -> int:
    return int(sign[len("magnitude"):]) if sign.startswith("magnitude") else 0


ByteOrder = Literal["little", "big"]


def encode_value(value: int, size: int, sign: str, byteorder: ByteOrder) -> bytes:
    """Register value → device bytes (two's complement or sign-magnitude)."""
    if sign.startswith("magnitude"):
        bit = _sign_bit(sign)
        raw = (-value) | (1 << bit) if value < 0 else value
        return (raw & ((1 << (8 * size)) - 1)).to_bytes(size, byteorder)
    return (value & ((1 << (8 * size)) - 1)).to_bytes(size, byteorder)


def decode_value(data: bytes, sign: str, byteorder: ByteOrder) -> int:
    """Device bytes → register value (inverse of `encode_value` within the register's range)."""
    raw = int.from_bytes(data, byteorder)
    if sign == "twos":
        bits = 8 * len(data)
        return raw - (1 << bits) if raw & (1 << (bits - 1)) else raw
    if sign.startswith("magnitude"):
        bit = 1 << _sign_bit(sign)
        return -(raw & ~bit) if raw & bit else raw
    return raw


class Drive(Enum):
    """What the emulated motor does in an operating mode; each table names its mode numbers."""

    POSITION = "position"                    # goal position, clamped to the position limits
    EXTENDED_POSITION = "extended_position"  # goal position over many turns, no limit clamp
    CURRENT_POSITION = "current_position"    # goal position under a goal-current ceiling
    VELOCITY = "velocity"
    CURRENT = "current"
    PWM = "pwm"
    STEP = "step"


@dataclass
class ControlTable:
    """A model's control table plus the model facts the emulator needs."""

    model: str
    protocol: str
    model_number: int
    firmware_version: int
    byteorder: ByteOrder
    size: int
    registers: dict[str, Register]
    baud_rates: dict[int, int]
    operating_modes: dict[str, int]
    physics: dict[str, float]
    source: str = ""
    reg_at: list[Register | None] = field(default_factory=list)
    defaults: bytes = b""

    def __post_init__(self) -> None:
        self.reg_at = [None] * self.size
        image = bytearray(self.size)
        for reg in sorted(self.registers.values(), key=lambda r: r.addr):
            for a in range(reg.addr, reg.addr + reg.size):
                self.reg_at[a] = reg
            image[reg.addr:reg.addr + reg.size] = encode_value(reg.default, reg.size, reg.sign, self.byteorder)
        self.defaults = bytes(image)
        known = {d.value for d in Drive}
        for name in self.operating_modes:
            if name not in known:
                expected = ", ".join(sorted(known))
                raise SimConfigError(f"{self.source}: operating mode {name!r}, expected one of {expected}")
        self.drives: dict[int, Drive] = {number: Drive(name) for name, number in self.operating_modes.items()}
        self._plans: dict[tuple[int, int], tuple[tuple[Register, ...], bool] | None] = {}
        self._ro: dict[tuple[int, int], bool] = {}

    def __getitem__(self, name: str) -> Register:
        return self.registers[name]

    def encode(self, name: str, value: int) -> bytes:
        reg = self.registers[name]
        return encode_value(int(value), reg.size, reg.sign, self.byteorder)

    def decode(self, name: str, data: bytes) -> int:
        return decode_value(data, self.registers[name].sign, self.byteorder)

    def write_plan(self, addr: int, length: int) -> tuple[tuple[Register, ...], bool] | None:
        """The registers a write of `length` bytes at `addr` covers, and whether it splits one.

        None when the range leaves the table. Cached: the hot path writes the same ranges.
        """
        key = (addr, length)
        if key in self._plans:
            return self._plans[key]
        if addr < 0 or length <= 0 or addr + length > self.size:
            result = None
        else:
            regs: list[Register] = []
            split = False
            a = addr
            end = addr + length
            while a < end:
                reg = self.reg_at[a]
                if reg is None:
                    regs.append(_GAP)
                    a += 1
                    continue
                if reg.addr < addr or reg.addr + reg.size > end:
                    split = True
                regs.append(reg)
                a = reg.addr + reg.size
            result = (tuple(regs), split)
        self._plans[key] = result
        return result

    def read_only(self, addr: int, length: int) -> bool:
        """Whether [addr, addr+length) holds only read-only registers (and reserved bytes)."""
        key = (addr, length)
        ro = self._ro.get(key)
        if ro is None:
            plan = self.write_plan(addr, length)
            ro = self._ro[key] = plan is not None and all(not r.writable for r in plan[0])
        return ro

    def value_from_image(self, image: bytes | bytearray, name: str) -> int:
        reg = self.registers[name]
        return decode_value(bytes(image[reg.addr:reg.addr + reg.size]), reg.sign, self.byteorder)


_GAP = Register("<reserved>", -1, 1, False, False, 0, None, None)


def _require(mapping: Any, key: str, kind: type | tuple[type, ...], source: str, what: str) -> Any:
    if not isinstance(mapping, dict) or key not in mapping:
        line = getattr(mapping, "line", None)
        raise SimConfigError(f"{what}: missing `{key}`", source, line)
    value = mapping[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        line = line_of(mapping, key)
        raise SimConfigError(f"{what}: `{key}` is {value!r}, expected {getattr(kind, '__name__', kind)}",
                             source, line)
    return value


REGISTER_KEYS = frozenset({"addr", "size", "access", "area", "default", "min", "max", "signed", "sign",
                           "choices", "limit"})
NEEDED_REGISTERS = ("model_number", "id", "baud_rate", "return_delay_time", "status_return_level",
                    "torque_enable", "goal_position", "present_position", "min_position_limit",
                    "max_position_limit", "present_temperature", "temperature_limit")
PHYSICS_KEYS = ("ticks_per_rev", "max_rpm", "stall_torque_nm", "stall_current_ma", "nominal_voltage_v",
                "velocity_unit_rpm", "acceleration_unit_rpm2", "current_unit_ma", "voltage_unit_v",
                "ambient_c", "thermal_rise_at_stall_c", "thermal_time_constant_s", "position_center")


def parse_table(data: Any, source: str) -> ControlTable:
    """Validate a loaded table file and build its ControlTable."""
    if not isinstance(data, dict):
        raise SimConfigError("control table: expected a mapping at the top", source, 1)
    model = _require(data, "model", str, source, "control table")
    protocol = _require(data, "protocol", str, source, "control table")
    if protocol not in ("dynamixel", "feetech"):
        raise SimConfigError(f"protocol {protocol!r}, expected dynamixel or feetech", source,
                             line_of(data, "protocol"))
    byteorder = _require(data, "byte_order", str, source, "control table")
    if byteorder not in ("little", "big"):
        raise SimConfigError(f"byte_order {byteorder!r}, expected little or big", source,
                             line_of(data, "byte_order"))
    size = _require(data, "table_size", int, source, "control table")
    registers = _parse_registers(_require(data, "registers", dict, source, "control table"), size, source)
    baud = {int(k): int(v) for k, v in _require(data, "baud_rates", dict, source, "control table").items()}
    modes = {str(k): int(v) for k, v in _require(data, "operating_modes", dict, source, "control table").items()}
    physics = {str(k): float(v) for k, v in _require(data, "physics", dict, source, "control table").items()}
    for key in PHYSICS_KEYS:
        if key not in physics:
            raise SimConfigError(f"physics: missing `{key}`", source, line_of(data, "physics"))
    return ControlTable(
        model=model, protocol=protocol, model_number=_require(data, "model_number", int, source, "control table"),
        firmware_version=int(data.get("firmware_version", 0)), byteorder=cast(ByteOrder, byteorder), size=size,
        registers=registers, baud_rates=baud, operating_modes=modes, physics=physics, source=source,
    )


def _parse_registers(regs_in: Any, size: int, source: str) -> dict[str, Register]:
    """Every register of the `registers` mapping, none overlapping another, each `limit` naming a
    register, and all those the emulator needs present."""
    registers: dict[str, Register] = {}
    occupied: dict[int, str] = {}
    for name, spec in regs_in.items():
        registers[name] = _parse_register(name, spec, regs_in.line_of(name), size, occupied, source)
    for reg in registers.values():
        if reg.limit is not None and reg.limit not in registers:
            raise SimConfigError(f"register {reg.name}: limit names unknown register {reg.limit!r}", source,
                                 regs_in.line_of(reg.name))
    for name in NEEDED_REGISTERS:
        if name not in registers:
            raise SimConfigError(f"control table lacks the `{name}` register the emulator needs", source,
                                 regs_in.line)
    return registers


def _parse_register(name: str, spec: Any, line: int | None, size: int, occupied: dict[int, str],
                    source: str) -> Register:
    """One register's entry; marks its bytes in `occupied` (address -> register name)."""
    what = f"register {name}"
    if not isinstance(spec, dict):
        raise SimConfigError(f"{what}: expected a mapping {{addr, size, access, area, default}}", source, line)
    unknown = set(spec) - REGISTER_KEYS
    if unknown:
        raise SimConfigError(f"{what}: unknown key(s) {sorted(unknown)}", source, line)
    addr = _require(spec, "addr", int, source, what)
    rsize = _require(spec, "size", int, source, what)
    if rsize not in (1, 2, 4) or addr < 0 or addr + rsize > size:
        raise SimConfigError(f"{what}: addr {addr} size {rsize} does not fit a table of {size} bytes "
                             "with size 1, 2 or 4", source, line)
    access = _require(spec, "access", str, source, what)
    area = _require(spec, "area", str, source, what)
    if access not in ("R", "RW") or area not in ("eeprom", "ram"):
        raise SimConfigError(f"{what}: access {access!r} / area {area!r}, expected R|RW and eeprom|ram",
                             source, line)
    sign = spec.get("sign", "twos" if spec.get("signed") else "none")
    if sign not in SIGN_KINDS:
        raise SimConfigError(f"{what}: sign {sign!r}, expected one of {SIGN_KINDS}", source, line)
    for a in range(addr, addr + rsize):
        if a in occupied:
            raise SimConfigError(f"{what}: overlaps register {occupied[a]} at address {a}", source, line)
        occupied[a] = name
    choices = spec.get("choices")
    reg = Register(
        name=name, addr=addr, size=rsize, writable=access == "RW", eeprom=area == "eeprom",
        default=int(_require(spec, "default", int, source, what)),
        min=spec.get("min"), max=spec.get("max"), sign=sign,
        choices=tuple(choices) if choices is not None else None, limit=spec.get("limit"),
    )
    if reg.writable and not reg.in_range(reg.default):
        raise SimConfigError(f"{what}: default {reg.default} is outside its own range", source, line)
    return reg


def available_models() -> list[str]:
    return sorted(p.stem for p in TABLE_DIR.glob("*.yaml"))


@cache
def load_table(model: str) -> ControlTable:
    """The control table of a model name such as ``"XL330-M288"``; SimConfigError if unknown."""
    path = TABLE_DIR / f"{model}.yaml"
    if not path.is_file():
        raise SimConfigError(f"unknown servo model {model!r}, expected one of {', '.join(available_models())}")
    return parse_table(load_yaml(path), str(path))
