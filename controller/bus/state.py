"""Sync-read block layout and decoding into ``ServoState`` (signed, physical units).

For one model and a set of wanted ``StateField``s this picks the smallest contiguous register block,
precompiles a ``struct`` layout for it (one ``unpack_from`` per servo, gaps skipped, byte order from
the table) and knows each field's unit: ticks, ticks/s, mA, fraction of stall torque, V, °C.
Feetech sign-magnitude words are fixed up after the unpack; two's complement ones unpack signed.
"""
from __future__ import annotations

import dataclasses
import struct
from collections.abc import Callable, Iterable

from controller.bus.base import ServoState, StateField, servo_state_from
from controller.bus.codecs import Encoding, decode_sign_magnitude
from controller.bus.tables import Reg, Register, ServoModel

#: ``sink(servo id, buffer, offset of the servo's block in it, status error byte)``: where a bus hands
#: each block of a sync read as soon as its reply is checked (``StateDecoder.collector`` makes one)
BlockSink = Callable[[int, bytes, int, int], None]

_CODES_UNSIGNED = {1: "B", 2: "H", 4: "I"}
_CODES_SIGNED = {1: "b", 2: "h", 4: "i"}


def registers_for(model: ServoModel, fields: Iterable[StateField]) -> list[Register]:
    """The present-value registers that carry ``fields`` on this model (position always)."""
    table = model.table
    wanted = set(fields) | {StateField.POSITION}
    regs: dict[Reg, Register] = {Reg.PRESENT_POSITION: table[Reg.PRESENT_POSITION]}

    def add(reg: Reg) -> None:
        if table.has(reg):
            regs[reg] = table[reg]

    if StateField.VELOCITY in wanted:
        add(Reg.PRESENT_VELOCITY)
    if StateField.CURRENT in wanted:
        add(Reg.PRESENT_CURRENT)
    if StateField.LOAD in wanted:
        if table.has(Reg.PRESENT_LOAD):
            add(Reg.PRESENT_LOAD)
        elif model.info.stall_current_ma is not None:
            add(Reg.PRESENT_CURRENT)
    if StateField.VOLTAGE in wanted:
        add(Reg.PRESENT_VOLTAGE)
    if StateField.TEMPERATURE in wanted:
        add(Reg.PRESENT_TEMPERATURE)
    if StateField.MOVING in wanted:
        add(Reg.MOVING)
    return sorted(regs.values(), key=lambda r: r.address)


def _mark_alarm(values: dict[str, object], bits: int, names: Callable[[int], tuple[str, ...]]) -> None:
    """Put a non-zero status's hardware-error bits and their names into a state's field dict."""
    if bits:
        values["error_bits"] = bits
        values["errors"] = names(bits)


def _block_layout(regs: list[Register], big_endian: bool) -> tuple[str, dict[Reg, int], list[tuple[int, int]]]:
    """The block's ``struct`` format (gaps skipped, two's complement words signed), each register's
    word index, and the (word index, sign bit) of its sign-magnitude words."""
    fmt = ">" if big_endian else "<"
    pos = regs[0].address
    slot: dict[Reg, int] = {}
    signmag: list[tuple[int, int]] = []
    for i, r in enumerate(regs):
        if r.address > pos:
            fmt += f"{r.address - pos}x"
        if r.codec.encoding is Encoding.TWOS_COMPLEMENT:
            fmt += _CODES_SIGNED[r.size]
        else:
            fmt += _CODES_UNSIGNED[r.size]
            if r.codec.encoding is Encoding.SIGN_MAGNITUDE:
                assert r.codec.sign_bit is not None
                signmag.append((i, r.codec.sign_bit))
        slot[r.reg] = i
        pos = r.end
    return fmt, slot, signmag


