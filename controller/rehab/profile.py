"""Patient profiles (``profiles/*.yaml``): what this patient's hand may do, apart from any script.

```yaml
patient: post-surgery            # an identifier (keep personal data out of the file)
description: Flexor tendon repair, week 6 ...
notes: |
  free text for the therapist
rom:                             # allowed ROM per joint in degrees; never exceeded, whatever a script asks
  "*": [0, 60]
  "*.pip": [0, 70]
max_speed: 10 deg/s              # or a selector map {"*": 10, "*.dip": 6}
load_reversal:                   # reverse-on-load (anti-spasm), as CPM devices do
  threshold: 30%                 # of the servo's rated torque; every servo ...
  servos: {5: 25%, index.dip: 20%}   # ... or per servo id / per joint (the servo driving that channel)
  hold: 2 s                      # hold in extension after a reversal
  reduce_to: 80%                 # resume the rep at this fraction of the ROM reached at the reversal
  stop_after: 3                  # stop the session after this many reversals in a row
```
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from controller.errors import UserError
from controller.formats import yamlio
from controller.formats.fields import Fields, Key
from controller.formats.safe_read import read_bytes
from controller.formats.yamlio import load_file
from controller.rehab.romspec import RomSpec, SpeedSpec, read_max_speed, read_rom
from controller.rehab.script import MAX_FILE_BYTES
from controller.rehab.selectors import read_joint_map
from controller.rehab.units import parse_fraction, read_duration, read_fraction

DEFAULT_REVERSAL_HOLD_S = 2.0
DEFAULT_REDUCE_TO = 0.8
DEFAULT_STOP_AFTER = 3


@dataclass(frozen=True)
class Threshold:
    """A load threshold (fraction of rated torque) and where it was written."""

    value: float
    line: int | None
    key: str


@dataclass
class ReversalPolicy:
    """Reverse-on-load settings. ``None`` thresholds mean: no reversal for that servo."""

    default: Threshold | None = None
    by_servo: dict[int, Threshold] = field(default_factory=dict)
    by_channel: dict[str, Threshold] = field(default_factory=dict)
    hold_s: float = DEFAULT_REVERSAL_HOLD_S
    reduce_to: float = DEFAULT_REDUCE_TO
    stop_after: int = DEFAULT_STOP_AFTER

    def threshold_for(self, servo_id: int, channel: str | None) -> float | None:
        """The threshold of one servo: its id, else the channel it drives, else the default."""
        if servo_id in self.by_servo:
            return self.by_servo[servo_id].value
        if channel is not None and channel in self.by_channel:
            return self.by_channel[channel].value
        return self.default.value if self.default is not None else None


@dataclass
class Profile:
    name: str
    source: str
    sha256: str
    description: str
    notes: str
    rom: RomSpec
    max_speed: SpeedSpec
    reversal: ReversalPolicy


def file_sha256(path: str | Path) -> str:
    """The sha256 of a (regular, bounded) input file."""
    return hashlib.sha256(read_bytes(path, yamlio.MAX_FILE_BYTES)).hexdigest()


def _load_fraction(fields: Fields, key: Key) -> float:
    raw = fields.raw(key)
    value = parse_fraction(raw)
    if value is None or not 0.0 < value <= 1.0:
        raise fields.error(f"load threshold {key} must be a fraction of rated torque in (0, 1] "
                           f"(0.3 or \"30%\"); got {raw!r}", key)
    return value


def _read_reversal(fields: Fields) -> ReversalPolicy:
    fields.reject_unknown({"threshold", "servos", "hold", "reduce_to", "stop_after"})
    policy = ReversalPolicy()
    if fields.has("threshold"):
        policy.default = Threshold(_load_fraction(fields, "threshold"), fields.line("threshold"), "threshold")
    if fields.has("servos"):
        servos = fields.mapping("servos", what="load_reversal.servos")
        ids = tuple(k for k in servos.data if isinstance(k, int) and not isinstance(k, bool))
        for key in ids:
            if not 0 <= key <= 252:
                raise servos.error(f"servo id must be 0..252, got {key}", key)
            policy.by_servo[key] = Threshold(_load_fraction(servos, key), servos.line(key), str(key))
        for channel, entry in read_joint_map(servos, _load_fraction, skip=ids).items():
            policy.by_channel[channel] = Threshold(entry.value, entry.line, entry.key)
    policy.hold_s = read_duration(fields, "hold", DEFAULT_REVERSAL_HOLD_S, hi=59.0)
    policy.reduce_to = read_fraction(fields, "reduce_to", DEFAULT_REDUCE_TO, lo=0.0, hi=1.0, lo_open=True)
    policy.stop_after = fields.integer("stop_after", DEFAULT_STOP_AFTER, lo=1, hi=100)
    return policy


def parse_profile(data: object, source: str, sha256: str = "") -> Profile:
    top = Fields(data, source, "patient profile")
    top.reject_unknown({"patient", "description", "notes", "rom", "max_speed", "load_reversal"})
    name = top.string("patient")
    if not name.strip():
        raise top.error("patient must name the profile (an identifier, not personal data)", "patient")
    rom = read_rom(top.mapping("rom", what="rom (allowed ROM per joint)")) if top.has("rom") else RomSpec()
    reversal = _read_reversal(top.mapping("load_reversal")) if top.has("load_reversal") else ReversalPolicy()
    return Profile(
        name=name,
        source=source,
        sha256=sha256,
        description=top.string("description", ""),
        notes=top.string("notes", ""),
        rom=rom,
        max_speed=read_max_speed(top, "max_speed"),
        reversal=reversal,
    )


def load_profile(path: str | Path) -> Profile:
    """Load and validate a profile file; UserError (FILE:LINE) on bad input."""
    name = str(path)
    data = load_file(name, MAX_FILE_BYTES)
    if data is None:   # nothing but blanks and comments
        raise UserError("empty patient profile: expected a top-level 'patient:' key, with rom: and max_speed: "
                        "(docs/rehab.md)", name)
    if not isinstance(data, dict) or "patient" not in data:
        line = getattr(data, "line", None)
        raise UserError("not a patient profile: expected a top-level 'patient:' key", name, line)
    return parse_profile(data, name, file_sha256(name))
