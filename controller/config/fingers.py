"""The ``fingers:`` section of a hand config: each finger's geometry and its joints (docs/hands.md).

The hand's **channels are its joints, in the config's order**, named ``<finger>.<joint>``: fingers
thumb, index, middle, ring, little and the wrist; joints cmc, abd, mcp, pip, dip, ip (wrist: flex,
dev). Each joint is one of:

* ``tendon``: the paper's chord model, u ↔ θ by eq. (3) (``controller.model.kinematics``); only for
  a finger's three chord joints (mcp, pip, dip; the thumb's cmc, mcp, ip) and needs ``length_mm``;
* ``linear``: u ∈ [0, 1] ↔ θ linearly on each side of its neutral (``controller.model.linear``);
* ``passive``: no actuator; θ = k·θ_of, a rule on another joint of the same finger (k = 2/3).

A long finger's actuated ``dip`` follows θ_dip = 2/3 θ_pip whenever a motion does not write it
(eq. (2)); ``follows:`` changes k or turns that off.

Geometry per finger (docs/design.md §2): length L, bone ratio MP:PD:DC (default 5:3:2), attachment
ratios per joint (default mcp 3:1 = Mm:mP, pip 1:1 = Pp:pD, dip 1:3 = Dd:dC) and the palm-ligament
distance s (default 5L/9). The tendon across each joint runs between attachment points at
distances a (proximal) and b (distal) from it:

    mcp: a = s,   b = Mm          pip: a = mP,  b = Pp          dip: a = pD,  b = Dd

The thumb's cmc, mcp, ip take the places of mcp, pip, dip with the thumb's own numbers.
"""
from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from controller.errors import UserError
from controller.formats.fields import Fields, to_number
from controller.formats.yamlio import LineList, line_of
from controller.names import FINGER_JOINT_NAMES, PARTS, WRIST_JOINT_NAMES

CHORD_JOINTS: dict[str, tuple[str, str, str]] = {
    "thumb": ("cmc", "mcp", "ip"), **{f: ("mcp", "pip", "dip") for f in ("index", "middle", "ring", "little")}}
# proximal-to-distal rank of a joint within its finger (routing checks, ordering in messages)
JOINT_RANK: dict[str, int] = {"flex": 0, "dev": 0, "cmc": 0, "abd": 1, "mcp": 2, "pip": 3, "dip": 4, "ip": 4}

DEFAULT_BONE_RATIO = (5.0, 3.0, 2.0)                           # paper §2: MP:PD:DC
DEFAULT_ATTACH_RATIO = ((3.0, 1.0), (1.0, 1.0), (1.0, 3.0))    # paper §2: Mm:mP, Pp:pD, Dd:dC
DEFAULT_U0 = ("3/11", "1/3", "2/5")                            # paper §3.2: open hand, proximal to distal
DEFAULT_LINEAR_U0 = 0.5                                        # abd, wrist and other non-chord joints
DEFAULT_S_OVER_L = 5.0 / 9.0                                   # the value baked into eq. (3)
DEFAULT_RULE_K = 2.0 / 3.0                                     # paper eq. (2): θ_dip = 2/3 θ_pip
MIN_ATTACH_MM = 1e-3       # a tendon attachment closer than 1 µm to its joint is a typo (and underflows)
MAX_LENGTH_MM = 1000.0     # a finger (or its tendon's offset s) a metre long is a typo, and far beyond overflows
MAX_RATIO = 1000.0         # bone and attachment ratios: a thousand to one is already no finger
MAX_SPEED_DPS = 1e5        # joint speeds: far beyond any servo
MAX_LINEAR_DEG = 360.0
MIN_RANGE_DEG = 0.01       # smallest non-zero range: below it the linear maps underflow (a typo, not a hand)


class JointKind(enum.Enum):
    """How a joint's angle follows from the motion (module docstring)."""

    TENDON = "tendon"
    LINEAR = "linear"
    PASSIVE = "passive"


@dataclass(frozen=True)
class JointSpec:
    """One joint as configured: kind, contraction at rest, range, speed and its tendon geometry."""

    channel: str
    u0: float
    min_deg: float
    max_deg: float
    max_speed_dps: float
    a_mm: float = 0.0                # tendon joints only
    b_mm: float = 0.0
    line: int | None = None
    kind: JointKind = JointKind.TENDON
    neutral_deg: float = 0.0         # linear joints: θ at u0
    follows: tuple[str, float] | None = None   # (channel, k): passive always, else when unwritten

    @property
    def finger(self) -> str:
        return self.channel.split(".", 1)[0]

    @property
    def joint(self) -> str:
        return self.channel.split(".", 1)[1]


