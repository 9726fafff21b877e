"""``handctl import orca MODEL_DIR``: an ORCA hand's model files → a handctl hand config and calibration.

ORCA (orca-core) describes a hand in ``config.yaml`` (``joint_ids``, a signed ``joint_to_motor_map``
— a negative id is an inverted motor —, ``joint_roms`` in degrees, ``type: right|left``) and, once
calibrated, ``calibration.yaml`` (``motor_limits``: motor radians ``[lo, hi]`` per motor id,
``joint_to_motor_ratios``: motor radians per joint degree). Facts of orca-core 0.12.0 this follows
(docs/hands.md cites them): ``motor_rad = lo + (θ − rom_lo)·ratio`` (``lo + (rom_hi − θ)·ratio``
inverted), ``ticks = int(rad / (2π/4096))``, commands clamped to the ROMs first, one motor per joint.

The hand config gets one linear joint per ORCA joint (ORCA's ROM as its range, ORCA's order), one
linear servo per motor (``inverted``, ``rounding: toward_zero``), ORCA's limits and no couplings. The
calibration keeps ORCA's radians exactly (``min_rad``, ``ratio_rad_per_deg``) beside whole ticks that
never leave the measured limits. Without a ``calibration.yaml`` it is ``method: nominal``: limits
from ``joint_motor_travel_v21`` (or ORCA's mock ratio 0.007 rad/deg) starting at tick 0, which
``play`` then says at every start.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from controller.bus.tables import OperatingMode, default_registry
from controller.errors import UserError
from controller.formats import yamlio
from controller.formats.bounds import JOINT_DEG, RATIO_RAD_PER_DEG, SERVO_TICKS, TRAVEL_TURNS, Bound
from controller.formats.safe_write import Overwrite, check_destination, write_text
from controller.hands.emit import dump
from controller.model.kinematics import MIN_RANGE_DEG
from controller.transmission.calibration_file import (
    Calibration,
    ServoCalibration,
    format_calibration,
    linear_entry,
    ticks_within,
)

TICKS_PER_REV = 4096
POS_SCALE = 2.0 * math.pi / TICKS_PER_REV          # ORCA's DEFAULT_POS_SCALE
MOCK_RATIO = 0.007                                 # orca-core MockOrcaHand: rad per joint degree
NOMINAL_SPEED_DPS = 300.0                          # ORCA has no joint speed limit; nominal
FINGER_MODEL = "XC330-T288"                        # orca-core constants: finger motors
WRIST_MODEL = "XC430-W240"                         # orca-core's XC430-T240BB wrist: model number 1080
ORCA_RETURN_DELAY_US = 20    # orca-core constants: DYNAMIXEL_RETURN_DELAY_TIME_US, "validated on assembled hands"
MAX_MOTOR_ID = 252                                 # Dynamixel ids (controller/bus/ids.py)
TRAVEL_DEG = Bound("motor travel", "deg", 0.0, TRAVEL_TURNS.hi * 360.0, lo_open=True)   # joint_motor_travel_v21
LIMIT_RAD = Bound("motor limit", "rad", SERVO_TICKS.lo * POS_SCALE, SERVO_TICKS.hi * POS_SCALE)
ROM_SPAN_TOLERANCE = 0.05                          # limits vs ratio × ROM: ORCA's own arithmetic makes them equal
_FINGERS = {"thumb": "thumb", "index": "index", "middle": "middle", "ring": "ring", "pinky": "little"}


def channel_of(orca_joint: str) -> str:
    """ORCA's ``<finger>_<joint>`` → handctl's ``<finger>.<joint>`` (pinky → little, thumb_dip → thumb.ip,
    wrist → wrist.flex)."""
    if orca_joint == "wrist":
        return "wrist.flex"
    if orca_joint == "thumb_dip":
        return "thumb.ip"
    finger, _, joint = orca_joint.partition("_")
    if finger not in _FINGERS or joint not in ("cmc", "abd", "mcp", "pip", "dip"):
        raise KeyError(orca_joint)
    return f"{_FINGERS[finger]}.{joint}"


@dataclass(frozen=True)
class OrcaJoint:
    name: str                 # ORCA's joint id
    channel: str
    motor: int
    inverted: bool
    rom: tuple[float, float]


@dataclass(frozen=True)
class OrcaModel:
    source: str
    name: str
    side: str
    joints: tuple[OrcaJoint, ...]
    travel_deg: dict[str, float]
    neutral: dict[str, float]
    sequence: tuple[tuple[str, ...], ...] = ()   # calibration groups (channels), in ORCA's order


class _File:
    """Checked values of one ORCA file: every problem is one ``FILE:LINE: what is wrong, what is expected``."""

    def __init__(self, src: str) -> None:
        self.src = src

    def error(self, message: str, where: Any = None, key: Any = None) -> UserError:
        return UserError(message, self.src, yamlio.line_of(where, key) if where is not None else None)

    def mapping(self, value: Any, what: str, where: Any = None, key: Any = None) -> dict:
        if not isinstance(value, dict):
            raise self.error(f"{what} must be a mapping (key: value), got {_kind(value)}", where, key)
        return value

    def number(self, value: Any, what: str, bound: Bound, where: Any = None, key: Any = None) -> float:
        """A real number within ``bound`` (a string, a bool, NaN or infinity is not one)."""
        try:
            return bound.check(value, what)
        except ValueError as err:
            raise self.error(str(err), where, key) from None

    def pair(self, value: Any, what: str, bound: Bound, where: Any, key: Any) -> tuple[float, float]:
        """``[lo, hi]``: two numbers within ``bound``, lo below hi."""
        if not isinstance(value, list) or len(value) != 2:
            raise self.error(f"{what} must be [low, high] (two numbers), got {_short(value)}", where, key)
        lo, hi = (self.number(x, what, bound, where, key) for x in value)
        if not lo < hi:
            raise self.error(f"{what} [{lo:g}, {hi:g}] is empty or reversed; expected [low, high] with low < high",
                             where, key)
        return lo, hi

    def motor(self, value: Any, what: str, where: Any, key: Any) -> int:
        """A signed motor id of joint_to_motor_map: 1..252, negative when inverted."""
        if isinstance(value, bool) or not isinstance(value, int) or not 0 < abs(value) <= MAX_MOTOR_ID:
            raise self.error(f"{what}: motor {_short(value)} must be a non-zero integer within "
                             f"±{MAX_MOTOR_ID} (negative = inverted)", where, key)
        return value


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    for kind, name in ((bool, "true/false"), (dict, "a mapping"), (list, "a list"), (str, "text"),
                       (int, "a number"), (float, "a number")):
        if isinstance(value, kind):
            return f"{name} {_short(value)}" if kind in (str, int, float, bool) else name
    return type(value).__name__


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def read_model(model_dir: str | Path, hardware_version: int | None = None) -> OrcaModel:
    """Read ``config.yaml`` of an ORCA model directory: every value checked (type, finite, range),
    each problem one ``FILE:LINE`` error."""
    path = Path(model_dir) / "config.yaml"
    if not path.is_file():
        raise UserError(f"{model_dir}: no config.yaml; expected an ORCA model directory "
                        f"(orca_core/models/v2/orcahand-right/)")
    f = _File(str(path))
    data = f.mapping(yamlio.load_file(f.src), "ORCA's config")

    def need(key: str) -> Any:
        if key not in data:
            raise f.error(f"missing {key}: an ORCA config.yaml has joint_ids, joint_to_motor_map and joint_roms")
        return data[key]

    joint_ids = need("joint_ids")
    if not isinstance(joint_ids, list) or not joint_ids:
        raise f.error(f"joint_ids must be a list of ORCA joint names, got {_short(joint_ids)}", data, "joint_ids")
    signed = dict(f.mapping(need("joint_to_motor_map"), "joint_to_motor_map", data, "joint_to_motor_map"))
    lines = {name: (data["joint_to_motor_map"], name) for name in signed}
    if "joint_to_motor_map_v21" in data:
        v21 = f.mapping(data["joint_to_motor_map_v21"], "joint_to_motor_map_v21", data, "joint_to_motor_map_v21")
        for name in v21:
            f.motor(v21[name], f"joint_to_motor_map_v21: joint {name}", v21, name)
        if hardware_version == 21:
            signed.update(v21)
            lines.update({name: (v21, name) for name in v21})
    roms = f.mapping(need("joint_roms"), "joint_roms", data, "joint_roms")
    side = data.get("type", "right")
    if side not in ("right", "left"):
        raise f.error(f"type: {_short(side)}; expected right or left", data, "type")
    joints = []
    seen_motors: dict[int, str] = {}
    seen_joints: set[str] = set()
    for index, name in enumerate(joint_ids):
        where = (joint_ids, index)
        if not isinstance(name, str):
            raise f.error(f"joint_ids: {_short(name)} is not a joint name; expected wrist or "
                          f"<finger>_<cmc|abd|mcp|pip|dip>", *where)
        try:
            channel = channel_of(name)
        except KeyError:
            raise f.error(f"joint {name!r} has no handctl name; expected wrist or <finger>_<cmc|abd|mcp|pip|dip>",
                          *where) from None
        if name in seen_joints:
            raise f.error(f"joint {name} is listed twice in joint_ids", *where)
        seen_joints.add(name)
        if name not in signed or name not in roms:
            raise f.error(f"joint {name} has no motor in joint_to_motor_map or no range in joint_roms", *where)
        motor = f.motor(signed[name], f"joint {name}", *lines[name])
        if abs(motor) in seen_motors:
            raise f.error(f"motor {abs(motor)} drives both {seen_motors[abs(motor)]} and {name}; ORCA maps one "
                          f"motor to one joint", *lines[name])
        seen_motors[abs(motor)] = name
        lo, hi = f.pair(roms[name], f"joint {name}: ROM", JOINT_DEG, roms, name)
        if hi - lo < MIN_RANGE_DEG:
            raise f.error(f"joint {name}: ROM [{lo:g}, {hi:g}] is narrower than {MIN_RANGE_DEG:g} degrees", roms, name)
        joints.append(OrcaJoint(name, channel, abs(motor), motor < 0, (lo, hi)))
    travel = _numbers(f, data, "joint_motor_travel_v21", TRAVEL_DEG)
    neutral = _numbers(f, data, "neutral_position", JOINT_DEG)
    model_name = Path(model_dir).resolve().name
    sequence = _sequence(data.get("calibration_sequence"), {j.name: j.channel for j in joints}, f)
    return OrcaModel(f.src, model_name, side, tuple(joints), travel, neutral, sequence)


def _numbers(f: _File, data: dict, key: str, bound: Bound) -> dict[str, float]:
    """An optional ``{joint: number}`` table of config.yaml, each number within ``bound``."""
    table = data.get(key)
    if table is None:
        return {}
    table = f.mapping(table, key, data, key)
    return {str(k): f.number(v, f"{key}: {k}", bound, table, k) for k, v in table.items()}


def _sequence(steps: Any, channels: dict[str, str], f: _File) -> tuple[tuple[str, ...], ...]:
    """ORCA's ``calibration_sequence`` (steps of ``joints: {joint: flex|extend}``) as groups of channels,
    each step's joint set once, in the order of first appearance (a group is flexed, then extended)."""
    if steps is None:
        return ()
    if not isinstance(steps, list):
        raise f.error("calibration_sequence must be a list of steps", steps)
    groups: list[tuple[str, ...]] = []
    for index, step in enumerate(steps):
        joints = step.get("joints") if isinstance(step, dict) else None
        if not isinstance(joints, dict) or not joints:
            raise f.error("calibration_sequence step without joints: {joint: flex|extend}", steps, index)
        unknown = [j for j in joints if j not in channels]
        if unknown:
            raise f.error(f"calibration_sequence names {_short(unknown[0])}, not a joint of joint_ids", joints,
                          unknown[0])
        group = tuple(channels[j] for j in joints)
        if set(group) not in [set(g) for g in groups]:
            groups.append(group)
    return tuple(groups)


