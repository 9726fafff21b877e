"""Faults on demand: `--faults SPEC` and `Emulator.inject(SPEC)`.

SPEC is `kind:key=value,key=value;kind:...`. Every fault is deterministic for a given `--seed`
(each fault draws from its own random stream seeded by the seed, its position and its text).

Reply faults act on status packets; they take `id` (one id, `3|5|7`, or a range `1-4`; default all
servos), `rate` (probability per reply, default 1), a time window `at` (s from start, default 0) and
`for` (s, default forever), `count` (at most this many times) and `every` (only every N-th reply):
  drop       the reply is not sent                      drop:id=3,rate=0.2
  crc        the reply's CRC/checksum is wrong          crc:id=2,count=1
  truncate   the reply loses its last `bytes` (default half of it)   truncate:id=4,bytes=3
  garbage    `bytes` random bytes (default 8) go on the line before the reply   garbage:rate=0.1
  late       the reply leaves `ms` late (default 50)    late:id=1,ms=40
Servo faults:
  vanish     the servo is off the bus (no replies, ignores writes) during at..at+for   vanish:id=5,at=1.0,for=0.5
  stuck      the shaft does not move                     stuck:id=3,at=2
  power-cycle  the servos lose power at `at` for `for` s (default: only the boot): torque off, RAM
             to defaults, the turn count lost (Present Position back within one turn)   power-cycle:at=2
Hand faults (need --hand):
  spasm      joint stiffness × gain between from..to degrees   spasm:joint=index.pip,from=40,to=70,gain=20
  snap       the servo's tendon snaps at `at`: load falls to zero, the joint goes limp   snap:id=6,at=1.5
             (or snap:channel=index.dip)
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from firmware_sim import ids
from firmware_sim.yamlfile import SimConfigError

REPLY_KINDS = ("drop", "crc", "truncate", "garbage", "late")
SERVO_KINDS = ("vanish", "stuck", "power-cycle")
HAND_KINDS = ("spasm", "snap")
KINDS = REPLY_KINDS + SERVO_KINDS + HAND_KINDS

_KEYS = {
    "drop": {"id", "rate", "at", "for", "count", "every"},
    "crc": {"id", "rate", "at", "for", "count", "every"},
    "truncate": {"id", "rate", "at", "for", "count", "every", "bytes"},
    "garbage": {"id", "rate", "at", "for", "count", "every", "bytes"},
    "late": {"id", "rate", "at", "for", "count", "every", "ms"},
    "vanish": {"id", "at", "for"},
    "stuck": {"id", "at", "for"},
    "power-cycle": {"id", "at", "for"},
    "spasm": {"joint", "from", "to", "gain", "at", "for"},
    "snap": {"id", "channel", "at"},
}
_REQUIRED = {"vanish": {"id"}, "stuck": {"id"}, "spasm": {"joint", "from", "to"}, "power-cycle": {"at"}}


def _bad(msg: str) -> SimConfigError:
    return SimConfigError(f"--faults: {msg}")


def parse_ids(text: str, what: str = "id") -> frozenset[int]:
    """`3`, `3|5|7`, `1-4`, `1-4|9` → ids (any protocol's range: the bus checks its own)."""
    try:
        return frozenset(ids.parse_ids(text, None, f"{what}=", separators="|,", example="3, 3|5 or 1-4"))
    except SimConfigError as err:
        raise _bad(str(err)) from None


@dataclass
class Fault:
    kind: str
    text: str
    ids: frozenset[int] | None = None
    rate: float = 1.0
    at: float = 0.0
    duration: float = math.inf
    count: int | None = None
    every: int | None = None
    nbytes: int | None = None
    ms: float = 50.0
    joint: str | None = None
    channel: str | None = None
    lo_deg: float = 0.0
    hi_deg: float = 0.0
    gain: float = 20.0
    rng: random.Random = field(default_factory=random.Random)
    seen: int = 0
    fired: int = 0

    def active(self, t: float) -> bool:
        return self.at <= t < self.at + self.duration

    def applies(self, servo_id: int) -> bool:
        return self.ids is None or servo_id in self.ids

    def fire(self, servo_id: int, t: float) -> bool:
        """Whether this reply fault hits this reply (consumes randomness deterministically)."""
        if not self.applies(servo_id) or not self.active(t):
            return False
        self.seen += 1
        if self.count is not None and self.fired >= self.count:
            return False
        if self.every is not None and self.seen % self.every:
            return False
        if self.rate < 1.0 and self.rng.random() >= self.rate:
            return False
        self.fired += 1
        return True


def _number(kind: str, key: str, value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise _bad(f"{kind}: {key}={value!r} is not a number") from None
    if not math.isfinite(x):
        raise _bad(f"{kind}: {key}={value!r} must be finite")
    return x


def parse_fault(text: str, seed: int, index: int) -> Fault:
    """One `kind:key=value,...` of a --faults SPEC (the `index`-th), its random stream seeded by
    the seed, its position and its text."""
    text = text.strip()
    kind, sep, rest = text.partition(":")
    kind = kind.strip()
    if kind not in KINDS:
        raise _bad(f"unknown fault {kind!r} in {text!r}, expected one of {', '.join(KINDS)}")
    params = _fault_params(kind, rest if sep else "")
    missing = _REQUIRED.get(kind, set()) - set(params)
    if kind == "snap" and not ({"id", "channel"} & set(params)):
        missing = {"id or channel"}
    if missing:
        raise _bad(f"{kind}: missing {', '.join(sorted(missing))} in {text!r}")
    f = Fault(kind=kind, text=text, rng=random.Random(f"{seed}:{index}:{text}"))
    if kind == "power-cycle":
        f.duration = 0.0                 # off only for the boot, unless `for` says longer
    _set_window(f, params)
    _set_counts(f, params)
    _set_hand(f, params)
    return f


def _fault_params(kind: str, rest: str) -> dict[str, str]:
    """`key=value,...` -> {key: value}, each key one the kind takes, none twice."""
    params: dict[str, str] = {}
    if not rest.strip():
        return params
    for item in rest.split(","):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key or not value.strip():
            raise _bad(f"{kind}: {item!r} is not key=value")
        if key not in _KEYS[kind]:
            raise _bad(f"{kind}: unknown key {key!r}, expected {', '.join(sorted(_KEYS[kind]))}")
        if key in params:
            raise _bad(f"{kind}: {key} given twice")
        params[key] = value.strip()
    return params


def _set_window(f: Fault, params: dict[str, str]) -> None:
    """Which servos, how often and when: `id`, `rate`, `at`, `for`."""
    kind = f.kind
    if "id" in params:
        f.ids = parse_ids(params["id"])
    if "rate" in params:
        f.rate = _number(kind, "rate", params["rate"])
        if not 0.0 <= f.rate <= 1.0:
            raise _bad(f"{kind}: rate={params['rate']} must be within 0..1")
    if "at" in params:
        f.at = _number(kind, "at", params["at"])
        if f.at < 0:
            raise _bad(f"{kind}: at={params['at']} must be >= 0 s")
    if "for" in params:
        f.duration = _number(kind, "for", params["for"])
        if f.duration <= 0:
            raise _bad(f"{kind}: for={params['for']} must be > 0 s")


def _set_counts(f: Fault, params: dict[str, str]) -> None:
    """A reply fault's whole-number keys (`count`, `every`, `bytes`) and its delay `ms`."""
    kind = f.kind
    for key in ("count", "every", "bytes"):
        if key in params:
            x = _number(kind, key, params[key])
            if x != int(x) or x < (0 if key == "count" else 1):
                raise _bad(f"{kind}: {key}={params[key]} must be a whole number >= {0 if key == 'count' else 1}")
            setattr(f, {"count": "count", "every": "every", "bytes": "nbytes"}[key], int(x))
    if "ms" in params:
        f.ms = _number(kind, "ms", params["ms"])
        if f.ms < 0:
            raise _bad(f"{kind}: ms={params['ms']} must be >= 0")


def _set_hand(f: Fault, params: dict[str, str]) -> None:
    """A hand fault's target: a spasm's joint, range and gain; a snap's channel."""
    if f.kind == "spasm":
        f.joint = params["joint"]
        f.lo_deg = _number(f.kind, "from", params["from"])
        f.hi_deg = _number(f.kind, "to", params["to"])
        if f.hi_deg <= f.lo_deg:
            raise _bad(f"spasm: to={params['to']} must be above from={params['from']}")
        if "gain" in params:
            f.gain = _number(f.kind, "gain", params["gain"])
            if f.gain < 1:
                raise _bad(f"spasm: gain={params['gain']} must be >= 1 (stiffness multiplier)")
    if f.kind == "snap":
        f.channel = params.get("channel")


class FaultSet:
    """The active faults of one emulator run."""

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self.faults: list[Fault] = []
        self._added = 0
        self.version = 0          # bumps on every change (the hand re-solves)

    def add(self, spec: str | None) -> list[Fault]:
        if not spec or not spec.strip():
            return []
        new = []
        for i, part in enumerate(p for p in spec.split(";") if p.strip()):
            new.append(parse_fault(part, self.seed, self._added + i))
        self._added += len(new)
        self.faults.extend(new)
        self.version += 1
        return new

    def clear(self) -> None:
        self.faults.clear()
        self.version += 1

    def _servo_fault(self, kind: str, servo_id: int, t: float) -> bool:
        return any(f.kind == kind and f.applies(servo_id) and f.active(t) for f in self.faults)

    def vanished(self, servo_id: int, t: float) -> bool:
        return bool(self.faults) and self._servo_fault("vanish", servo_id, t)

    def stuck(self, servo_id: int, t: float) -> bool:
        return bool(self.faults) and self._servo_fault("stuck", servo_id, t)

    def power_cycles(self, t: float) -> list[Fault]:
        """Power cycles due by ``t`` that have not happened yet (each happens once)."""
        due = [f for f in self.faults if f.kind == "power-cycle" and not f.fired and t >= f.at]
        for f in due:
            f.fired = 1
        return due

    def spasms(self, t: float) -> list[Fault]:
        return [f for f in self.faults if f.kind == "spasm" and f.active(t)]

    def snaps(self, t: float) -> list[Fault]:
        return [f for f in self.faults if f.kind == "snap" and t >= f.at]

    @property
    def has_reply_faults(self) -> bool:
        return any(f.kind in REPLY_KINDS for f in self.faults)

    def on_reply(self, servo_id: int, data: bytes, t: float) -> tuple[bytes | None, float, bytes]:
        """Apply reply faults: (data or None if dropped, extra delay s, garbage to send before)."""
        delay = 0.0
        prefix = b""
        out: bytes | None = data
        for f in self.faults:
            kind = f.kind
            if kind not in REPLY_KINDS or not f.fire(servo_id, t):
                continue
            if kind == "drop":
                out = None
            elif out is None:
                continue
            elif kind == "crc":
                out = out[:-1] + bytes(((out[-1] ^ 0x5A) or 0x01,))
            elif kind == "truncate":
                cut = f.nbytes if f.nbytes is not None else max(1, len(out) // 2)
                out = out[:max(0, len(out) - cut)]
            elif kind == "garbage":
                n = f.nbytes if f.nbytes is not None else 8
                prefix += bytes(f.rng.randrange(256) for _ in range(n))
            elif kind == "late":
                delay += f.ms / 1000.0
        return out, delay, prefix
