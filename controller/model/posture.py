"""A finger's posture class from its joint angles, and the check of a motion's ``final:`` field.

Classes (docs/design.md §6 letters, plus T):

* ``E`` extended: every joint of the finger straight;
* ``F`` flexed: proximal and middle joints bent (a fist; for the thumb, folded into the palm);
* ``H`` hook: proximal joint straight, middle joint bent (the hook fist of tendon gliding, ASL X);
* ``T`` tabletop: proximal joint bent, the others straight (the paper's fig. 4 after phase one).

"Straight" and "bent" are measured as the flexion fraction ``θ / θ_max`` of each joint in the hand's
config, so the thresholds fit any hand: a joint is straight below ``STRAIGHT_BELOW`` (35 % of its
flexion range) and bent from ``BENT_FROM`` (50 %) up. In between the finger is unclassified (``?``),
which never matches a ``final:`` letter, so a half-way posture cannot pass for either.
The proximal/middle/distal joints are mcp/pip/dip, and mcp/ip/cmc for the thumb (its cmc is the base
joint; it counts as "distal" here only in that E and T also need it straight).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from controller.errors import UserError
from controller.names import CHANNEL_INDEX, CHANNELS, FINGERS

if TYPE_CHECKING:
    from controller.model.hand import HandModel
    from controller.model.pose import Pose


class EndsSomewhere(Protocol):
    """What the final-posture check needs of a motion (motion/load.py's ``Motion`` has it)."""

    duration: float

    def sample(self, t: float) -> list[float]: ...

POSTURES: dict[str, str] = {"E": "extended", "F": "flexed", "H": "hook", "T": "tabletop"}
UNCLASSIFIED = "?"
STRAIGHT_BELOW = 0.35
BENT_FROM = 0.50

# (proximal, middle, other) joint of each finger for the classification above.
_ROLE_JOINTS: dict[str, tuple[str, str, str]] = {
    "thumb": ("thumb.mcp", "thumb.ip", "thumb.cmc"),
    **{f: (f"{f}.mcp", f"{f}.pip", f"{f}.dip") for f in FINGERS if f != "thumb"},
}


def flexion_fraction(theta_deg: float, theta_max_deg: float) -> float:
    """How far a joint is flexed, as a fraction of its flexion range (negative when hyperextended)."""
    return theta_deg / theta_max_deg if theta_max_deg > 0 else 0.0


def classify_finger(finger: str, theta_deg: Sequence[float], theta_max_deg: Sequence[float],
                    channels: Sequence[str] = CHANNELS) -> str:
    """The posture letter of ``finger`` for a full posture (angles in ``channels`` order), or ``?``.
    A role joint the hand does not have counts as straight (an ORCA finger has no dip)."""
    index = CHANNEL_INDEX if channels is CHANNELS else {c: i for i, c in enumerate(channels)}
    fractions = [flexion_fraction(float(theta_deg[index[c]]), float(theta_max_deg[index[c]])) if c in index else 0.0
                 for c in _ROLE_JOINTS[finger]]
    straight = [f < STRAIGHT_BELOW for f in fractions]
    bent = [f >= BENT_FROM for f in fractions]
    if all(straight):
        return "E"
    if bent[0] and bent[1]:
        return "F"
    if straight[0] and bent[1]:
        return "H"
    if bent[0] and straight[1] and straight[2]:
        return "T"
    return UNCLASSIFIED


def classify_hand(theta_deg: Sequence[float], theta_max_deg: Sequence[float],
                  channels: Sequence[str] = CHANNELS) -> dict[str, str]:
    """Posture letter of every finger (of the default hand's five; a finger the hand lacks is ``?``)."""
    present = {c.split(".", 1)[0] for c in channels}
    return {f: classify_finger(f, theta_deg, theta_max_deg, channels) if f in present else UNCLASSIFIED
            for f in FINGERS}


def describe_finger(finger: str, theta_deg: Sequence[float], channels: Sequence[str] = CHANNELS) -> str:
    """``mcp 12°, pip 80°, dip 53°`` for messages."""
    index = {c: i for i, c in enumerate(channels)}
    parts = []
    for channel in _ROLE_JOINTS[finger]:
        if channel not in index:
            continue
        joint = channel.split(".")[1]
        parts.append((index[channel], f"{joint} {float(theta_deg[index[channel]]):.0f}°"))
    return ", ".join(text for _, text in sorted(parts))


def check_final(motion: EndsSomewhere, pose: Pose, hand: HandModel) -> list[UserError]:
    """Problems with a motion's ``final:`` field: each finger it names must end in that posture.

    The final posture is the motion's pose at its end (after the dip rule and constraints).
    """
    final: dict[str, str] = dict(getattr(motion, "final", None) or {})
    if not final:
        return []
    u = motion.sample(float(motion.duration))
    theta, _active = pose.theta_deg_tick(u)
    channels = tuple(getattr(hand, "channels", ()) or CHANNELS)
    got = classify_hand(theta, [float(x) for x in hand.theta_max_deg], channels)
    source = getattr(motion, "source", None)
    line = getattr(motion, "final_line", None)
    problems = []
    for finger, want in final.items():
        if got[finger] != want:
            problems.append(UserError(
                f"final posture of the {finger} is {got[finger]} ({POSTURES.get(got[finger], 'unclassified')}: "
                f"{describe_finger(finger, theta, channels)}), but final: says {want} ({POSTURES[want]})",
                source, line))
    return problems