class StateDecoder:
    """Turns one servo's raw block (bytes from a sync read) into a ``ServoState``."""

    def __init__(self, model: ServoModel, fields: Iterable[StateField]) -> None:
        self.model = model
        regs = registers_for(model, fields)
        self.registers = tuple(r.reg for r in regs)
        self.start = regs[0].address
        self.length = regs[-1].end - self.start
        fmt, slot, signmag = _block_layout(regs, model.table.big_endian)
        self._struct = struct.Struct(fmt)
        self._unpack = self._struct.unpack
        self._unpack_from = self._struct.unpack_from
        self._signmag = tuple(signmag)
        self._mask = {i: (1 << (bit + 1)) - 1 for i, bit in signmag}
        # (index, mask of sign + magnitude bits, sign bit value, magnitude mask) per sign-magnitude word
        self._signmag_fix = tuple((i, (1 << (bit + 1)) - 1, 1 << bit, (1 << bit) - 1) for i, bit in signmag)
        self._locate_fields(model, slot, set(fields))
        self._plan_collector()
        # Every ServoState field, None where this block does not carry it; decode fills in the rest.
        self._template: dict[str, object] = {
            "id": 0, "position": 0, "velocity": None, "load": None, "current_ma": None, "voltage_v": None,
            "temperature_c": None, "moving": None, "error_bits": 0, "errors": (),
        }
        assert list(self._template) == [f.name for f in dataclasses.fields(ServoState)]

    def _locate_fields(self, model: ServoModel, slot: dict[Reg, int], wanted: set[StateField]) -> None:
        """Each field's word index in the block (None: not carried) and its unit scale."""
        units = model.table.units
        info = model.info
        self._i_pos = slot[Reg.PRESENT_POSITION]
        self._i_vel = slot.get(Reg.PRESENT_VELOCITY)
        self._vel_scale = model.velocity_ticks_per_s if self._i_vel is not None else 0.0
        self._i_cur = slot.get(Reg.PRESENT_CURRENT) if info.current_unit_ma is not None else None
        self._cur_scale = info.current_unit_ma or 0.0
        self._i_load = slot.get(Reg.PRESENT_LOAD)
        self._load_scale = units.load_fraction or 0.0
        self._load_from_current = (
            self._i_load is None and self._i_cur is not None and info.stall_current_ma is not None
            and StateField.LOAD in wanted
        )
        self._stall_ma = info.stall_current_ma or 1.0
        self._want_current = StateField.CURRENT in wanted
        self._i_volt = slot.get(Reg.PRESENT_VOLTAGE)
        self._volt_scale = units.voltage_v
        self._i_temp = slot.get(Reg.PRESENT_TEMPERATURE)
        self._i_moving = slot.get(Reg.MOVING)
        self._error_names = model.table.error_names

    def _plan_collector(self) -> None:
        """collector's plan: the words read as word × scale, and whether a block is the position
        alone (then its sign-magnitude fix, if any, is done in place, without a list copy)."""
        scaled: list[tuple[str, int, float]] = []
        if self._i_vel is not None:
            scaled.append(("velocity", self._i_vel, self._vel_scale))
        if self._i_cur is not None and self._want_current:
            scaled.append(("current_ma", self._i_cur, self._cur_scale))
        if self._i_load is not None:
            scaled.append(("load", self._i_load, self._load_scale))
        if self._i_volt is not None:
            scaled.append(("voltage_v", self._i_volt, self._volt_scale))
        self._scaled = tuple(scaled)
        self._pos_fix = next((f for f in self._signmag_fix if f[0] == self._i_pos), None)
        self._position_only = not (
            any(f[0] != self._i_pos for f in self._signmag_fix) or scaled or self._load_from_current
            or self._i_temp is not None or self._i_moving is not None)

    def words(self, data: bytes | bytearray | list[int]) -> list[int]:
        """The block's register values in address order, sign-decoded."""
        if len(data) != self.length:
            raise ValueError(f"expected {self.length} bytes of state, got {len(data)}")
        words = list(self._struct.unpack_from(bytes(data)))
        for i, bit in self._signmag:
            words[i] = decode_sign_magnitude(words[i] & self._mask[i], bit)
        return words

    def decode(self, servo_id: int, data: bytes | bytearray | list[int], error_bits: int = 0) -> ServoState:
        """One servo's block (exactly ``length`` bytes) → its ServoState."""
        if len(data) != self.length:
            raise ValueError(f"expected {self.length} bytes of state, got {len(data)}")
        return self._build(servo_id, self._unpack(data if type(data) is bytes else bytes(data)), error_bits)

    def decode_from(self, servo_id: int, buffer: bytes, offset: int, error_bits: int = 0) -> ServoState:
        """The block at ``offset`` inside a whole reply packet (no slice copied); the caller has
        checked that the packet holds ``offset + length`` bytes."""
        return self._build(servo_id, self._unpack_from(buffer, offset), error_bits)

    def collector(self, out: dict[int, ServoState | None], alarmed: list[tuple[int, bytes, int, int]],
                  ) -> BlockSink:
        """``put(id, buffer, offset, status)``: decode one servo's block into ``out[id]``, the same
        state ``decode_from`` gives. A bus hands each block over as soon as its reply is checked, so
        a sync read's states are decoded while the later replies are still on the wire; the
        per-field lookups are done here, once per read, not once per servo.

        A block whose status is not zero is only noted: ``out[id]`` is None (keeping the id's place)
        and ``(id, buffer, offset, status)`` goes to ``alarmed``, for the caller to decode once the
        read is over with the alarm bits, which may take a bus transaction of their own (Dynamixel
        reads Hardware Error Status) that must not start while replies are still coming in."""
        if self._position_only:      # what a fast feedback loop asks for
            return self._position_collector(out, alarmed)
        return self._full_collector(out, alarmed)

    def _position_collector(self, out: dict[int, ServoState | None], alarmed: list[tuple[int, bytes, int, int]],
                            ) -> BlockSink:
        """``collector`` for a block that is the position alone: no list copy, the sign fixed in place."""
        unpack_from, template, new = self._unpack_from, self._template, servo_state_from
        i_pos = self._i_pos
        signed = self._pos_fix is not None
        _, pos_mask, pos_sign, pos_magnitude = self._pos_fix or (0, 0, 0, 0)

        def put(sid: int, buffer: bytes, offset: int, status: int) -> None:
            if status:
                out[sid] = None
                alarmed.append((sid, buffer, offset, status))
                return
            v = template.copy()
            v["id"] = sid
            position = unpack_from(buffer, offset)[i_pos]
            if signed:
                position &= pos_mask
                if position & pos_sign:
                    position = -(position & pos_magnitude)
            v["position"] = position
            out[sid] = new(v)
        return put

    def _full_collector(self, out: dict[int, ServoState | None], alarmed: list[tuple[int, bytes, int, int]],
                        ) -> BlockSink:
        """``collector`` for a block of several fields: every word as ``_build`` reads it."""
        unpack_from, template, new = self._unpack_from, self._template, servo_state_from
        i_pos = self._i_pos
        fixes, scaled = self._signmag_fix, self._scaled
        i_cur = self._i_cur if self._load_from_current else None
        cur_scale, stall_ma = self._cur_scale, self._stall_ma
        i_temp, i_moving = self._i_temp, self._i_moving

        def put_all(sid: int, buffer: bytes, offset: int, status: int) -> None:
            if status:
                out[sid] = None
                alarmed.append((sid, buffer, offset, status))
                return
            w: tuple[int, ...] | list[int] = unpack_from(buffer, offset)
            if fixes:
                w = list(w)
                for i, mask, sign, magnitude in fixes:
                    raw = w[i] & mask
                    w[i] = -(raw & magnitude) if raw & sign else raw
            v = template.copy()
            v["id"] = sid
            v["position"] = w[i_pos]
            for name, i, scale in scaled:
                v[name] = w[i] * scale
            if i_cur is not None:
                v["load"] = w[i_cur] * cur_scale / stall_ma     # as _build: current, then / stall
            if i_temp is not None:
                v["temperature_c"] = float(w[i_temp])
            if i_moving is not None:
                v["moving"] = bool(w[i_moving])
            out[sid] = new(v)
        return put_all

    def _build(self, servo_id: int, words: tuple[int, ...], error_bits: int) -> ServoState:
        w: tuple[int, ...] | list[int] = words
        if self._signmag_fix:
            w = list(words)
            for i, mask, sign, magnitude in self._signmag_fix:
                raw = w[i] & mask
                w[i] = -(raw & magnitude) if raw & sign else raw
        v = self._template.copy()
        v["id"] = servo_id
        v["position"] = w[self._i_pos]
        if self._i_vel is not None:
            v["velocity"] = w[self._i_vel] * self._vel_scale
        if self._i_cur is not None:
            current = w[self._i_cur] * self._cur_scale
            if self._want_current:
                v["current_ma"] = current
            if self._load_from_current:
                v["load"] = current / self._stall_ma
        if self._i_load is not None:
            v["load"] = w[self._i_load] * self._load_scale
        if self._i_volt is not None:
            v["voltage_v"] = w[self._i_volt] * self._volt_scale
        if self._i_temp is not None:
            v["temperature_c"] = float(w[self._i_temp])
        if self._i_moving is not None:
            v["moving"] = bool(w[self._i_moving])
        _mark_alarm(v, error_bits, self._error_names)
        return servo_state_from(v)