ROM_FRAME_ANCHOR, ROM_FRAME_CENTERED = "anchor", "centered"     # orca-core's rom_frame values
# what `import orca` reads of each file; every other key is listed as ignored
CONFIG_KEYS = ("type", "joint_ids", "joint_to_motor_map", "joint_to_motor_map_v21", "joint_roms",
               "joint_motor_travel_v21", "calibration_sequence")
CALIBRATION_KEYS = ("motor_limits", "joint_to_motor_ratios", "joint_roms_measured", "rom_frame")


@dataclass(frozen=True)
class OrcaCalibration:
    """ORCA's ``calibration.yaml``: per motor ``(lo_rad, hi_rad, ratio)`` and the line it is on; per
    joint the ROM its encoders measured (``joint_roms_measured``) and how that is laid on the
    config's ROM (``rom_frame``: anchor or centered); the file's keys."""

    source: str
    motors: dict[int, tuple[float, float, float]]
    lines: dict[int, int | None]
    roms_measured: dict[str, tuple[float, float]] = field(default_factory=dict)
    rom_frame: str = ROM_FRAME_ANCHOR
    keys: tuple[str, ...] = ()

    def map_rom(self, joint: str, rom: tuple[float, float]) -> tuple[float, float]:
        """The ROM orca-core's joint ↔ motor map uses for ``joint`` (its ``effective_joint_roms_dict``):
        the config's, or the measured one (anchor), or the config's widened or narrowed by half the
        difference at each end (centered)."""
        measured = self.roms_measured.get(joint)
        if measured is None:
            return rom
        if self.rom_frame == ROM_FRAME_CENTERED:
            half = ((measured[1] - measured[0]) - (rom[1] - rom[0])) / 2.0
            return rom[0] - half, rom[1] + half
        return measured


