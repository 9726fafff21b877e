"""Effective limits = hand ∩ profile ∩ script: the ROM box and max speed each joint may use.

Every bound remembers where it came from (the hand config, the profile, the script or a block), so
a message can say *who* limited a joint: "profile post-surgery allows 70°". A profile's ROM is never
exceeded: when the hand's coupling constraints and the profile disagree, the profile wins (the box is
applied last, see ``Limiter``).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from controller.errors import UserError
from controller.names import CHANNELS
from controller.rehab.poses import Posture
from controller.rehab.profile import Profile
from controller.rehab.romspec import Bound, RomSpec, SpeedSpec

if TYPE_CHECKING:
    from controller.model.hand import HandModel

ConstraintFn = Callable[[list[float]], tuple[list[float], tuple[str, ...]]]


@dataclass(frozen=True)
class Origin:
    """Who set a bound: kind is "hand" | "profile" | "script" | "block"."""

    kind: str
    label: str                # e.g. "profile post-surgery", "the hand (configs/hand.yaml)"
    source: str
    line: int | None

    def says(self) -> str:
        return self.label


@dataclass(frozen=True)
class HandView:
    """What the rehab trainer needs from a hand: static ranges, speeds, constraints, servo channels."""

    source: str
    lo_deg: tuple[float, ...]
    hi_deg: tuple[float, ...]
    max_speed_dps: tuple[float, ...]
    constrain: ConstraintFn | None           # the hand's constraints (tick path); None: static box only
    servo_channels: dict[int, str]           # servo id -> the channel its tendon drives
    safety_load: dict[int, float] | None = None   # the hand's own load back-off threshold per servo id

    @classmethod
    def of(cls, hand: HandModel) -> HandView:
        """Adapt a hand model; a hand whose channels are not the default hand's 15 is refused in one
        line (sessions are written for those joints)."""
        channels = hand.channels
        if channels != CHANNELS:
            from controller.errors import UserError

            raise UserError(f"rehab sessions run on hands with the default hand's 15 channels "
                            f"({CHANNELS[0]} .. {CHANNELS[-1]}); {hand.name} has "
                            f"{len(channels)} ({', '.join(channels[:3])}, ...)", hand.source)
        config = hand.config
        servos = {s.id: s.channel for s in config.servos} if config.has_servos else {}
        cons = hand.constraints
        safety_load = {sid: config.safety.threshold_of(sid) for sid in servos} if servos else None
        return cls(
            source=str(hand.source or "hand"),
            lo_deg=tuple(float(v) for v in hand.theta_min_deg),
            hi_deg=tuple(float(v) for v in hand.theta_max_deg),
            max_speed_dps=tuple(float(v) for v in hand.max_speed_dps),
            constrain=cons.apply_tick,
            servo_channels=servos,
            safety_load=safety_load,
        )


@dataclass(frozen=True)
class EffectiveLimits:
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    max_speed_dps: tuple[float, ...]
    lo_from: tuple[Origin, ...]
    hi_from: tuple[Origin, ...]
    speed_from: tuple[Origin, ...]

    def clamp(self, theta: Sequence[float]) -> list[float]:
        lo, hi = self.lo, self.hi
        return [lo[i] if v < lo[i] else hi[i] if v > hi[i] else float(v) for i, v in enumerate(theta)]

    def contains(self, theta: Sequence[float], tol: float = 1e-9) -> bool:
        return all(self.lo[i] - tol <= v <= self.hi[i] + tol for i, v in enumerate(theta))


# When two sources give the same bound, the message names the first of these (the most meaningful one).
_PRIORITY = {"profile": 0, "block": 1, "script": 2, "hand": 3}
_BLAME = {"block": 0, "script": 1, "profile": 2, "hand": 3}


def _tightest(candidates: list[tuple[float, Origin]], pick_max: bool) -> tuple[float, Origin]:
    def key(c: tuple[float, Origin]) -> tuple[float, int]:
        return (-c[0] if pick_max else c[0], _PRIORITY[c[1].kind])

    return sorted(candidates, key=key)[0]


def _rom_layer(spec: RomSpec, kind: str, label: str) -> tuple[dict[str, tuple[float, Origin]], dict[str, tuple[float, Origin]]]:
    def conv(bounds: dict[str, Bound]) -> dict[str, tuple[float, Origin]]:
        return {ch: (b.deg, Origin(kind, label, b.source, b.line)) for ch, b in bounds.items()}

    return conv(spec.lo), conv(spec.hi)


def _speed_layer(spec: SpeedSpec, kind: str, label: str) -> dict[str, tuple[float, Origin]]:
    return {ch: (b.deg, Origin(kind, label, b.source, b.line)) for ch, b in spec.dps.items()}


def intersect(hand: HandView, profile: Profile | None, script_rom: RomSpec | None = None,
              block_rom: RomSpec | None = None, block_name: str = "") -> EffectiveLimits:
    """The effective limits of one block; UserError if some joint is left with no allowed angle."""
    hand_origin = Origin("hand", f"the hand ({hand.source})", hand.source, None)
    layers: list[tuple[dict, dict]] = []
    speeds: list[dict] = []
    if profile is not None:
        layers.append(_rom_layer(profile.rom, "profile", f"profile {profile.name}"))
        speeds.append(_speed_layer(profile.max_speed, "profile", f"profile {profile.name}"))
    if script_rom is not None:
        layers.append(_rom_layer(script_rom, "script", "the script's rom"))
    if block_rom is not None:
        layers.append(_rom_layer(block_rom, "block", f"the rom of block {block_name!r}"))
    lo, hi, lo_from, hi_from, vmax, v_from = [], [], [], [], [], []
    for i, channel in enumerate(CHANNELS):
        lows = [(hand.lo_deg[i], hand_origin)] + [layer[0][channel] for layer in layers if channel in layer[0]]
        highs = [(hand.hi_deg[i], hand_origin)] + [layer[1][channel] for layer in layers if channel in layer[1]]
        low = _tightest(lows, pick_max=True)
        high = _tightest(highs, pick_max=False)
        if low[0] > high[0]:
            lo_o, hi_o = low[1], high[1]
            # Point at the line to change: a script's or block's rom before the profile, the hand last.
            blame = min((lo_o, hi_o), key=lambda o: _BLAME[o.kind])
            raise UserError(
                f"{channel}: {lo_o.says()} requires at least {low[0]:g}° but {hi_o.says()} allows at most "
                f"{high[0]:g}°; no angle satisfies both", blame.source, blame.line)
        v = [(hand.max_speed_dps[i], hand_origin)] + [s[channel] for s in speeds if channel in s]
        fastest = _tightest(v, pick_max=False)
        lo.append(low[0])
        lo_from.append(low[1])
        hi.append(high[0])
        hi_from.append(high[1])
        vmax.append(fastest[0])
        v_from.append(fastest[1])
    return EffectiveLimits(tuple(lo), tuple(hi), tuple(vmax), tuple(lo_from), tuple(hi_from), tuple(v_from))


class Limiter:
    """Turns a requested posture into a safe one: box → hand constraints → box again.

    The second box pass makes the profile's ROM an absolute guarantee even where a coupling table
    would push a joint outside it; the constraints make the posture physically feasible.
    """

    def __init__(self, limits: EffectiveLimits, constrain: ConstraintFn | None) -> None:
        self.limits = limits
        self.constrain = constrain

    def __call__(self, theta: Sequence[float]) -> tuple[list[float], tuple[str, ...]]:
        boxed = self.limits.clamp(theta)
        active: tuple[str, ...] = ()
        if self.constrain is not None:
            boxed, active = self.constrain(boxed)
            boxed = self.limits.clamp(boxed)
        return boxed, tuple(active)

    def posture(self, theta: Sequence[float]) -> Posture:
        return tuple(self(theta)[0])
