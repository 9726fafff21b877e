"""What a coupled servo can form: one servo drives several joints with a fixed distribution
``θ_j = d_j·q`` (``transmission: coupled``, docs/hands.md), so of every posture of its joints it forms
only the one on that line. The mapping's goal is the least-squares ``q = Σ d_j θ_j / Σ d_j²``; the
posture the hand forms is ``d_j·q`` for each of them. ``unformable`` finds the coupled servos whose
joints a posture puts off their line, with the posture they form instead, for ``pose`` (a printed
line) and ``Hand.set_pose`` (an ``UnformablePosture`` warning).
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from controller.config.servos import ServoSpec, Transmission

TOLERANCE_DEG = 0.05     # a joint this close to what its servo forms is formed (a tick is about 0.1°)


class UnformablePosture(UserWarning):
    """``Hand.set_pose`` was given a posture a coupled servo cannot form (the message says which it forms)."""


@dataclass(frozen=True)
class CoupledServo:
    """One coupled servo: its id and ``(channel, d_j)`` for each joint it drives."""

    servo_id: int
    joints: tuple[tuple[str, float], ...]

    def formed(self, theta: Mapping[str, float]) -> dict[str, float]:
        """The posture of its joints it forms for ``theta`` (deg by channel): ``d_j·q``, q least squares."""
        q = sum(d * theta[j] for j, d in self.joints) / sum(d * d for _, d in self.joints)
        return {j: d * q for j, d in self.joints}

    def rule(self) -> str:
        """``index.dip = 0.6667·index.pip``: how its joints move together, by the first one."""
        (first, d0), *rest = self.joints
        if d0 == 0.0:
            return ", ".join(f"{j} = {d:.4g}·q" for j, d in self.joints)
        return ", ".join(f"{j} = {d / d0:.4g}·{first}" for j, d in rest)

    def as_info(self) -> dict[str, Any]:
        """Its JSON form in a hand's ``info`` (what a remote hand checks with)."""
        return {"id": self.servo_id, "joints": {j: d for j, d in self.joints}}


def from_info(items: Any) -> tuple[CoupledServo, ...]:
    """The coupled servos of a served hand's ``info`` (``CoupledServo.as_info``); an entry that is not
    one (another version's info, a bad peer) is left out: the check is advice, never a failure."""
    out = []
    for item in items if isinstance(items, list) else ():
        try:
            joints = tuple((str(j), float(d)) for j, d in dict(item["joints"]).items())
            servo = CoupledServo(int(item["id"]), joints)
        except (KeyError, TypeError, ValueError):
            continue
        norm = sum(d * d for _, d in joints)
        if joints and math.isfinite(norm) and norm > 0.0:
            out.append(servo)
    return tuple(out)


@dataclass(frozen=True)
class Unformable:
    """A coupled servo's joints as asked and as it forms them."""

    servo: CoupledServo
    asked: dict[str, float]
    formed: dict[str, float]

    def line(self) -> str:
        """``index.pip 0°, index.dip 30° cannot be formed: servo 7 moves them together (index.dip =
        0.6667·index.pip); it forms index.pip 13.85°, index.dip 9.231°``."""
        asked = ", ".join(f"{j} {x:.4g}°" for j, x in self.asked.items())
        formed = ", ".join(f"{j} {x:.4g}°" for j, x in self.formed.items())
        return (f"{asked} cannot be formed: servo {self.servo.servo_id} moves them together ({self.servo.rule()}); "
                f"it forms {formed}")


def coupled_servos(specs: Sequence[ServoSpec]) -> tuple[CoupledServo, ...]:
    """The hand's coupled servos, in the config's order."""
    return tuple(CoupledServo(s.id, tuple((j, float(d)) for j, d in s.routing))
                 for s in specs if s.transmission is Transmission.COUPLED)


def unformable(servos: Sequence[CoupledServo], theta: Mapping[str, float],
               tolerance_deg: float = TOLERANCE_DEG) -> list[Unformable]:
    """The coupled servos whose joints ``theta`` (deg by channel) puts off their line; a servo with a
    joint ``theta`` does not give is left out (a remote hand may not know every angle)."""
    out = []
    for servo in servos:
        if any(j not in theta for j, _ in servo.joints):
            continue
        asked = {j: float(theta[j]) for j, _ in servo.joints}
        formed = servo.formed(asked)
        if any(abs(formed[j] - asked[j]) > tolerance_deg for j in asked):
            out.append(Unformable(servo, asked, formed))
    return out


def warn_unformable(servos: Sequence[CoupledServo], theta: Mapping[str, float], named: Collection[str],
                    stacklevel: int = 3) -> list[Unformable]:
    """``Hand.set_pose``'s check: an ``UnformablePosture`` warning per coupled servo with a joint in
    ``named`` (the channels the call set) that ``theta`` puts off its line; returns them."""
    off = [u for u in unformable(servos, theta) if any(j in named for j, _ in u.servo.joints)]
    for item in off:
        warnings.warn(item.line(), UnformablePosture, stacklevel=stacklevel)
    return off