@dataclass(frozen=True)
class FingerSpec:
    """One finger (or the wrist): geometry (tendon joints only; else zeros) and its joints."""

    name: str
    length_mm: float
    s_mm: float
    bone_ratio: tuple[float, float, float]
    attach_ratio: tuple[tuple[float, float], ...]
    bones_mm: tuple[float, float, float]
    joints: tuple[JointSpec, ...]

    @property
    def has_geometry(self) -> bool:
        return self.length_mm > 0


@dataclass(frozen=True)
class Fingers:
    """The section: each finger by name, and every joint by channel in the config's order."""

    fingers: Mapping[str, FingerSpec]
    joints: Mapping[str, JointSpec]


def parse_fingers(document: Any, source: str) -> Fingers:
    """Read and check the ``fingers:`` section of a hand config document (``FILE:LINE`` errors)."""
    top = Fields(document, source, "hand config")
    fingers_f = top.mapping("fingers", what="fingers section")
    fingers_f.reject_unknown(PARTS)
    fingers: dict[str, FingerSpec] = {}
    for finger in fingers_f.data:
        fingers[finger] = _parse_finger(finger, fingers_f.mapping(finger, what=f"finger {finger}"))
    joints = {j.channel: j for f in fingers.values() for j in f.joints}
    if not joints:
        raise top.error("the hand has no joints: give each finger a joints: section", "fingers")
    _check_rules(joints, source)
    return Fingers(MappingProxyType(fingers), MappingProxyType(joints))


def _check_rules(joints: Mapping[str, JointSpec], source: str) -> None:
    """Every ``follows`` names a driven joint of this hand."""
    for c, j in joints.items():
        if j.follows is None:
            continue
        of, _ = j.follows
        if of not in joints:
            raise UserError(f"{c} follows {of}, which this hand does not have; expected a joint of the same "
                            f"finger", source, j.line)
        if joints[of].kind is JointKind.PASSIVE:
            raise UserError(f"{c} follows {of}, a passive joint; a rule must follow a driven joint", source, j.line)


def _parse_finger(finger: str, f: Fields) -> FingerSpec:
    allowed = WRIST_JOINT_NAMES if finger == "wrist" else FINGER_JOINT_NAMES
    chord = CHORD_JOINTS.get(finger, ())
    f.reject_unknown(("length_mm", "s_mm", "bone_ratio", "attach_ratio", "joints"))
    jf = f.mapping("joints", what=f"{finger} joints")
    jf.reject_unknown(allowed)
    kinds = {name: _kind_of(finger, name, jf, f.has("length_mm")) for name in jf.data}
    needs_geometry = any(k is JointKind.TENDON for k in kinds.values())
    if needs_geometry and not f.has("length_mm"):
        first = next(n for n, k in kinds.items() if k is JointKind.TENDON)
        raise jf.error(f"{finger}.{first} is a tendon joint (the chord model), which needs the finger's "
                       f"length_mm; give length_mm or make it kind: linear", first)
    length = f.number("length_mm", lo=0.0, lo_open=True, hi=MAX_LENGTH_MM) if f.has("length_mm") else 0.0
    s = f.number("s_mm", default=DEFAULT_S_OVER_L * length, lo=0.0, lo_open=True, hi=MAX_LENGTH_MM) if length else 0.0
    r0, r1, r2 = _positive_list(f, "bone_ratio", 3, DEFAULT_BONE_RATIO)
    bone_ratio = (r0, r1, r2)
    attach: list[tuple[float, float]] = list(DEFAULT_ATTACH_RATIO)
    if f.has("attach_ratio"):
        af = f.mapping("attach_ratio", what=f"{finger} attach_ratio")
        af.reject_unknown(chord)
        for i, joint in enumerate(chord):
            if af.has(joint):
                p, q = _positive_list(af, joint, 2, attach[i])
                attach[i] = (p, q)
    total = sum(bone_ratio)
    bones = (length * r0 / total, length * r1 / total, length * r2 / total)
    # attachment distances: the tendon of joint k runs from the bone before it to the bone after it
    prox_mm = bones[0] * attach[0][0] / sum(attach[0])        # Mm: on the first bone, from the mcp
    a_b = (
        (s, prox_mm),                                                         # mcp: s, Mm
        (bones[0] * attach[0][1] / sum(attach[0]), bones[1] * attach[1][0] / sum(attach[1])),  # pip: mP, Pp
        (bones[1] * attach[1][1] / sum(attach[1]), bones[2] * attach[2][0] / sum(attach[2])),  # dip: pD, Dd
    )
    if needs_geometry:
        for joint, (a, b) in zip(chord, a_b, strict=False):
            if joint in kinds and kinds[joint] is JointKind.TENDON and min(a, b) < MIN_ATTACH_MM:
                raise f.error(f"{finger}.{joint}: tendon attachment distances a = {a:g} mm, b = {b:g} mm are "
                              f"degenerate (below {MIN_ATTACH_MM:g} mm); check length_mm, s_mm and the ratios",
                              "length_mm")
    joints = []
    for joint in jf.data:
        sub = jf.mapping(joint, what=f"joint {finger}.{joint}")
        kind = kinds[joint]
        if kind is JointKind.TENDON:
            slot = chord.index(joint)
            joints.append(_parse_joint(f"{finger}.{joint}", sub, DEFAULT_U0[slot], *a_b[slot]))
        elif kind is JointKind.LINEAR:
            default_u0 = to_number(DEFAULT_U0[chord.index(joint)]) if joint in chord else DEFAULT_LINEAR_U0
            joints.append(_parse_linear(f"{finger}.{joint}", sub, float(default_u0 or DEFAULT_LINEAR_U0)))
        else:
            joints.append(_parse_passive(finger, joint, sub, jf))
    joints = [_with_default_rule(j, jf) for j in joints]
    return FingerSpec(finger, length, s, bone_ratio, tuple(attach), bones, tuple(joints))


