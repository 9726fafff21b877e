"""The ``servos:`` section of a hand config: which servo drives which joints, and how.

Per servo (``servos.list``, each field defaulting to ``servos.defaults``): its ``id``, ``model``, the
``channel`` it is named after and its ``transmission`` — ``tendon`` (a ``routing`` of moment arms
over the joints its tendon crosses, a pulley, a direction), ``linear`` (1:1 with its channel,
``inverted``, ``travel_deg``) or ``coupled`` (``joints: {joint: weight}``) — and ``lerobot:``, its
LeRobot motor name (an alias of the id) and norm mode. The mapping (controller/transmission/
mapping.py) turns these ``ServoSpec`` into ticks; docs/hands.md has the format. ``servos.other_side:
{reversed: [ids]}`` is the maker's own build of the other side's hand, for ``mirror``.

``parse_wiring`` reads only what a bus needs of the section — each servo's id and model — by the
same rules, so that ``open_bus`` can take a file that gives just those.
"""
from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from controller.config.fingers import JointSpec
from controller.errors import UserError
from controller.formats.bounds import TRAVEL_TURNS
from controller.formats.fields import Fields
from controller.names import CHANNELS

MAX_SERVO_ID = 252    # the highest servo id a hand may use (Dynamixel addresses up to 252, Feetech 253)
DEFAULT_TICKS_PER_REV = 4096  # X-series and STS3215 (docs/design.md §5, §6)
MAX_TICKS_PER_REV = 1 << 20   # the finest encoder of any Dynamixel (P series) has fewer
MAX_ARM_MM = 1000.0  # pulley radii and moment arms: a metre is a typo, and far beyond overflows
_SERVO_FIELDS = frozenset({"id", "channel", "routing", "model", "pulley_radius_mm", "direction", "ticks_per_rev",
                           "transmission", "inverted", "rounding", "joints", "spool_radius_mm", "travel_deg",
                           "lerobot"})
_DEFAULT_FIELDS = frozenset({"model", "pulley_radius_mm", "direction", "ticks_per_rev", "transmission", "rounding",
                             "spool_radius_mm"})
NOMINAL_SPOOL_MM = 8.0   # linear/coupled servos: tendon per radian for the safety policy's mm (nominal)
_JOINT_RANK = {"flex": 0, "dev": 0, "cmc": 0, "abd": 2, "mcp": 2, "pip": 3, "dip": 4, "ip": 4}


class Transmission(enum.Enum):
    TENDON = "tendon"
    LINEAR = "linear"
    COUPLED = "coupled"


class Rounding(enum.Enum):
    NEAREST = "nearest"
    TOWARD_ZERO = "toward_zero"     # int(): what ORCA's Dynamixel client does


class NormMode(enum.Enum):
    """LeRobot's MotorNormMode values (controller/transmission/lerobot_units.py)."""

    RANGE_0_100 = "range_0_100"
    RANGE_M100_100 = "range_m100_100"
    DEGREES = "degrees"


@dataclass(frozen=True)
class ServoSpec:
    """One tendon servo from the hand config's ``servos:`` section."""

    id: int
    channel: str                               # the joint channel this tendon is named after
    model: str
    routing: tuple[tuple[str, float], ...]     # (joint channel, moment arm mm/rad), proximal first
    pulley_radius_mm: float                    # tendon: the pulley; linear/coupled: the spool (safety's mm)
    direction: int                             # +1: positive shaft rotation reels the tendon in
    ticks_per_rev: int = DEFAULT_TICKS_PER_REV
    transmission: Transmission = Transmission.TENDON
    inverted: bool = False                     # linear/coupled: ticks fall as the joint flexes
    rounding: Rounding = Rounding.NEAREST
    range_deg: tuple[float, float] = (0.0, 0.0)   # linear/coupled: the range of q (the first joint's)
    travel_deg: float | None = None            # linear: nominal motor-shaft degrees between the joint's stops
    lerobot_name: str | None = None            # LeRobot's name of this motor (``lerobot:``), an alias of the id
    lerobot_norm: NormMode = NormMode.RANGE_0_100   # LeRobot's norm mode for it

    def arm(self, channel: str) -> float:
        """Moment arm (mm/rad) of this tendon at ``channel``; 0 if it does not cross it."""
        for name, arm in self.routing:
            if name == channel:
                return arm
        return 0.0


def _finger(channel: str) -> str:
    return channel.split(".", 1)[0]


def _rank(channel: str) -> int:
    return _JOINT_RANK.get(channel.split(".", 1)[1], 9)


