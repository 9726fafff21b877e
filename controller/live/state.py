"""``HandState``: one timestamped snapshot of a live hand, and its JSON form for the network."""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class HandState:
    """What the hand was doing at one feedback read.

    ``t`` is loop time (s, motion time of the read's tick; the same clock as ``t`` of a ``--record``
    CSV); ``joints`` the joint angles estimated from the present positions (deg, by channel);
    ``commanded`` the posture the live commands ask for after the constraints (deg); ``goals`` and
    ``present`` ticks per servo id; ``load`` (signed fraction of rated torque) and ``temperature_c``
    per servo id (None: not reported); ``fault`` None or the reason the hand stopped. ``seq`` is the
    sequence number of the last command applied and ``cmd_t`` the loop time it took effect; ``phase``
    is running, stopping or stopped; ``missed`` the loop's missed deadlines so far. ``extra`` carries
    what a server adds (counters, refusals). ``received`` is when a remote client received the state
    (``time.monotonic()``; None for a local hand's), and ``age_s`` how long ago that is."""

    t: float
    joints: Mapping[str, float]
    commanded: Mapping[str, float]
    goals: Mapping[int, int]
    present: Mapping[int, int]
    load: Mapping[int, float | None]
    temperature_c: Mapping[int, float | None]
    fault: str | None = None
    fault_servo: int | None = None
    seq: int = 0
    cmd_t: float | None = None
    phase: str = "running"
    missed: int = 0                  # the loop's missed deadlines so far (late ticks and skipped slots)
    extra: Mapping[str, Any] = field(default_factory=dict)
    received: float | None = field(default=None, compare=False)

    @property
    def age_s(self) -> float | None:
        """Seconds since a remote client received this state (None: a local hand's state)."""
        return None if self.received is None else time.monotonic() - self.received

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (servo ids become string keys, as JSON objects need)."""
        return {
            "t": self.t, "joints": dict(self.joints), "commanded": dict(self.commanded),
            "goals": {str(k): v for k, v in self.goals.items()},
            "present": {str(k): v for k, v in self.present.items()},
            "load": {str(k): v for k, v in self.load.items()},
            "temperature_c": {str(k): v for k, v in self.temperature_c.items()},
            "fault": self.fault, "fault_servo": self.fault_servo, "seq": self.seq, "cmd_t": self.cmd_t,
            "phase": self.phase, "missed": self.missed, **({"extra": dict(self.extra)} if self.extra else {}),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any], received: float | None = None) -> HandState:
        """The inverse of ``to_json`` (``received``: when it came, for ``age_s``)."""
        def ids(key: str) -> dict[int, Any]:
            return {int(k): v for k, v in data.get(key, {}).items()}

        return cls(t=float(data["t"]), joints=dict(data.get("joints", {})),
                   commanded=dict(data.get("commanded", {})),
                   goals=ids("goals"), present=ids("present"), load=ids("load"), temperature_c=ids("temperature_c"),
                   fault=data.get("fault"), fault_servo=data.get("fault_servo"), seq=int(data.get("seq", 0)),
                   cmd_t=data.get("cmd_t"), phase=str(data.get("phase", "running")),
                   missed=int(data.get("missed", 0)), extra=dict(data.get("extra", {})), received=received)