def _kind_of(finger: str, joint: str, jf: Fields, has_length: bool) -> JointKind:
    sub = jf.mapping(joint, what=f"joint {finger}.{joint}")
    chord = CHORD_JOINTS.get(finger, ())
    default = "tendon" if joint in chord and has_length else "linear"
    kind = JointKind(sub.string("kind", default=default, choices=tuple(k.value for k in JointKind)))
    if kind is JointKind.TENDON and joint not in chord:
        expected = ", ".join(chord) if chord else "none on the wrist"
        raise sub.error(f"{finger}.{joint} cannot be a tendon joint: the chord model covers a finger's "
                        f"{expected}; use kind: linear", "kind" if sub.has("kind") else None)
    return kind


def _parse_joint(channel: str, f: Fields, default_u0: str, a: float, b: float) -> JointSpec:
    f.reject_unknown(("kind", "u0", "min_deg", "max_deg", "max_speed_dps", "follows"))
    u0 = f.number("u0", default=to_number(default_u0))
    if not 0.0 < u0 < 1.0:
        raise f.error(f"u0 must lie strictly between 0 and 1 (the open hand's contraction), got {u0:g}", "u0")
    lo = f.number("min_deg")
    if lo > 0:
        raise f.error(f"min_deg is the extension limit and must be <= 0 (0 = no hyperextension), got {lo:g}",
                      "min_deg")
    if lo <= -180:
        raise f.error(f"min_deg must be above -180, got {lo:g}", "min_deg")
    if -MIN_RANGE_DEG < lo < 0:
        raise f.error(f"min_deg {lo:g} is a vanishing extension range: use 0 (none) or at most "
                      f"-{MIN_RANGE_DEG:g}", "min_deg")
    hi = f.number("max_deg")
    if hi < MIN_RANGE_DEG:
        raise f.error(f"max_deg is the flexion limit and must be at least {MIN_RANGE_DEG:g}, got {hi:g}", "max_deg")
    if hi >= 180:
        raise f.error(f"max_deg {hi:g} cannot be reached: the tendon chord only shortens up to 180 degrees "
                      f"of flexion; expected a value below 180", "max_deg")
    speed = f.number("max_speed_dps", lo=0.0, lo_open=True, hi=MAX_SPEED_DPS)
    return JointSpec(channel, u0, lo, hi, speed, a, b, f.line(), JointKind.TENDON, 0.0, _follows(channel, f))