def parse_servos(document: Any, source: str, joints: Mapping[str, JointSpec] | None = None) -> tuple[ServoSpec, ...]:
    """Read and check the ``servos:`` section of a hand config document (``FILE:LINE`` errors) against
    the hand's ``joints`` (its channels and ranges); None: the default hand's 15 channels."""
    channels: tuple[str, ...] = tuple(joints) if joints else CHANNELS
    cindex = {c: i for i, c in enumerate(channels)}
    lo_deg = [joints[c].min_deg for c in channels] if joints else [0.0] * len(channels)
    hi_deg = [joints[c].max_deg for c in channels] if joints else [0.0] * len(channels)
    defaults, entries = _servo_section(document, source)
    specs: list[ServoSpec] = []
    seen_ids: dict[int, int] = {}
    seen_channels: dict[str, int] = {}
    seen_aliases: dict[str, int] = {}
    for index, entry in enumerate(entries):
        item = Fields(entry, source, f"servos.list[{index}]")
        item.reject_unknown(_SERVO_FIELDS)
        pick = _Pick(item, defaults)
        servo_id = _servo_id(item, seen_ids)
        channel = item.string("channel")
        if channel not in cindex:
            raise item.error(f"unknown channel {channel!r}; expected one of {', '.join(channels)}", "channel")
        if channel in seen_channels:
            raise item.error(f"channel {channel} already has a servo (line {seen_channels[channel]})", "channel")
        seen_channels[channel] = item.line("channel") or 0
        model = _model(pick)
        kind = Transmission(pick.string("transmission", fallback="tendon", choices=tuple(t.value for t in Transmission)))
        rounding = Rounding(pick.string("rounding", fallback="nearest", choices=tuple(r.value for r in Rounding)))
        if kind is Transmission.TENDON:
            specs.append(_lerobot_alias(item, _tendon_spec(item, servo_id, channel, model, rounding, cindex, pick),
                                        seen_aliases))
            continue
        specs.append(_lerobot_alias(item, _linear_spec(item, servo_id, channel, model, kind, rounding, cindex, lo_deg,
                                                       hi_deg, pick), seen_aliases))
        for joint, _ in specs[-1].routing:
            if joint != channel:
                if joint in seen_channels:
                    raise item.error(f"servo {servo_id} drives {joint}, which already has a servo", "joints")
                seen_channels[joint] = item.line("joints") or 0
    _check_crossed_actuated(specs, entries, set(seen_channels), source)
    _check_other_side(document, source, set(seen_ids))
    return tuple(specs)


def _lerobot_alias(item: Fields, spec: ServoSpec, seen: dict[str, int]) -> ServoSpec:
    """A servo entry's ``lerobot:`` (LeRobot's motor name, or ``{name, norm_mode}``), unique."""
    if not item.has("lerobot"):
        return spec
    if isinstance(item.raw("lerobot"), dict):
        sub = item.mapping("lerobot", what=f"lerobot of servo {spec.id}")
        sub.reject_unknown(("name", "norm_mode"))
        name = sub.string("name")
        norm = NormMode(sub.string("norm_mode", default=NormMode.RANGE_0_100.value,
                                   choices=tuple(m.value for m in NormMode)))
    else:
        name, norm = item.string("lerobot"), NormMode.RANGE_0_100
    if not name.isidentifier():
        raise item.error(f"servo {spec.id}: lerobot name {name!r} is not a LeRobot motor name (letters, digits "
                         f"and _, such as index_radial_flexor)", "lerobot")
    if name in seen:
        raise item.error(f"servo {spec.id}: lerobot name {name} is servo {seen[name]}'s already", "lerobot")
    seen[name] = spec.id
    return dataclasses.replace(spec, lerobot_name=name, lerobot_norm=norm)


def _check_other_side(document: Any, source: str, ids: set[int]) -> None:
    """``servos.other_side: {reversed: [ids]}``: the maker's own build of the other side's hand (which
    servos turn the reversed way there: tendon direction −1, linear/coupled inverted), for ``mirror``."""
    section = Fields(document, source, "hand config").mapping("servos", what="servos section")
    if not section.has("other_side"):
        return
    other = section.mapping("other_side", what="servos.other_side")
    other.reject_unknown(("reversed",))
    listed = other.sequence("reversed")
    for i, sid in enumerate(listed):
        if isinstance(sid, bool) or not isinstance(sid, int) or sid not in ids:
            raise other.error(f"servos.other_side.reversed[{i}] is {sid!r}; expected a servo id of servos.list",
                              "reversed")


@dataclass(frozen=True)
class Wiring:
    """What a bus needs of the section: the servo ids in the config's order and each one's model."""

    ids: tuple[int, ...]
    models: Mapping[int, str]