def read_calibration(model_dir: str | Path) -> OrcaCalibration | None:
    """``calibration.yaml`` beside config.yaml (None if absent): ``{motor: (lo_rad, hi_rad, ratio)}``.
    Every value is checked (a number, finite, limits in order and within any servo's ticks, a ratio
    within ``bounds.RATIO_RAD_PER_DEG``); how they fit the joints and servos is ``build``'s check."""
    path = Path(model_dir) / "calibration.yaml"
    if not path.is_file():
        return None
    f = _File(str(path))
    data = yamlio.load_file(f.src)
    if not isinstance(data, dict) or "motor_limits" not in data or "joint_to_motor_ratios" not in data:
        raise f.error("expected ORCA's calibration with motor_limits and joint_to_motor_ratios")
    limits = f.mapping(data["motor_limits"], "motor_limits", data, "motor_limits")
    ratios = f.mapping(data["joint_to_motor_ratios"], "joint_to_motor_ratios", data, "joint_to_motor_ratios")
    out = {}
    for motor, pair in limits.items():
        if isinstance(motor, bool) or not isinstance(motor, int):
            raise f.error(f"motor_limits: {_short(motor)} is not a motor id (an integer)", limits, motor)
        if isinstance(pair, list) and len(pair) == 2 and None in pair:
            raise f.error(f"motor {motor}: limits {pair!r} are not calibrated; run ORCA's calibration, or "
                          f"delete calibration.yaml for a nominal one", limits, motor)
        lo, hi = f.pair(pair, f"motor {motor}: limits (rad)", LIMIT_RAD, limits, motor)
        if motor not in ratios or ratios[motor] is None:
            raise f.error(f"motor {motor}: ratio {_short(ratios.get(motor))} is not calibrated", ratios, motor)
        ratio = f.number(ratios[motor], f"motor {motor}: ratio", RATIO_RAD_PER_DEG, ratios, motor)
        out[motor] = (lo, hi, ratio)
    roms: dict[str, tuple[float, float]] = {}
    raw = data.get("joint_roms_measured") or {}
    measured = f.mapping(raw, "joint_roms_measured", data, "joint_roms_measured")
    for joint, pair in measured.items():
        lo, hi = f.pair(pair, f"joint_roms_measured: joint {_short(joint)}", JOINT_DEG, measured, joint)
        if hi - lo < MIN_RANGE_DEG:
            raise f.error(f"joint_roms_measured: joint {joint}: [{lo:g}, {hi:g}] is narrower than "
                          f"{MIN_RANGE_DEG:g} degrees", measured, joint)
        roms[str(joint)] = (lo, hi)
    frame = data.get("rom_frame", ROM_FRAME_ANCHOR)
    if frame not in (ROM_FRAME_ANCHOR, ROM_FRAME_CENTERED):   # orca-core falls back to anchor
        frame = ROM_FRAME_ANCHOR
    return OrcaCalibration(f.src, out, {m: yamlio.line_of(limits, m) for m in out}, roms, str(frame),
                           tuple(str(k) for k in data))


