"""The network form of live commands (``handctl serve``): key expressions and message parsing.

Pure functions, no Zenoh: a payload (bytes) becomes a checked ``PoseCommand`` or ``PlayCommand``,
or raises ``Rejected`` with the kind of problem (``Malformed``), so the server can count each kind
and say it once. A payload is measured before it is parsed: an oversized one costs no parsing.

Keys, for a hand served as NAME: ``handctl/NAME/cmd/pose``, ``handctl/NAME/cmd/play``,
``handctl/NAME/state`` (published), ``handctl/NAME/info`` (a queryable).

Every command carries its client's ``token``, a random secret only that client knows: it is what
makes a client the hand's writer and lets it release the hand. The server keeps its digest and
shows peers only ``client_id(token)``, a fingerprint from which the token cannot be learned, and
the client's ``client`` label (any name, not an identity).
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

from controller.live import checks

MAX_PAYLOAD = 64 * 1024       # bytes: a pose of every channel is ~1 KB; anything this big is not a command
NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
POSE_KEYS = frozenset({"joints", "u", "t", "seq", "client", "token", "duration", "release"})
PLAY_KEYS = frozenset({"gesture", "stop", "t", "seq", "client", "token"})
TOKEN_RE = re.compile(r"^[A-Za-z0-9_-]{22,128}$")     # at least 128 bits in URL-safe base64
GESTURE_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}(/[A-Za-z0-9_-]{1,64})?$")    # three, asl/b: never a path


class Malformed(str, Enum):
    """Why a message was dropped without being used (one stderr line per kind, then only counted)."""

    TOO_LARGE = "too_large"
    NOT_JSON = "not_json"
    NOT_OBJECT = "not_object"
    UNKNOWN_FIELD = "unknown_field"
    UNKNOWN_CHANNEL = "unknown_channel"
    BAD_VALUE = "bad_value"           # not a number, NaN, inf, 1e308, out of range
    BAD_GESTURE = "bad_gesture"
    NO_TOKEN = "no_token"             # no client token, or not one (a command must say whose it is)


class Rejected(ValueError):
    """A message that is dropped: ``kind`` and what was wrong."""

    def __init__(self, kind: Malformed, detail: str) -> None:
        super().__init__(f"{kind.value}: {detail}")
        self.kind = kind
        self.detail = detail


@dataclass(frozen=True)
class Keys:
    """The key expressions of one served hand."""

    name: str

    @property
    def pose(self) -> str:
        return f"handctl/{self.name}/cmd/pose"

    @property
    def play(self) -> str:
        return f"handctl/{self.name}/cmd/play"

    @property
    def state(self) -> str:
        return f"handctl/{self.name}/state"

    @property
    def info(self) -> str:
        return f"handctl/{self.name}/info"


def check_name(name: str) -> str:
    """A hand's name is one key-expression chunk: letters, digits, ``_`` and ``-``."""
    if not NAME_RE.match(name):
        raise ValueError(f"hand name {name!r} must be 1..64 letters, digits, '_' or '-' (it becomes a key "
                         f"expression chunk: handctl/NAME/...)")
    return name


def token_digest(token: str) -> bytes:
    """What the server keeps of a client's token (and compares, in constant time)."""
    return hashlib.sha256(b"handctl-token\0" + token.encode()).digest()


