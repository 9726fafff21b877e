"""Dynamixel Protocol 2.0 framing, device side: CRC-16, byte stuffing, decode/encode.

Framing does no I/O (pymodbus style): `decode(buf)` looks at the front of a receive buffer and
returns `(consumed, item)`; `consumed == 0` means "need more bytes". `item` is a `Frame` (a whole
instruction packet, CRC checked, stuffing removed), a `Garbage` (bytes to skip up to the next
possible header) or None. The parser never raises on input bytes and always makes progress on
garbage, so a corrupted stream resynchronises on the next header.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
STUFF_FROM = b"\xff\xff\xfd"
STUFF_TO = b"\xff\xff\xfd\xfd"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
STATUS = 0x55
MAX_PACKET = 1024          # longest LEN the device buffers (the SDK's TX/RX limit)

# instructions
PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
SYNC_READ = 0x82
SYNC_WRITE = 0x83
FAST_SYNC_READ = 0x8A
BULK_READ = 0x92
BULK_WRITE = 0x93
FAST_BULK_READ = 0x9A

# error numbers (status packet error byte, bits 0-6) and the alert bit
ERR_RESULT_FAIL = 0x01
ERR_INSTRUCTION = 0x02
ERR_CRC = 0x03
ERR_DATA_RANGE = 0x04
ERR_DATA_LENGTH = 0x05
ERR_DATA_LIMIT = 0x06
ERR_ACCESS = 0x07
ALERT = 0x80


def _make_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC_TABLE = _make_table()


def _make_pair_table(t: tuple[int, ...]) -> list[int]:
    """CRC after two bytes at once: P[crc ^ big-endian word] (halves the Python-level loop)."""
    pair = [0] * 65536
    for x in range(256):
        tx = t[x]
        hi = (tx & 0xFF) << 8
        base = x << 8
        th = tx >> 8
        for y in range(256):
            pair[base | y] = hi ^ t[y ^ th]
    return pair


PAIR_TABLE = _make_pair_table(CRC_TABLE)
_WORDS = {n: struct.Struct(f">{n}H") for n in range(1, 600)}


def crc16(data: bytes | bytearray | memoryview, crc: int = 0, start: int = 0, end: int | None = None) -> int:
    """CRC-16 of Protocol 2.0 (poly 0x8005, init 0, not reflected) over data[start:end];
    crc16(b"123456789") == 0xFEE8."""
    if end is None:
        end = len(data)
    n = end - start
    half = n >> 1
    if half:
        st = _WORDS.get(half) or struct.Struct(f">{half}H")
        p = PAIR_TABLE
        for w in st.unpack_from(data, start):
            crc = p[crc ^ w]
    if n & 1:
        crc = ((crc << 8) & 0xFF00) ^ CRC_TABLE[(crc >> 8) ^ data[end - 1]]
    return crc


def crc16_bytewise(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """Reference byte-at-a-time CRC-16 (tests check the fast one against it)."""
    t = CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFF00) ^ t[(crc >> 8) ^ b]
    return crc


def stuff(body: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD in the instruction/params region."""
    return body.replace(STUFF_FROM, STUFF_TO) if STUFF_FROM in body else body


def unstuff(body: bytes) -> bytes:
    return body.replace(STUFF_TO, STUFF_FROM) if STUFF_TO in body else body


@dataclass(slots=True)
class Frame:
    """An instruction packet as a device sees it."""

    id: int
    instruction: int
    params: bytes
    crc_ok: bool = True
    raw_len: int = 0


@dataclass(slots=True)
class Garbage:
    """Bytes that are not (the start of) a packet."""

    data: bytes


def _frame_at(buf: bytes, i: int) -> tuple[int, Frame | None]:
    """Try a packet whose header starts at buf[i]. (total_len, frame) or (0, None) if incomplete,
    (-1, None) if the header cannot start a packet."""
    n = len(buf) - i
    if n < 7:
        return 0, None
    length = buf[i + 5] | (buf[i + 6] << 8)
    if length < 3 or length > MAX_PACKET:
        return -1, None
    total = 7 + length
    if n < total:
        return 0, None
    crc_rx = buf[i + total - 2] | (buf[i + total - 1] << 8)
    ok = crc16(buf, 0, i, i + total - 2) == crc_rx
    body = buf[i + 8:i + total - 2]
    if STUFF_TO in body:
        body = body.replace(STUFF_TO, STUFF_FROM)
    return total, Frame(buf[i + 4], buf[i + 7], body, ok, total)


def decode(buf: bytes) -> tuple[int, Frame | Garbage | None]:
    """Decode the front of `buf`: (bytes consumed, what was found); (0, None) = need more."""
    if not buf:
        return 0, None
    start = buf.find(HEADER)
    if start < 0:
        # keep a possible partial header at the end
        keep = 0
        for k in (3, 2, 1):
            if buf.endswith(HEADER[:k]):
                keep = k
                break
        cut = len(buf) - keep
        return (cut, Garbage(bytes(buf[:cut]))) if cut > 0 else (0, None)
    if start > 0:
        return start, Garbage(bytes(buf[:start]))
    total, frame = _frame_at(buf, 0)
    if total < 0:
        return 1, Garbage(bytes(buf[:1]))
    if total > 0 and frame is not None and frame.crc_ok:
        return total, frame                     # the common case
    nxt = buf.find(HEADER, 4)
    if total == 0:
        # incomplete: if a complete good packet starts later, this header was a truncated packet
        if nxt > 0:
            t2, f2 = _frame_at(buf, nxt)
            if t2 > 0 and f2 is not None and f2.crc_ok:
                return nxt, Garbage(bytes(buf[:nxt]))
        return 0, None
    assert frame is not None
    if not frame.crc_ok and 0 < nxt < total:
        # a truncated packet swallowed the start of the next one: resync there
        return nxt, Garbage(bytes(buf[:nxt]))
    return total, frame


def encode_instruction(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A client-side instruction packet (used by tests and the benchmark responder)."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes([dxl_id, length & 0xFF, length >> 8])
    pkt = head + body
    crc = crc16(pkt)
    return pkt + bytes([crc & 0xFF, crc >> 8])


def encode_status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet: INST 0x55, error byte, params; stuffed; CRC."""
    body = b"\x55" + bytes((error,)) + params
    if STUFF_FROM in body:
        body = body.replace(STUFF_FROM, STUFF_TO)
    length = len(body) + 2
    pkt = b"\xff\xff\xfd\x00" + bytes((dxl_id, length & 0xFF, length >> 8)) + body
    crc = crc16(pkt)
    return pkt + bytes((crc & 0xFF, crc >> 8))


def decode_status(pkt: bytes) -> tuple[int, int, bytes]:
    """(id, error, params) of one whole status packet; ValueError if it is not one (tests)."""
    if len(pkt) < 11 or not pkt.startswith(HEADER):
        raise ValueError("not a status packet")
    length = pkt[5] | (pkt[6] << 8)
    if len(pkt) != 7 + length or pkt[7] != STATUS:
        raise ValueError("bad length or instruction")
    if crc16(pkt[:-2]) != (pkt[-2] | (pkt[-1] << 8)):
        raise ValueError("bad CRC")
    body = unstuff(pkt[8:-2])
    return pkt[4], body[0], body[1:]