def goal_range(model: str) -> tuple[int, int]:
    """The ticks a servo model's Goal Position takes in any of its position modes: a Dynamixel X with
    an extended position mode ±1,048,575 (``bounds.SERVO_TICKS``), else its position mode's range
    (``controller/data/*.yaml``)."""
    m = default_registry().model(model)
    if m.table.operating_modes.get(OperatingMode.EXTENDED_POSITION) is not None:
        return int(SERVO_TICKS.lo), int(SERVO_TICKS.hi)
    return m.info.position_range


def check_limits(joint: OrcaJoint, lo_rad: float, hi_rad: float, ratio: float, model: str,
                 src: str, line: int | None = None) -> None:
    """One motor's limits against its servo and its joint: within the ticks the servo takes, at most
    ``bounds.TRAVEL_TURNS`` apart, a ratio within ``bounds.RATIO_RAD_PER_DEG``, and ratio × the
    joint's ROM spanning the limits (ORCA sets ratio = (hi − lo) / (rom_hi − rom_lo)), so that the
    clamp to them bounds the joint's travel. UserError naming ``src`` otherwise."""
    where = f"motor {joint.motor} ({joint.name})"
    lo_t, hi_t = ticks_within(lo_rad, hi_rad, POS_SCALE)
    g_lo, g_hi = goal_range(model)
    if not g_lo <= lo_t < hi_t <= g_hi:
        raise UserError(f"{where}: limits [{lo_rad:g}, {hi_rad:g}] rad are ticks {lo_t}..{hi_t}, beyond what its "
                        f"{model} takes ({g_lo}..{g_hi}); expected the limits ORCA's calibration measured", src, line)
    turns = (hi_rad - lo_rad) / (2.0 * math.pi)
    if not TRAVEL_TURNS.contains(turns):
        raise UserError(f"{where}: limits [{lo_rad:g}, {hi_rad:g}] rad are {turns:.3g} turns apart; expected at "
                        f"most {TRAVEL_TURNS.hi:g} turns between a joint's hard stops", src, line)
    if not RATIO_RAD_PER_DEG.contains(ratio):
        raise UserError(f"{where}: ratio {ratio:.4g} rad/deg over the ROM [{joint.rom[0]:g}, {joint.rom[1]:g}] deg "
                        f"is out of range (expected {RATIO_RAD_PER_DEG.expected()})", src, line)
    span = (joint.rom[1] - joint.rom[0]) * ratio
    if abs(span - (hi_rad - lo_rad)) > ROM_SPAN_TOLERANCE * (hi_rad - lo_rad) + POS_SCALE:
        raise UserError(f"{where}: limits [{lo_rad:g}, {hi_rad:g}] rad span {hi_rad - lo_rad:.4g} rad, but ratio "
                        f"{ratio:g} rad/deg over the ROM [{joint.rom[0]:g}, {joint.rom[1]:g}] deg spans "
                        f"{span:.4g} rad; expected ORCA's calibration (ratio = (hi - lo) / (rom_hi - rom_lo))",
                        src, line)