def parse_wiring(document: Any, source: str) -> Wiring:
    """Each servo's id and model from the ``servos:`` section, by ``parse_servos``'s rules for them
    (the other fields are not read: a file may give only these)."""
    defaults, entries = _servo_section(document, source)
    seen_ids: dict[int, int] = {}
    models: dict[int, str] = {}
    for index, entry in enumerate(entries):
        item = Fields(entry, source, f"servos.list[{index}]")
        servo_id = _servo_id(item, seen_ids)
        models[servo_id] = _model(_Pick(item, defaults))
    return Wiring(tuple(models), MappingProxyType(models))


def _servo_id(item: Fields, seen_ids: dict[int, int]) -> int:
    """The entry's ``id``, refused if an earlier entry has it (``seen_ids``: id → its line, updated)."""
    servo_id = item.integer("id", lo=0, hi=MAX_SERVO_ID)
    if servo_id in seen_ids:
        raise item.error(f"servo id {servo_id} is used twice (first on line {seen_ids[servo_id]})", "id")
    seen_ids[servo_id] = item.line("id") or 0
    return servo_id


def _model(pick: _Pick) -> str:
    """The servo's model name, its own or ``servos.defaults``'."""
    if pick.given("model"):
        return pick.string("model")
    raise pick.item.error("servo has no model (set servos.defaults.model or model: here)")


def _servo_section(document: Any, source: str) -> tuple[Fields | None, list]:
    """The ``servos:`` section's ``defaults`` (None if absent) and non-empty ``list``, checked."""
    top = Fields(document, source, "hand config")
    if not top.has("servos"):
        raise top.error("this hand config has no servos: section (which servo pulls which tendon), so it can be "
                        "rendered and plotted but not played on a bus; see configs/hand.yaml")
    section = top.mapping("servos", what="servos section")
    section.reject_unknown(("defaults", "list", "other_side"))
    defaults = section.mapping("defaults", default=None, what="servos.defaults")
    if defaults is not None:
        defaults.reject_unknown(_DEFAULT_FIELDS)
    entries = section.sequence("list")
    if not entries:
        raise section.error("servos.list is empty; expected one entry per tendon servo", "list")
    return defaults, entries


