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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.errors import UserError
from controller.formats import yamlio
from controller.formats.safe_write import Overwrite, check_destination, write_text
from controller.hands.emit import dump
from controller.transmission.calibration_file import Calibration, ServoCalibration, format_calibration, linear_entry

TICKS_PER_REV = 4096
POS_SCALE = 2.0 * math.pi / TICKS_PER_REV          # ORCA's DEFAULT_POS_SCALE
MOCK_RATIO = 0.007                                 # orca-core MockOrcaHand: rad per joint degree
NOMINAL_SPEED_DPS = 300.0                          # ORCA has no joint speed limit; nominal
FINGER_MODEL = "XC330-T288"                        # orca-core constants: finger motors
WRIST_MODEL = "XC430-W240"                         # orca-core's XC430-T240BB wrist: model number 1080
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


def read_model(model_dir: str | Path, hardware_version: int | None = None) -> OrcaModel:
    """Read ``config.yaml`` of an ORCA model directory (``FILE:LINE`` errors)."""
    path = Path(model_dir) / "config.yaml"
    if not path.is_file():
        raise UserError(f"{model_dir}: no config.yaml; expected an ORCA model directory "
                        f"(orca_core/models/v2/orcahand-right/)")
    src = str(path)
    data = yamlio.load_file(src)
    if not isinstance(data, dict):
        raise UserError("expected ORCA's config (a mapping)", src)

    def need(key: str) -> Any:
        if key not in data:
            raise UserError(f"missing {key}: an ORCA config.yaml has joint_ids, joint_to_motor_map and "
                            f"joint_roms", src)
        return data[key]

    joint_ids = need("joint_ids")
    signed = dict(need("joint_to_motor_map"))
    if hardware_version == 21 and isinstance(data.get("joint_to_motor_map_v21"), dict):
        signed.update(data["joint_to_motor_map_v21"])
    roms = need("joint_roms")
    side = str(data.get("type", "right"))
    if side not in ("right", "left"):
        raise UserError(f"type: {side!r}; expected right or left", src, yamlio.line_of(data, "type"))
    joints = []
    seen_motors: dict[int, str] = {}
    for name in joint_ids:
        line = yamlio.line_of(data, "joint_ids")
        try:
            channel = channel_of(str(name))
        except KeyError:
            raise UserError(f"joint {name!r} has no handctl name; expected wrist or <finger>_<cmc|abd|mcp|pip|dip>",
                            src, line) from None
        if name not in signed or name not in roms:
            raise UserError(f"joint {name} has no motor in joint_to_motor_map or no range in joint_roms", src, line)
        motor = signed[name]
        if isinstance(motor, bool) or not isinstance(motor, int) or motor == 0:
            raise UserError(f"joint {name}: motor {motor!r} must be a non-zero integer (negative = inverted)", src,
                            yamlio.line_of(signed, name) if hasattr(signed, "line") else line)
        if abs(motor) in seen_motors:
            raise UserError(f"motor {abs(motor)} drives both {seen_motors[abs(motor)]} and {name}; ORCA maps one "
                            f"motor to one joint", src, line)
        seen_motors[abs(motor)] = name
        lo, hi = (float(x) for x in roms[name])
        if not lo < hi:
            raise UserError(f"joint {name}: ROM [{lo:g}, {hi:g}] is empty", src, yamlio.line_of(roms, name))
        joints.append(OrcaJoint(name, channel, abs(motor), motor < 0, (lo, hi)))
    travel = {str(k): float(v) for k, v in dict(data.get("joint_motor_travel_v21") or {}).items()}
    neutral = {str(k): float(v) for k, v in dict(data.get("neutral_position") or {}).items()}
    name = Path(model_dir).resolve().name
    sequence = _sequence(data.get("calibration_sequence"), {j.name: j.channel for j in joints}, src)
    return OrcaModel(src, name, side, tuple(joints), travel, neutral, sequence)


def _sequence(steps: Any, channels: dict[str, str], src: str) -> tuple[tuple[str, ...], ...]:
    """ORCA's ``calibration_sequence`` (steps of ``joints: {joint: flex|extend}``) as groups of channels,
    each step's joint set once, in the order of first appearance (a group is flexed, then extended)."""
    if steps is None:
        return ()
    if not isinstance(steps, list):
        raise UserError("calibration_sequence must be a list of steps", src, yamlio.line_of(steps, None))
    groups: list[tuple[str, ...]] = []
    for step in steps:
        joints = step.get("joints") if isinstance(step, dict) else None
        line = getattr(step, "line", None)
        if not isinstance(joints, dict) or not joints:
            raise UserError("calibration_sequence step without joints: {joint: flex|extend}", src, line)
        unknown = [j for j in joints if j not in channels]
        if unknown:
            raise UserError(f"calibration_sequence names {unknown[0]!r}, not a joint of joint_ids", src, line)
        group = tuple(channels[j] for j in joints)
        if set(group) not in [set(g) for g in groups]:
            groups.append(group)
    return tuple(groups)