def build(model: OrcaModel, measured: OrcaCalibration | None,
          calibration_name: str) -> tuple[dict[str, Any], Calibration, dict[int, str]]:
    """The hand config (plain data), its calibration and a comment per servo; every motor's limits
    checked against its servo and its joint first (``check_limits``)."""
    fingers: dict[str, dict[str, Any]] = {}
    for j in model.joints:
        finger, joint = j.channel.split(".")
        entry: dict[str, Any] = {"kind": "linear", "min_deg": j.rom[0], "max_deg": j.rom[1],
                                 "max_speed_dps": NOMINAL_SPEED_DPS}
        fingers.setdefault(finger, {"joints": {}})["joints"][joint] = entry
    servos = [{"id": j.motor, "channel": j.channel, "transmission": "linear", "inverted": j.inverted,
               "model": _model_of(j)}
              | ({"travel_deg": model.travel_deg[j.name]} if j.name in model.travel_deg else {})
              for j in sorted(model.joints, key=lambda j: j.motor)]
    config: dict[str, Any] = {
        "name": f"orca-{model.name}",
        "description": f"ORCA hand imported from {model.source} by handctl import orca",
        "side": model.side,
        "fingers": fingers,
        "servos": {"defaults": {"rounding": "toward_zero"}, "list": servos},
        "bus": {"protocol": "dynamixel", "baud": 1000000, "rate_hz": 100, "feedback_every": 1,
                "return_delay_us": ORCA_RETURN_DELAY_US},
        "calibration": calibration_name,
    }
    if model.sequence:
        config["calibration_sequence"] = [list(g) for g in model.sequence]
    cals: dict[int, ServoCalibration] = {}
    comments: dict[int, str] = {}
    for j in model.joints:
        if measured is not None:
            if j.motor not in measured.motors:
                raise UserError(f"no limits for motor {j.motor} ({j.name}); expected an entry for every motor of "
                                f"joint_to_motor_map", measured.source)
            lo_rad, hi_rad, ratio = measured.motors[j.motor]
            rom = measured.map_rom(j.name, j.rom)
            check_limits(replace(j, rom=rom), lo_rad, hi_rad, ratio, _model_of(j), measured.source,
                         measured.lines.get(j.motor))
            cals[j.motor] = _measured_entry(lo_rad, hi_rad, ratio, j, rom)
            comments[j.motor] = f"{j.channel} (ORCA {j.name}{', inverted' if j.inverted else ''}" \
                                f"{', measured ROM' if rom != j.rom else ''})"
            continue
        else:
            span = j.rom[1] - j.rom[0]
            travel = model.travel_deg.get(j.name)
            ratio = math.radians(travel) / span if travel else MOCK_RATIO
            lo_rad, hi_rad = 0.0, round(span * ratio / POS_SCALE) * POS_SCALE
            check_limits(j, lo_rad, hi_rad, ratio, _model_of(j), model.source)
        cals[j.motor] = linear_entry(lo_rad, hi_rad, ratio, j.rom, j.inverted, POS_SCALE)
        comments[j.motor] = f"{j.channel} (ORCA {j.name}{', inverted' if j.inverted else ''})"
    method = "auto" if measured is not None else "nominal"
    return config, Calibration(cals, method, config["name"]), comments


