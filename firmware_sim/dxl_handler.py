"""Dynamixel Protocol 2.0 instruction semantics on a bus of simulated servos.

`handle(bus, frame)` executes one instruction packet and returns the status packets the servos
send back, in wire order, as `(servo_id, bytes)` pairs. Half-duplex rules: one reply per addressed
servo, none for broadcast except PING and the reads, replies in request order for sync/bulk reads.
Status Return Level: 0 → only PING answers, 1 → PING and reads, 2 → everything.
"""
from __future__ import annotations

import struct
from typing import TYPE_CHECKING

from firmware_sim import dxl_codec as c
from firmware_sim.servo import W_ACCESS, W_FAIL, W_LENGTH, W_LIMIT, W_OK, W_RANGE, Servo

if TYPE_CHECKING:
    from firmware_sim.bus import SimBus

Reply = tuple[int, bytes]

_WERR = {W_OK: 0, W_ACCESS: c.ERR_ACCESS, W_RANGE: c.ERR_DATA_RANGE, W_LENGTH: c.ERR_DATA_LENGTH,
         W_LIMIT: c.ERR_DATA_LIMIT, W_FAIL: c.ERR_RESULT_FAIL}
_READS = (c.READ, c.SYNC_READ, c.BULK_READ, c.FAST_SYNC_READ, c.FAST_BULK_READ)


def _status(servo: Servo, err: int, params: bytes = b"") -> bytes:
    if servo.hw_error:
        err |= c.ALERT
    cache = servo.status_cache
    if cache is not None and cache[0] == err and cache[1] == params and cache[2] == servo.id:
        return cache[3]     # same answer as last time: skip the CRC
    pkt = c.encode_status(servo.id, err, params)
    servo.status_cache = (err, params, servo.id, pkt)
    return pkt


def _answers(servo: Servo, instruction: int) -> bool:
    level = servo.status_return_level
    return instruction == c.PING or level >= 2 or (level == 1 and instruction in _READS)


def _read(servo: Servo, addr: int, length: int) -> tuple[int, bytes]:
    end = addr + length
    if length == 0 or end > servo.table.size:
        return c.ERR_ACCESS, b""
    return 0, bytes(servo.mem[addr:end])


def handle(bus: SimBus, frame: c.Frame) -> list[Reply]:
    """Execute one instruction packet; the status packets to send, in order."""
    inst = frame.instruction
    target = frame.id
    p = frame.params
    if not frame.crc_ok:
        servo = bus.live.get(target)
        if servo is not None and target != c.BROADCAST_ID:
            return [(servo.id, _status(servo, c.ERR_CRC))]
        return []
    if target == c.BROADCAST_ID:
        return _broadcast(bus, inst, p)
    servo = bus.live.get(target)
    if servo is None:
        return []
    if inst in (c.REBOOT, c.FACTORY_RESET):
        return _reset(bus, servo, inst, p)
    answers = _answers(servo, inst)        # decided on arrival: a write may change the level or the ID
    err, params = _unicast(bus, servo, inst, p)
    if err < 0 or not answers:
        return []
    if servo.id != target:
        # the status of an ID change still comes from the old ID
        alert = c.ALERT if servo.hw_error else 0
        return [(target, c.encode_status(target, err | alert, params))]
    return [(target, _status(servo, err, params))]


