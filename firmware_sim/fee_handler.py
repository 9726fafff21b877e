"""Feetech SCS/STS instruction semantics on a bus of simulated servos.

`handle(bus, frame)` returns the status packets `(servo_id, bytes)` in wire order. A packet with a
bad checksum is ignored (the servo does not answer). The status error byte carries the latched
alarm bits (voltage 1, angle 2, overheat 4, overcurrent 8, overload 0x20) plus 0x40 when an
instruction or write was refused (read-only or undefined address, EEPROM while torque is on or the
Lock register is set, value out of range). Status Return Level 0: only PING and READ answer.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from firmware_sim import fee_codec as c
from firmware_sim.servo import W_OK, Servo

if TYPE_CHECKING:
    from firmware_sim.bus import SimBus

Reply = tuple[int, bytes]


def _status(s: Servo, err: int, params: bytes = b"") -> bytes:
    err |= s.alarm_bits
    cache = s.status_cache
    if cache is not None and cache[0] == err and cache[1] == params and cache[2] == s.id:
        return cache[3]
    pkt = c.encode_status(s.id, err, params)
    s.status_cache = (err, params, s.id, pkt)
    return pkt


def _answers(s: Servo, inst: int) -> bool:
    return inst in (c.PING, c.READ) or s.status_return_level >= 1


def _read(s: Servo, addr: int, n: int) -> tuple[int, bytes]:
    if n == 0 or addr + n > s.table.size:
        return c.ERR_INSTRUCTION, b""
    return 0, bytes(s.mem[addr:addr + n])


def handle(bus: SimBus, frame: c.Frame) -> list[Reply]:
    if not frame.crc_ok:
        return []
    inst = frame.instruction
    p = frame.params
    if frame.id == c.BROADCAST_ID:
        return _broadcast(bus, inst, p)
    s = bus.live.get(frame.id)
    if s is None:
        return []
    if inst == c.PING:
        return [(s.id, _status(s, 0))]
    if inst == c.READ:
        if len(p) != 2:
            return [(s.id, _status(s, c.ERR_INSTRUCTION))]
        bus.refresh()
        err, data = _read(s, p[0], p[1])
        return [(s.id, _status(s, err, data))]
    if inst in (c.WRITE, c.REG_WRITE):
        answers = _answers(s, inst)       # decided on arrival: the write may change level or ID
        sid = s.id
        err = c.ERR_INSTRUCTION
        if len(p) >= 2:
            addr, data = p[0], p[1:]
            if s.check_write(addr, data) == W_OK:
                err = 0
                if inst == c.REG_WRITE:
                    s.pending = (addr, data)
                else:
                    s.apply_write(addr, data)
                    bus.after_write(s)
        if not answers:
            return []
        return [(sid, c.encode_status(sid, err | s.alarm_bits))]
    if inst == c.ACTION:
        _action(bus, s)
        return [(s.id, _status(s, 0))] if _answers(s, inst) else []
    if inst in (c.RESET, c.REBOOT):
        refuse = bool(p) or (inst == c.RESET and s.torque_on)
        replies = [(s.id, _status(s, c.ERR_INSTRUCTION if refuse else 0))] if _answers(s, inst) else []
        if not refuse:
            if inst == c.REBOOT:
                s.reboot(bus.now)
            else:
                s.factory_reset(0x01)   # Feetech reset keeps the ID
                bus.reindex()
        return replies
    return [(s.id, _status(s, c.ERR_INSTRUCTION))] if _answers(s, inst) else []


def _action(bus: SimBus, s: Servo) -> None:
    if s.pending is None:
        return
    addr, data = s.pending
    s.pending = None
    if s.try_write(addr, data) == W_OK:
        bus.after_write(s)


def _broadcast(bus: SimBus, inst: int, p: bytes) -> list[Reply]:
    if inst == c.SYNC_WRITE:
        return _sync_write(bus, p)
    if inst == c.SYNC_READ and len(p) >= 3:
        bus.refresh()
        bus.last_read = (False, p[0], p[1], p[2:])    # pre-rendered after the next physics step
        return sync_replies(bus, p[0], p[1], p[2:])
    servos = list(bus.live.values())
    if inst == c.PING:
        return [(s.id, _status(s, 0)) for s in sorted(servos, key=lambda s: s.id)]
    if inst in (c.WRITE, c.REG_WRITE) and len(p) >= 2:
        for s in servos:
            if s.check_write(p[0], p[1:]) == W_OK:
                if inst == c.REG_WRITE:
                    s.pending = (p[0], p[1:])
                else:
                    s.apply_write(p[0], p[1:])
                    bus.after_write(s)
        return []
    if inst == c.ACTION:
        for s in servos:
            _action(bus, s)
        return []
    if inst == c.REBOOT and not p:
        for s in servos:
            s.reboot(bus.now)
    return []


def _sync_write(bus: SimBus, p: bytes) -> list[Reply]:
    if len(p) < 2 or p[1] == 0:
        return []
    addr, n = p[0], p[1]
    live = bus.live
    for i in range(2, len(p) - n, n + 1):
        s = live.get(p[i])
        if s is not None and s.try_write(addr, p[i + 1:i + 1 + n]) == W_OK and addr <= s.id_addr < addr + n:
            bus.after_write(s)          # an ID change: re-index the bus
    return []


def _sync_state(s: Servo, addr: int, end: int) -> tuple:
    """What a servo's sync-read reply is built from."""
    return (s.id, s.hw_error, s.mem[addr:end])


def sync_replies(bus: SimBus, addr: int, n: int, ids: bytes) -> list[Reply]:
    return bus.replies_for_read("sync", addr, n, ids, _fresh, _sync_state)


def _fresh(bus: SimBus, addr: int, n: int, ids: bytes) -> list[Reply]:
    out: list[Reply] = []
    live = bus.live
    for sid in ids:
        s = live.get(sid)
        if s is None:
            continue
        err, data = _read(s, addr, n)
        out.append((sid, _status(s, err, data)))
    return out


def prerender(bus: SimBus) -> None:
    """After a physics step, rebuild the replies to the last sync read (see dxl_handler)."""
    if bus.last_read is not None:
        _, addr, n, ids = bus.last_read
        sync_replies(bus, addr, n, ids)