def _parse_linear(channel: str, f: Fields, default_u0: float) -> JointSpec:
    f.reject_unknown(("kind", "u0", "min_deg", "max_deg", "max_speed_dps", "neutral_deg", "follows"))
    u0 = f.number("u0", default=default_u0)
    if not 0.0 < u0 < 1.0:
        raise f.error(f"u0 must lie strictly between 0 and 1 (the contraction at the neutral), got {u0:g}", "u0")
    lo = f.number("min_deg", lo=-MAX_LINEAR_DEG, hi=MAX_LINEAR_DEG)
    hi = f.number("max_deg", lo=-MAX_LINEAR_DEG, hi=MAX_LINEAR_DEG)
    if hi - lo < MIN_RANGE_DEG:
        raise f.error(f"max_deg {hi:g} must be at least {MIN_RANGE_DEG:g} above min_deg {lo:g}", "max_deg")
    neutral = f.number("neutral_deg", default=min(max(0.0, lo), hi))
    if not lo <= neutral <= hi:
        raise f.error(f"neutral_deg {neutral:g} must lie within min_deg..max_deg ({lo:g}..{hi:g})", "neutral_deg")
    speed = f.number("max_speed_dps", lo=0.0, lo_open=True, hi=MAX_SPEED_DPS)
    return JointSpec(channel, u0, lo, hi, speed, 0.0, 0.0, f.line(), JointKind.LINEAR, neutral,
                     _follows(channel, f))


def _parse_passive(finger: str, joint: str, f: Fields, jf: Fields) -> JointSpec:
    channel = f"{finger}.{joint}"
    f.reject_unknown(("kind", "of", "k", "min_deg", "max_deg"))
    of = f.string("of")
    if of == joint or of not in jf.data:
        raise f.error(f"{channel} is passive and follows of: {of!r}, which is not another joint of the {finger}; "
                      f"expected one of {', '.join(n for n in jf.data if n != joint)}", "of")
    k = f.number("k", default=DEFAULT_RULE_K, lo=-10.0, hi=10.0)
    driver = jf.mapping(of, what=f"joint {finger}.{of}")
    d_lo, d_hi = driver.number("min_deg"), driver.number("max_deg")
    lo_d, hi_d = sorted((k * d_lo, k * d_hi))
    lo = f.number("min_deg", default=lo_d)
    hi = f.number("max_deg", default=hi_d)
    if hi - lo < MIN_RANGE_DEG:
        raise f.error(f"passive {channel}: range {lo:g}..{hi:g} is empty; give min_deg < max_deg", "max_deg")
    speed = abs(k) * driver.number("max_speed_dps") or 1.0
    neutral = min(max(0.0, lo), hi)
    return JointSpec(channel, DEFAULT_LINEAR_U0, lo, hi, speed, 0.0, 0.0, f.line(), JointKind.PASSIVE, neutral,
                     (f"{finger}.{of}", k))


def _follows(channel: str, f: Fields) -> tuple[str, float] | None:
    """An explicit ``follows: {of: pip, k: 2/3}`` (or ``follows: none``); None: not given or none."""
    if not f.has("follows"):
        return None
    if f.raw("follows") in ("none", None, False):
        return None
    sub = f.mapping("follows", what=f"{channel} follows")
    sub.reject_unknown(("of", "k"))
    finger = channel.split(".", 1)[0]
    return (f"{finger}.{sub.string('of')}", sub.number("k", default=DEFAULT_RULE_K, lo=-10.0, hi=10.0))


def _with_default_rule(j: JointSpec, jf: Fields) -> JointSpec:
    """A long finger's driven dip follows 2/3 of its pip when unwritten (eq. (2)), unless configured."""
    if j.kind is JointKind.PASSIVE or j.follows is not None:
        return j
    finger, joint = j.finger, j.joint
    if finger in ("thumb", "wrist") or joint != "dip" or "pip" not in jf.data:
        return j
    explicit = jf.mapping(joint, what=f"joint {j.channel}")
    if explicit.has("follows"):
        return j                          # follows: none
    return JointSpec(j.channel, j.u0, j.min_deg, j.max_deg, j.max_speed_dps, j.a_mm, j.b_mm, j.line, j.kind,
                     j.neutral_deg, (f"{finger}.pip", DEFAULT_RULE_K))


def _positive_list(f: Fields, key: str, count: int, default: Any) -> list[float]:
    if not f.has(key):
        return list(default)
    seq = f.raw(key)
    if not isinstance(seq, list) or len(seq) != count:
        raise f.error(f"{key} must be a list of {count} positive numbers, got {seq!r}", key)
    out = []
    for i, item in enumerate(seq):
        value = to_number(item)
        if value is None or not 0 < value <= MAX_RATIO:
            line = line_of(seq, i) if isinstance(seq, LineList) else f.line(key)
            raise UserError(f"{key}[{i}] must be a positive number up to {MAX_RATIO:g}, got {item!r}", f.source, line)
        out.append(value)
    return out