def _unicast(bus: SimBus, s: Servo, inst: int, p: bytes) -> tuple[int, bytes]:
    """(error number, params) for a packet addressed to one servo; error -1 = no reply."""
    if inst == c.PING:
        return 0, bytes((s.table.model_number & 0xFF, s.table.model_number >> 8, s.table.firmware_version))
    if inst == c.READ:
        if len(p) != 4:
            return c.ERR_DATA_LENGTH, b""
        bus.refresh()
        return _read(s, p[0] | (p[1] << 8), p[2] | (p[3] << 8))
    if inst in (c.WRITE, c.REG_WRITE):
        if len(p) < 3:
            return c.ERR_DATA_LENGTH, b""
        addr = p[0] | (p[1] << 8)
        data = p[2:]
        res = s.check_write(addr, data)
        if res != W_OK:
            return _WERR[res], b""
        if inst == c.REG_WRITE:
            s.pending = (addr, data)
            s.publish()
            return 0, b""
        res = s.apply_write(addr, data)
        bus.after_write(s)
        return _WERR[res], b""
    if inst == c.ACTION:
        if len(p) != 0:
            return c.ERR_DATA_LENGTH, b""
        _action(bus, s)
        return 0, b""
    if inst == c.CLEAR:
        if not s.supports_clear:
            return c.ERR_INSTRUCTION, b""
        if len(p) != 5 or p[1:] != b"\x44\x58\x4c\x22" or p[0] != 0x01:
            return c.ERR_DATA_RANGE if len(p) == 5 else c.ERR_DATA_LENGTH, b""
        if s.torque_on and abs(s.vel) > 0:
            return c.ERR_RESULT_FAIL, b""
        s.clear_multi_turn()               # the count restarts; the shaft does not move
        return 0, b""
    return c.ERR_INSTRUCTION, b""


def _reset(bus: SimBus, s: Servo, inst: int, p: bytes) -> list[Reply]:
    """REBOOT / FACTORY_RESET: the status goes out (with the old ID) before the reset happens."""
    if inst == c.REBOOT:
        err = c.ERR_DATA_LENGTH if p else 0
    elif len(p) != 1:
        err = c.ERR_DATA_LENGTH
    elif p[0] not in (0x01, 0x02, 0xFF):
        err = c.ERR_DATA_RANGE
    else:
        err = c.ERR_ACCESS if s.torque_on else 0
    replies = [(s.id, _status(s, err))] if _answers(s, inst) else []
    if err == 0:
        if inst == c.REBOOT:
            s.reboot(bus.now)
        else:
            s.factory_reset(p[0])
            bus.reindex()
    return replies


def _action(bus: SimBus, s: Servo) -> None:
    if s.pending is None:
        return
    addr, data = s.pending
    s.pending = None
    if s.try_write(addr, data) == W_OK:
        bus.after_write(s)
    s.publish()


def _broadcast(bus: SimBus, inst: int, p: bytes) -> list[Reply]:
    servos = list(bus.live.values())
    if inst == c.PING:
        # every servo answers in its own reply slot, lowest ID first
        return [(s.id, _status(s, 0, bytes((s.table.model_number & 0xFF, s.table.model_number >> 8,
                                             s.table.firmware_version))))
                for s in sorted(servos, key=lambda s: s.id)]
    if inst in (c.WRITE, c.REG_WRITE):
        if len(p) >= 3:
            addr = p[0] | (p[1] << 8)
            for s in servos:
                if s.check_write(addr, p[2:]) == W_OK:
                    if inst == c.REG_WRITE:
                        s.pending = (addr, p[2:])
                    else:
                        s.apply_write(addr, p[2:])
                        bus.after_write(s)
        return []
    if inst == c.ACTION:
        for s in servos:
            _action(bus, s)
        return []
    if inst == c.SYNC_WRITE:
        return _sync_write(bus, p)
    if inst == c.BULK_WRITE:
        return _bulk_write(bus, p)
    if inst in (c.SYNC_READ, c.FAST_SYNC_READ):
        return _sync_read(bus, p, inst == c.FAST_SYNC_READ)
    if inst in (c.BULK_READ, c.FAST_BULK_READ):
        return _bulk_read(bus, p, inst == c.FAST_BULK_READ)
    if inst == c.REBOOT and not p:
        for s in servos:
            s.reboot(bus.now)
        return []
    if inst == c.FACTORY_RESET:
        # broadcast factory reset keeps IDs (0xFF would give every servo ID 1)
        if len(p) == 1 and p[0] in (0x01, 0x02):
            for s in servos:
                if not s.torque_on:
                    s.factory_reset(p[0])
            bus.reindex()
        return []
    return []