def read_calibration(model_dir: str | Path) -> dict[int, tuple[float, float, float]] | None:
    """``{motor: (lo_rad, hi_rad, ratio)}`` from ``calibration.yaml`` beside config.yaml; None if absent."""
    path = Path(model_dir) / "calibration.yaml"
    if not path.is_file():
        return None
    src = str(path)
    data = yamlio.load_file(src)
    if not isinstance(data, dict) or "motor_limits" not in data or "joint_to_motor_ratios" not in data:
        raise UserError("expected ORCA's calibration with motor_limits and joint_to_motor_ratios", src)
    out = {}
    limits, ratios = data["motor_limits"], data["joint_to_motor_ratios"]
    for motor, pair in limits.items():
        line = yamlio.line_of(limits, motor)
        if not isinstance(pair, list) or len(pair) != 2 or None in pair:
            raise UserError(f"motor {motor}: limits {pair!r} are not calibrated; run ORCA's calibration, or "
                            f"delete calibration.yaml for a nominal one", src, line)
        ratio = ratios.get(motor)
        if not isinstance(ratio, (int, float)) or ratio == 0:
            raise UserError(f"motor {motor}: ratio {ratio!r} is not calibrated", src, yamlio.line_of(ratios, motor))
        out[int(motor)] = (float(pair[0]), float(pair[1]), float(ratio))
    return out


def build(model: OrcaModel, measured: dict[int, tuple[float, float, float]] | None,
          calibration_name: str) -> tuple[dict[str, Any], Calibration, dict[int, str]]:
    """The hand config (plain data), its calibration and a comment per servo."""
    fingers: dict[str, dict[str, Any]] = {}
    for j in model.joints:
        finger, joint = j.channel.split(".")
        entry: dict[str, Any] = {"kind": "linear", "min_deg": j.rom[0], "max_deg": j.rom[1],
                                 "max_speed_dps": NOMINAL_SPEED_DPS}
        fingers.setdefault(finger, {"joints": {}})["joints"][joint] = entry
    servos = [{"id": j.motor, "channel": j.channel, "transmission": "linear", "inverted": j.inverted,
               "model": WRIST_MODEL if j.channel == "wrist.flex" else FINGER_MODEL}
              | ({"travel_deg": model.travel_deg[j.name]} if j.name in model.travel_deg else {})
              for j in sorted(model.joints, key=lambda j: j.motor)]
    config: dict[str, Any] = {
        "name": f"orca-{model.name}",
        "description": f"ORCA hand imported from {model.source} by handctl import orca",
        "side": model.side,
        "fingers": fingers,
        "servos": {"defaults": {"rounding": "toward_zero"}, "list": servos},
        "bus": {"protocol": "dynamixel", "baud": 1000000, "rate_hz": 100, "feedback_every": 1},
        "calibration": calibration_name,
    }
    if model.sequence:
        config["calibration_sequence"] = [list(g) for g in model.sequence]
    cals: dict[int, ServoCalibration] = {}
    comments: dict[int, str] = {}
    for j in model.joints:
        if measured is not None:
            if j.motor not in measured:
                raise UserError(f"calibration.yaml has no limits for motor {j.motor} ({j.name})", model.source)
            lo_rad, hi_rad, ratio = measured[j.motor]
        else:
            span = j.rom[1] - j.rom[0]
            travel = model.travel_deg.get(j.name)
            ratio = math.radians(travel) / span if travel else MOCK_RATIO
            lo_rad, hi_rad = 0.0, round(span * ratio / POS_SCALE) * POS_SCALE
        cals[j.motor] = linear_entry(lo_rad, hi_rad, ratio, j.rom, j.inverted, POS_SCALE)
        comments[j.motor] = f"{j.channel} (ORCA {j.name}{', inverted' if j.inverted else ''})"
    method = "auto" if measured is not None else "nominal"
    return config, Calibration(cals, method, config["name"]), comments


SECTION_NOTES = {
    "fingers": "Joints in ORCA's order, each linear (u in [0, 1] <-> its ROM, u0 at 0 deg; docs/hands.md),\n"
               "ranges = ORCA's joint_roms. max_speed_dps is nominal (ORCA sets none).",
    "servos": "One 1:1 servo per joint (ORCA's signed joint_to_motor_map: negative = inverted), ORCA's\n"
              "arithmetic: rad = lo + (theta - rom_lo)*ratio (inverted: rom_hi - theta), ticks truncated.\n"
              "travel_deg: ORCA's joint_motor_travel_v21 (motor degrees between the joint's hard stops).",
    "calibration": "Motor limits and ratios, kept apart (ORCA's calibration.yaml, converted).",
    "calibration_sequence": "ORCA's calibration_sequence: `handctl calibrate` drives each group to its flex stops,\n"
                            "then its extend stops, together (docs/hands.md).",
}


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
    for path in (out, cal_path):
        check_destination(path, Overwrite.REFUSE, force, "--out")
    try:
        write_text(out, dump(config, header, SECTION_NOTES), Overwrite.REFUSE, force, "--out")
        if measured is not None:
            cal_header = (f"Calibration of {out.name} from {Path(model_dir) / 'calibration.yaml'}:\n"
                          f"min_rad and ratio_rad_per_deg are ORCA's own numbers; ticks = rad * 4096 / 2pi.")
        else:
            cal_header = (f"Calibration of {out.name}: NOMINAL, not measured on any hand (the ORCA model has no\n"
                          f"calibration.yaml): limits from tick 0 over the v2.1 motor travel (else ORCA's mock\n"
                          f"0.007 rad/deg), ratio = travel / ROM. Calibrate before trusting positions.")
        write_text(cal_path, format_calibration(cal, comments, cal_header), Overwrite.REFUSE, force, "--out")
    except OSError as err:
        raise UserError(f"cannot write {err.filename or out}: {err.strerror}") from None
    lines = [f"wrote {out} ({len(model.joints)} joints, {len(model.joints)} servos, side {model.side}) and {cal_path}"]
    if measured is None:
        lines.append(f"no calibration.yaml in {model_dir}: {cal_path.name} is nominal; every play will say so "
                     f"until the hand is calibrated")
    return lines