@dataclass(frozen=True)
class _Pick:
    """One servo entry's field reader that falls back on ``servos.defaults``."""

    item: Fields
    defaults: Fields | None

    def _source(self, key: str, required: bool) -> Fields | None:
        """Where ``key`` is given: the servo's own entry, else the defaults; None: neither (a fallback
        applies), or the error when the key is required."""
        if self.item.has(key):
            return self.item
        if self.defaults is not None and self.defaults.has(key):
            return self.defaults
        if required:
            raise self.item.error(f"servo has no {key!r} and servos.defaults does not give one")
        return None

    def given(self, key: str) -> bool:
        """Whether the entry or the defaults give ``key``."""
        return self._source(key, False) is not None

    def string(self, key: str, fallback: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        where = self._source(key, fallback is None)
        return where.string(key, choices=choices) if where is not None else str(fallback)

    def number(self, key: str, fallback: float | None = None, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False) -> float:
        where = self._source(key, fallback is None)
        return where.number(key, lo=lo, hi=hi, lo_open=lo_open) if where is not None else float(fallback or 0.0)

    def integer(self, key: str, fallback: int | None = None, lo: int | None = None, hi: int | None = None) -> int:
        where = self._source(key, fallback is None)
        return where.integer(key, lo=lo, hi=hi) if where is not None else int(fallback or 0)


def _tendon_spec(item: Fields, servo_id: int, channel: str, model: str, rounding: Rounding,
                 cindex: Mapping[str, int], pick: _Pick) -> ServoSpec:
    """A tendon servo entry: its pulley, direction, ticks per revolution and routing."""
    radius = pick.number("pulley_radius_mm", lo=0.0, lo_open=True, hi=MAX_ARM_MM)
    direction = pick.integer("direction", fallback=1)
    if direction not in (1, -1):
        raise item.error(f"direction must be 1 or -1, got {direction}", "direction" if item.has("direction") else None)
    tpr = pick.integer("ticks_per_rev", fallback=DEFAULT_TICKS_PER_REV, lo=2, hi=MAX_TICKS_PER_REV)
    routing = _parse_routing(item, servo_id, channel, cindex)
    return ServoSpec(servo_id, channel, model, routing, radius, direction, tpr, Transmission.TENDON,
                     False, rounding)


def _parse_routing(item: Fields, servo_id: int, channel: str,
                   cindex: Mapping[str, int]) -> tuple[tuple[str, float], ...]:
    """A tendon servo's ``routing:`` (joint → moment arm), checked against its finger, sorted proximal first."""
    routing_fields = item.mapping("routing", what=f"routing of servo {servo_id}")
    routing: list[tuple[str, float]] = []
    for joint in routing_fields.data:
        if joint not in cindex:
            raise routing_fields.error(f"unknown joint {joint!r} in routing; expected a channel name like "
                                       f"index.pip", joint)
        if _finger(joint) != _finger(channel):
            raise routing_fields.error(f"servo {servo_id} ({channel}) routes across {joint}, a joint of "
                                       f"another finger; a tendon crosses joints of its own finger only", joint)
        if _rank(joint) > _rank(channel):
            raise routing_fields.error(f"servo {servo_id} ({channel}) crosses {joint}, distal to its own joint; "
                                       f"a flexor crosses its joint and the joints proximal to it", joint)
        if joint.endswith(".abd") and joint != channel:
            arm = routing_fields.number(joint, lo=-MAX_ARM_MM, hi=MAX_ARM_MM)  # signed: which way
            if arm == 0:
                raise routing_fields.error(f"moment arm at {joint} must not be 0 (leave the joint out)", joint)
        else:
            arm = routing_fields.number(joint, lo=0.0, lo_open=True, hi=MAX_ARM_MM)
        routing.append((joint, arm))
    if channel not in dict(routing):
        raise routing_fields.error(f"servo {servo_id} routing must include its own joint {channel} "
                                   f"with a moment arm > 0")
    routing.sort(key=lambda pair: cindex[pair[0]])
    return tuple(routing)


def _check_crossed_actuated(specs: Sequence[ServoSpec], entries: Sequence[object], actuated: set[str],
                            source: str) -> None:
    """Every joint a tendon crosses must have a servo of its own, or feedback cannot estimate it."""
    for spec, entry in zip(specs, entries, strict=False):
        for joint, _ in spec.routing:
            if joint not in actuated:
                raise UserError(f"servo {spec.id} crosses {joint}, which has no servo of its own, so its angle "
                                f"cannot be estimated from feedback; add a servo for {joint} or drop it from the "
                                f"routing", source, getattr(entry, "line", None))


def _linear_spec(item: Fields, servo_id: int, channel: str, model: str, kind: Transmission, rounding: Rounding,
                 index: Mapping[str, int], lo_deg: Sequence[float], hi_deg: Sequence[float],
                 pick: _Pick) -> ServoSpec:
    """A linear (1:1) or coupled servo entry."""
    inverted = item.boolean("inverted", default=False)
    travel = item.number("travel_deg", default=None, lo=0.0, lo_open=True, hi=TRAVEL_TURNS.hi * 360.0)
    if travel is not None and kind is not Transmission.LINEAR:
        raise item.error(f"servo {servo_id}: travel_deg is a linear servo's (its motor travel between the "
                         f"joint's hard stops)", "travel_deg")
    tpr = pick.integer("ticks_per_rev", fallback=DEFAULT_TICKS_PER_REV, lo=2, hi=MAX_TICKS_PER_REV)
    spool = pick.number("spool_radius_mm", fallback=NOMINAL_SPOOL_MM, lo=0.0, lo_open=True, hi=MAX_ARM_MM)
    if item.has("routing"):
        raise item.error(f"servo {servo_id} is {kind.value}: it has no routing (that is a tendon servo's); "
                         f"{'give joints: {joint: weight}' if kind is Transmission.COUPLED else 'drop it'}", "routing")
    if kind is Transmission.LINEAR:
        if item.has("joints"):
            raise item.error(f"servo {servo_id} is linear (one joint, its channel); joints: is for coupled", "joints")
        dist: list[tuple[str, float]] = [(channel, 1.0)]
    else:
        jf = item.mapping("joints", what=f"joints of servo {servo_id}")
        dist = []
        for joint in jf.data:
            if joint not in index:
                raise jf.error(f"unknown joint {joint!r}; expected a channel of this hand", joint)
            dist.append((joint, jf.number(joint)))
        if not dist or dist[0][0] != channel or dist[0][1] == 0:
            raise jf.error(f"servo {servo_id}: joints must start with its channel {channel} with a weight != 0", None)
        if len(dist) < 2:
            raise jf.error(f"servo {servo_id} is coupled but drives one joint; use transmission: linear", None)
    i = index[channel]
    q_range = tuple(sorted((lo_deg[i] / dist[0][1], hi_deg[i] / dist[0][1])))
    return ServoSpec(servo_id, channel, model, tuple(dist), spool, -1 if inverted else 1, tpr, kind, inverted,
                     rounding, (float(q_range[0]), float(q_range[1])), travel)