_GOAL_STRUCTS: dict[int, struct.Struct] = {}


def _goal_struct(count: int) -> struct.Struct:
    st = _GOAL_STRUCTS.get(count)
    if st is None:
        st = _GOAL_STRUCTS[count] = struct.Struct("<" + "Bi" * count)
    return st


def _sync_write(bus: SimBus, p: bytes) -> list[Reply]:
    if len(p) < 4:
        return []
    addr = p[0] | (p[1] << 8)
    n = p[2] | (p[3] << 8)
    if n == 0:
        return []
    stride = n + 1
    live = bus.live
    count = (len(p) - 4) // stride
    if n == 4 and count and bus.goal4_fast:
        # every servo an X-series goal position: unpack all ids and values in one call
        values = _goal_struct(count).unpack_from(p, 4)
        for k in range(0, 2 * count, 2):
            s = live.get(values[k])
            if s is not None and s.write_goal4(values[k + 1], p, 5 + (k >> 1) * 5, addr) != W_OK:
                continue
        return []
    for i in range(4, len(p) - n, stride):
        s = live.get(p[i])
        if s is None:
            continue
        if s.try_write(addr, p[i + 1:i + 1 + n]) == W_OK and addr <= s.id_addr < addr + n:
            bus.after_write(s)          # an ID change: re-index the bus
    return []


def _bulk_write(bus: SimBus, p: bytes) -> list[Reply]:
    i = 0
    by_id = bus.live
    while i + 5 <= len(p):
        sid = p[i]
        addr = p[i + 1] | (p[i + 2] << 8)
        n = p[i + 3] | (p[i + 4] << 8)
        data = p[i + 5:i + 5 + n]
        i += 5 + n
        if len(data) != n:
            break
        s = by_id.get(sid)
        if s is None:
            continue
        if s.try_write(addr, data) == W_OK:
            bus.after_write(s)
    return []


def _sync_read(bus: SimBus, p: bytes, fast: bool) -> list[Reply]:
    if len(p) < 5:
        return []
    addr = p[0] | (p[1] << 8)
    n = p[2] | (p[3] << 8)
    ids = p[4:]
    bus.refresh()
    bus.last_read = (fast, addr, n, ids)      # pre-rendered after the next physics step
    if fast:
        return _fast_sync(bus, addr, n, ids)
    return _sync_replies(bus, addr, n, ids)


def _fast_sync(bus: SimBus, addr: int, n: int, ids: bytes) -> list[Reply]:
    return bus.replies_for_read("fast", addr, n, ids, _fast_sync_fresh)


def _fast_sync_fresh(bus: SimBus, addr: int, n: int, ids: bytes) -> list[Reply]:
    reads = [(sid, addr, n) for sid in ids]
    if all(s.table.read_only(addr, n) for s in bus.model_servos):
        return _fast_packet(bus, reads)
    return _fast_read(bus, reads)


def _sync_state(s: Servo, addr: int, end: int) -> tuple:
    """What a servo's sync-read reply is built from."""
    return (s.id, s.hw_error, s.status_return_level, s.mem[addr:end])


def _sync_replies(bus: SimBus, addr: int, n: int, ids: bytes) -> list[Reply]:
    return bus.replies_for_read("sync", addr, n, ids, _sync_replies_fresh, _sync_state)


def _sync_replies_fresh(bus: SimBus, addr: int, n: int, ids: bytes) -> list[Reply]:
    out: list[Reply] = []
    live = bus.live
    for sid in ids:
        s = live.get(sid)
        if s is None or s.status_return_level < 1:
            continue
        end = addr + n
        if n and end <= s.table.size:
            out.append((sid, _status(s, 0, bytes(s.mem[addr:end]))))
        else:
            out.append((sid, _status(s, c.ERR_ACCESS)))
    return out