def client_id(token: str) -> str:
    """The public fingerprint of a client's token: shown to every peer, useless for claiming the hand."""
    return hashlib.sha256(b"handctl-client-id\0" + token.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Sender:
    """Who sent a command: its label (any name), its token's digest and public fingerprint."""

    label: str
    digest: bytes
    id: str


@dataclass(frozen=True)
class PoseCommand:
    joints: dict[int, float] | None     # index → deg
    u: dict[int, float] | None          # index → contraction
    t: float | None                     # sender's time (s since the epoch)
    seq: int | None
    sender: Sender
    duration: float | None = None
    release: bool = False

    @property
    def client(self) -> str:
        return self.sender.label


@dataclass(frozen=True)
class PlayCommand:
    gesture: str | None
    stop: bool
    t: float | None
    seq: int | None
    sender: Sender

    @property
    def client(self) -> str:
        return self.sender.label


def _load(payload: bytes | bytearray | memoryview, size: int | None = None) -> dict[str, Any]:
    n = len(payload) if size is None else size
    if n > MAX_PAYLOAD:
        raise Rejected(Malformed.TOO_LARGE, f"{n} bytes (at most {MAX_PAYLOAD})")
    try:
        data = json.loads(bytes(payload), parse_constant=_no_constant)
    except _NonFinite as err:
        raise Rejected(Malformed.BAD_VALUE, str(err)) from None
    except (ValueError, UnicodeDecodeError, RecursionError) as err:
        raise Rejected(Malformed.NOT_JSON, str(err)[:120]) from None
    if not isinstance(data, dict):
        raise Rejected(Malformed.NOT_OBJECT, f"expected a JSON object, got {type(data).__name__}")
    return data


class _NonFinite(Exception):
    """NaN, Infinity or -Infinity in a payload (Python's json would read them as numbers)."""


def _no_constant(name: str) -> float:
    raise _NonFinite(f"{name} is not a finite number")


def _common(data: dict[str, Any], allowed: frozenset[str]) -> tuple[float | None, int | None]:
    unknown = sorted(k for k in data if k not in allowed)
    if unknown:
        raise Rejected(Malformed.UNKNOWN_FIELD, f"unknown field {unknown[0]!r}; expected {', '.join(sorted(allowed))}")
    t = data.get("t")
    if t is not None:
        try:
            t = checks.number("t", t, "the sender's time in seconds since the epoch")
        except ValueError as err:
            raise Rejected(Malformed.BAD_VALUE, str(err)) from None
    seq = data.get("seq")
    if seq is not None and (isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq < 2**63):
        raise Rejected(Malformed.BAD_VALUE, f"seq: {seq!r} is not a count (expected an integer >= 0)")
    return t, seq


def _sender(data: dict[str, Any]) -> Sender:
    """Whose command it is (checked last: a message wrong in its content is counted as that)."""
    client = data.get("client", "anonymous")
    if not isinstance(client, str) or not 0 < len(client) <= 128:
        raise Rejected(Malformed.BAD_VALUE, "client: expected a name of 1..128 characters")
    token = data.get("token")
    if not isinstance(token, str) or not TOKEN_RE.match(token):
        raise Rejected(Malformed.NO_TOKEN, 'expected "token": the client\'s secret (22..128 letters, digits, '
                                           '"_" or "-"; Hand.connect makes one)')
    return _sender_of(client, token)


@functools.lru_cache(maxsize=256)
def _sender_of(client: str, token: str) -> Sender:
    """A stream of commands from one client hashes its token once, not per message."""
    return Sender(client, token_digest(token), client_id(token))


def parse_pose(payload: bytes | bytearray | memoryview, channels: Sequence[str], size: int | None = None
               ) -> PoseCommand:
    """``{"joints": {ch: deg}}`` or ``{"u": {ch: u}}`` with optional ``t``, ``seq``, ``client``,
    ``duration``, and the client's ``token``; or ``{"release": true, "token": ...}`` (the writer lets go)."""
    data = _load(payload, size)
    t, seq = _common(data, POSE_KEYS)
    if data.get("release") is True and "joints" not in data and "u" not in data:
        return PoseCommand(None, None, t, seq, _sender(data), release=True)
    if ("joints" in data) == ("u" in data):
        raise Rejected(Malformed.BAD_VALUE, 'a pose command has either "joints" or "u"')
    try:
        joints = checks.joint_command(data["joints"], channels, "joints") if "joints" in data else None
        u = checks.u_command(data["u"], channels, "u") if "u" in data else None
        duration = checks.duration(data.get("duration"))
    except ValueError as err:
        kind = Malformed.UNKNOWN_CHANNEL if str(err).startswith("unknown channel") else Malformed.BAD_VALUE
        raise Rejected(kind, str(err)) from None
    return PoseCommand(joints, u, t, seq, _sender(data), duration)


def parse_play(payload: bytes | bytearray | memoryview, size: int | None = None) -> PlayCommand:
    """``{"gesture": "three"}`` (a library name: ``three``, ``asl/b``; never a path) or ``{"stop": true}``."""
    data = _load(payload, size)
    t, seq = _common(data, PLAY_KEYS)
    if data.get("stop") is True and "gesture" not in data:
        return PlayCommand(None, True, t, seq, _sender(data))
    gesture = data.get("gesture")
    if not isinstance(gesture, str) or not GESTURE_RE.match(gesture):
        raise Rejected(Malformed.BAD_GESTURE, 'expected {"gesture": NAME} (a library name such as three or '
                                              'asl/b, not a path) or {"stop": true}')
    return PlayCommand(gesture, False, t, seq, _sender(data))


def encode(data: dict[str, Any]) -> bytes:
    """JSON without NaN (a None stands for a missing number)."""
    return json.dumps(data, allow_nan=False, separators=(",", ":"), default=_plain).encode()


def _plain(value: object) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    raise TypeError(f"{type(value).__name__} is not JSON")