def _measured_entry(lo_rad: float, hi_rad: float, ratio: float, j: OrcaJoint,
                    rom: tuple[float, float]) -> ServoCalibration:
    """A calibrated motor's entry when orca-core maps it over ``rom`` (its effective ROM), not the
    joint's config ROM: the same ticks and ratio, ``zero_ticks`` where orca-core puts 0°, and
    ``min_rad`` moved so that handctl's ``min_rad + (θ − rom_lo)·ratio`` over the config ROM is
    orca-core's ``lo + (θ − m_lo)·ratio`` (inverted: ``(m_hi − θ)``, ``(rom_hi − θ)``)."""
    entry = linear_entry(lo_rad, hi_rad, ratio, rom, j.inverted, POS_SCALE)
    if rom == j.rom:
        return entry
    shift = (rom[1] - j.rom[1]) if j.inverted else (j.rom[0] - rom[0])
    return replace(entry, min_rad=lo_rad + shift * ratio)


def key_lines(model_dir: str | Path, measured: OrcaCalibration | None) -> list[str]:
    """One line of the keys ``import orca`` carries over, one of those it ignores (config.yaml and
    calibration.yaml)."""
    data = yamlio.load_file(str(Path(model_dir) / "config.yaml"))
    config_keys = [str(k) for k in data] if isinstance(data, dict) else []
    cal_keys = list(measured.keys) if measured is not None else []
    used = [k for k in config_keys if k in CONFIG_KEYS] + [f"calibration.yaml {k}" for k in cal_keys
                                                             if k in CALIBRATION_KEYS]
    ignored = [k for k in config_keys if k not in CONFIG_KEYS] + [f"calibration.yaml {k}" for k in cal_keys
                                                                    if k not in CALIBRATION_KEYS]
    return [f"carried over: {', '.join(used) or 'nothing'}",
            f"ignored: {', '.join(ignored) or 'nothing'}"]