def prerender(bus: SimBus) -> None:
    """After a physics step, build the replies to the last sync read again so the next identical
    request (the common case: a controller polls the same registers) is answered from cache."""
    last = bus.last_read
    if last is None:
        return
    fast, addr, n, ids = last
    if fast:
        _fast_sync(bus, addr, n, ids)
    else:
        _sync_replies(bus, addr, n, ids)


def _bulk_requests(p: bytes) -> list[tuple[int, int, int]]:
    reqs = []
    for i in range(0, len(p) - 4, 5):
        reqs.append((p[i], p[i + 1] | (p[i + 2] << 8), p[i + 3] | (p[i + 4] << 8)))
    return reqs


def _bulk_read(bus: SimBus, p: bytes, fast: bool) -> list[Reply]:
    if len(p) < 5 or len(p) % 5:
        return []
    reqs = _bulk_requests(p)
    bus.refresh()
    if fast:
        return _fast_read(bus, reqs)
    out: list[Reply] = []
    for sid, addr, n in reqs:
        s = bus.live.get(sid)
        if s is None or s.status_return_level < 1:
            continue
        err, data = _read(s, addr, n)
        out.append((sid, _status(s, err, data)))
    return out


_HEAD_CRC: dict[bytes, int] = {}


def _fast_read(bus: SimBus, reqs: list[tuple[int, int, int]]) -> list[Reply]:
    """FAST_SYNC_READ / FAST_BULK_READ: one status packet (ID 0xFE) that the servos fill in turn.

    Layout after INST 0x55: per servo ERR, ID, DATA, CRC16 — each servo's CRC covers the packet up
    to the end of its own data, the last servo's CRC is the packet CRC. Length is fixed by the
    request, so a servo that does not answer leaves a hole and the packet arrives short (the SDK
    reports RX_CORRUPT/TIMEOUT, as on a real bus). No byte stuffing (the SDK does not remove it).
    """
    live = bus.live
    datas = []
    for sid, addr, n in reqs:
        s = live.get(sid)
        datas.append(None if s is None or s.status_return_level < 1 else (s.hw_error, s.mem[addr:addr + n]))
    key = (("fast", *tuple(reqs)), tuple(datas))
    cached = bus.reply_cache.get(key[0])
    if cached is not None and cached[0] == key[1]:
        return cached[1]                        # same request, same data: the same packet
    out = _fast_packet(bus, reqs)
    bus.cache_replies(key[0], key[1], out)
    return out


def _fast_packet(bus: SimBus, reqs: list[tuple[int, int, int]]) -> list[Reply]:
    total = 1 + sum(n + 4 for _, _, n in reqs)
    if total + 7 > c.MAX_PACKET:
        bus.note("fast read: the reply would exceed the packet size, ignored")
        return []
    head = bytes((0xFF, 0xFF, 0xFD, 0x00, c.BROADCAST_ID, total & 0xFF, total >> 8, c.STATUS))
    crc = _HEAD_CRC.get(head)
    if crc is None:
        crc = _HEAD_CRC[head] = c.crc16(head)
    pair = c.PAIR_TABLE
    crc16 = c.crc16
    live = bus.live
    out: list[Reply] = []
    missing = False
    for sid, addr, n in reqs:
        s = live.get(sid)
        if s is None or s.status_return_level < 1:
            missing = True              # it stays silent: its part of the packet is missing
            continue
        end = addr + n
        if n and end <= s.table.size:
            seg = bytes((c.ALERT if s.hw_error else 0, sid)) + s.mem[addr:end]
        else:
            seg = bytes((c.ERR_ACCESS | (c.ALERT if s.hw_error else 0), sid)) + bytes(n)
        crc = crc16(seg, crc)
        lo, hi = crc & 0xFF, crc >> 8
        out.append((sid, seg + bytes((lo, hi))))
        crc = pair[crc ^ ((lo << 8) | hi)]          # the CRC bytes are part of what follows
    if not out:
        return []
    # the packet is one wire transfer: glue the header onto the first servo's part
    first_id, first = out[0]
    out[0] = (first_id, head + first)
    if missing:
        bus.note("fast read: a listed servo is missing, the reply is short")
    return out