def _model_of(j: OrcaJoint) -> str:
    return WRIST_MODEL if j.channel == "wrist.flex" else FINGER_MODEL


SECTION_NOTES = {
    "fingers": "Joints in ORCA's order, each linear (u in [0, 1] <-> its ROM, u0 at 0 deg; docs/hands.md),\n"
               "ranges = ORCA's joint_roms. max_speed_dps is nominal (ORCA sets none).",
    "servos": "One 1:1 servo per joint (ORCA's signed joint_to_motor_map: negative = inverted), ORCA's\n"
              "arithmetic: rad = lo + (theta - rom_lo)*ratio (inverted: rom_hi - theta), ticks truncated.\n"
              "travel_deg: ORCA's joint_motor_travel_v21 (motor degrees between the joint's hard stops).",
    "calibration": "Motor limits and ratios, kept apart (ORCA's calibration.yaml, converted).",
    "bus": "return_delay_us: orca-core's DYNAMIXEL_RETURN_DELAY_TIME_US (20 us, validated on assembled\n"
           "hands; 0 is not yet proven safe against transceiver turnaround, its constants say).",
    "calibration_sequence": "ORCA's calibration_sequence: `handctl calibrate` drives each group to its flex stops,\n"
                            "then its extend stops, together (docs/hands.md).",
}


def _check_output(config_text: str, cal_text: str, out: Path, cal_path: Path, src: str) -> None:
    """The hand config and calibration about to be written, read back as ``play`` reads them: what
    the checks above let through must load (else nothing is written)."""
    from controller.model.hand import loads_hand
    from controller.transmission.calibration_file import parse_calibration
    from controller.transmission.mapping import TendonMapping

    try:
        hand = loads_hand(config_text, str(out))
        specs = hand.config.servos
        cal = parse_calibration(yamlio.loads(cal_text, str(cal_path)), str(cal_path), [s.id for s in specs])
        TendonMapping(specs, cal, hand.channels)
    except UserError as err:
        raise UserError(f"the hand config made from it would not load ({err}); nothing was written", src) from None


def import_orca(model_dir: str | Path, out: str | Path, hardware_version: int | None = None,
                force: bool = False) -> list[str]:
    """Write ``out`` and its calibration beside it (existing files only with ``force``); lines to tell the user."""
    model = read_model(model_dir, hardware_version)
    measured = read_calibration(model_dir)
    out = Path(out)
    cal_path = out.with_name(out.stem + ".calibration.yaml")
    config, cal, comments = build(model, measured, cal_path.name)
    header = (f"handctl hand config imported from the ORCA model {model.source}\n"
              f"by `handctl import orca` (docs/hands.md). Edit freely; re-import to start over.")
    if measured is not None:
        cal_header = (f"Calibration of {out.name} from {Path(model_dir) / 'calibration.yaml'}:\n"
                      f"min_rad and ratio_rad_per_deg are ORCA's own numbers; ticks = rad * 4096 / 2pi.")
    else:
        cal_header = (f"Calibration of {out.name}: NOMINAL, not measured on any hand (the ORCA model has no\n"
                      f"calibration.yaml): limits from tick 0 over the v2.1 motor travel (else ORCA's mock\n"
                      f"0.007 rad/deg), ratio = travel / ROM. Calibrate before trusting positions.")
    config_text = dump(config, header, SECTION_NOTES)
    cal_text = format_calibration(cal, comments, cal_header)
    _check_output(config_text, cal_text, out, cal_path, model.source)
    for path in (out, cal_path):
        check_destination(path, Overwrite.REFUSE, force, "--out")
    try:
        write_text(out, config_text, Overwrite.REFUSE, force, "--out")
        write_text(cal_path, cal_text, Overwrite.REFUSE, force, "--out")
    except OSError as err:
        raise UserError(f"cannot write {err.filename or out}: {err.strerror}") from None
    lines = [f"wrote {out} ({len(model.joints)} joints, {len(model.joints)} servos, side {model.side}) and {cal_path}"]
    lines += key_lines(model_dir, measured)
    if measured is None:
        lines.append(f"no calibration.yaml in {model_dir}: {cal_path.name} is nominal; every play will say so "
                     f"until the hand is calibrated")
    return lines
