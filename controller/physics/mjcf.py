"""The hand as a MuJoCo model: the controller's one door to firmware_sim's MJCF generator.

`handctl export mjcf`, `view` and `render --video` use it. The hand config, servos and calibration
become firmware_sim.mjcf's plain description (`describe_setup`, `describe_hand`) and its text comes
from `firmware_sim.mjcf.build_mjcf` (one generator for the exported model and the emulator's MuJoCo
plant; firmware_sim never imports the controller). The plant's physics constants (tendon stiffness,
preload, spring gain) are the emulator's defaults: a config the controller accepts has no `sim:`
section to change them.

What only the exported model has (`export_mjcf`): every joint is damped so that the largest torque
it can feel moves it at most at its configured `max_speed_dps` (a servo's speed-torque line: the
emulator's servos limit their own speed, a MuJoCo user's position actuator does not).
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from controller.bus.tables import default_registry
from controller.errors import UserError
from controller.model.hand import JointKind
from controller.names import mjcf_name
from controller.play.config import PlaySetup
from firmware_sim.hand import DEFAULTS, link_arms_mm, link_ratio
from firmware_sim.mjcf import (
    WRIST,
    FingerDesc,
    HandDesc,
    JointDesc,
    ObjectDesc,
    ServoDesc,
    Side,
    build_mjcf,
    joint_springs,
    nominal_bones,
    parse_object,
    servo_desc,
)

__all__ = ["HandDesc", "ObjectDesc", "Side", "build_mjcf", "check_loads", "describe_hand", "describe_setup",
           "export_mjcf", "hand_channels", "hand_side", "parse_objects", "speed_damping"]

DEG = math.pi / 180.0


def parse_objects(specs: list[str]) -> list[ObjectDesc]:
    """The `--object` flags, each `cylinder:radius=...,pos=x,y,z` (also sphere, box); one line when bad."""
    objects = []
    for spec in specs:
        try:
            objects.append(parse_object(spec))
        except ValueError as err:
            raise UserError(f"--object: {err}") from None
    return objects


def hand_side(setup: PlaySetup, given: str | None) -> Side:
    """--side, else the config's `side:` (when the hand model has one), else right."""
    if given is not None:
        return Side(given)
    side = getattr(setup.hand, "side", None)
    return Side(getattr(side, "value", side)) if side is not None else Side.RIGHT


def describe_setup(setup: PlaySetup, side: Side = Side.RIGHT, gravity: bool = False) -> HandDesc:
    """Fingers, joints and servos of a loaded hand, in config order."""
    registry = default_registry()
    servos = []
    for spec in setup.specs:
        cal = setup.calibration.servos[spec.id]
        stall = registry.model(spec.model).info.stall_torque_nm or 0.0
        two_way = len(spec.routing) == 1 and spec.transmission.value == "linear"   # as the emulator's 1:1 link
        servos.append(servo_desc(spec.id, spec.channel, _arms_mm(setup, spec, cal), spec.pulley_radius_mm,
                                 spec.direction, spec.ticks_per_rev, cal.zero_ticks, cal.min_ticks, cal.max_ticks,
                                 stall, DEFAULTS["linear_stiffness_n_per_mm"] if two_way else None))
    return describe_hand(setup.hand, tuple(servos), side, gravity)


def _arms_mm(setup: PlaySetup, spec: Any, cal: Any) -> list[tuple[str, float]]:
    """A tendon servo's moment arms (mm/rad) as the config routes it; a linear or coupled servo as the
    emulator simulates it (firmware_sim/hand.py): a tendon on its spool whose arms turn the first joint
    1/ratio rad per motor rad, spread over the joints by their weights."""
    from controller.transmission.mapping import Transmission

    if spec.transmission is Transmission.TENDON:
        return list(spec.routing)
    j = setup.hand.joints[spec.channel]
    ratio = link_ratio(j.max_deg - j.min_deg, len(spec.routing) == 1, spec.travel_deg, cal.ratio_rad_per_deg,
                       cal.max_ticks - cal.min_ticks, spec.ticks_per_rev)
    return list(link_arms_mm(spec.pulley_radius_mm, dict(spec.routing), spec.channel, ratio).items())


def describe_hand(hand: Any, servos: tuple[ServoDesc, ...] = (), side: Side = Side.RIGHT,
                  gravity: bool = False) -> HandDesc:
    """The hand's bodies and joints (a hand model, controller.model.hand.HandModel) with the given
    servos; without servos a kinematic model (views and renders of a hand that has none)."""
    fingers = []
    for finger in hand.fingers.values():
        tendon_finger = finger.name != WRIST and finger.length_mm > 0   # else linear joints, a wrist (ORCA, HopeJr)
        joints = tuple(JointDesc(j.channel, j.min_deg * DEG, j.max_deg * DEG, None, j.follows)
                       if j.kind is JointKind.PASSIVE else
                       JointDesc(j.channel, j.min_deg * DEG, j.max_deg * DEG,
                                 (j.a_mm / 1000.0, j.b_mm / 1000.0) if tendon_finger else None)
                       for j in finger.joints)
        if tendon_finger:
            bones = tuple(b / 1000.0 for b in finger.bones_mm)
        else:
            bones = nominal_bones(finger.name, [j.channel.split(".", 1)[1] for j in finger.joints])
        fingers.append(FingerDesc(finger.name, bones, joints))
    return HandDesc(hand.name, tuple(fingers), servos, DEFAULTS["tendon_stiffness_n_per_mm"] * 1000.0,
                    DEFAULTS["tendon_preload_n"], DEFAULTS["spring_gain"], side, gravity)


def hand_channels(hand: Any) -> tuple[str, ...]:
    """The hand's channels in the order motions and renders use (``hand.channels`` once hands carry
    their own joints, CHANNELS before)."""
    from controller.names import CHANNELS

    return tuple(getattr(hand, "channels", ()) or CHANNELS)


def speed_damping(desc: HandDesc, max_speed_rad_s: Mapping[str, float]) -> dict[str, float]:
    """Per joint the damping d (N·m·s/rad) at which its largest torque moves it at most at its max
    speed: d = τ_max / ω_max, τ_max = every servo crossing it at its stall force (arm · F) plus its
    extension spring at the far end of its range. A joint at rest under a bounded torque never
    exceeds τ_max / d; the statics (where the joint settles) do not change."""
    springs = joint_springs(desc)
    torque = {j.channel: 0.0 for j in desc.joints()}
    for s in desc.servos:
        for ch, arm in s.arms_m:
            torque[ch] += abs(arm) * s.force_max_n
    out = {}
    for j in desc.joints():
        spring = springs[j.channel]
        reach = max(abs(j.lo_rad - spring.springref), abs(j.hi_rad - spring.springref))
        out[j.channel] = (torque[j.channel] + spring.k_nm_per_rad * reach) / max_speed_rad_s[j.channel]
    return out


_JOINT = re.compile(r'^(\s*<joint name="(?P<name>[^"]+)" [^>]*?damping=")(?P<d>[^"]+)(")', re.MULTILINE)


def _with_damping(xml: str, damping: Mapping[str, float]) -> str:
    """The model with each named joint's damping raised to at least `damping[channel]`."""
    by_name = {mjcf_name(ch): d for ch, d in damping.items()}
    seen: set[str] = set()

    def raise_damping(m: re.Match[str]) -> str:
        name = m.group("name")
        if name not in by_name:
            return m.group(0)
        seen.add(name)
        value = max(float(m.group("d")), by_name[name])
        return f"{m.group(1)}{value:.9g}{m.group(4)}"

    out = _JOINT.sub(raise_damping, xml)
    if seen != set(by_name):
        raise RuntimeError(f"internal error: joints {sorted(set(by_name) - seen)} not found in the generated model")
    return out


def export_mjcf(setup: PlaySetup, side: Side = Side.RIGHT, gravity: bool = False,
                objects: Sequence[ObjectDesc] = ()) -> tuple[str, HandDesc]:
    """`handctl export mjcf`: the model of a loaded hand with its servos, every joint limited to its
    configured speed (`speed_damping`); the text and the description it was built from."""
    desc = describe_setup(setup, side, gravity)
    speeds = {c: setup.hand.joints[c].max_speed_dps * DEG for c in (j.channel for j in desc.joints())}
    return _with_damping(build_mjcf(desc, objects), speed_damping(desc, speeds)), desc


def check_loads(xml: str) -> str:
    """Compile the model and take one step when MuJoCo is installed (the [sim] extra): MuJoCo's
    version, or '' when it is not installed; UserError if MuJoCo warns."""
    try:
        import mujoco
    except ImportError:
        return ""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    warned = [w.number for w in data.warning]
    if any(warned):
        raise UserError(f"internal error: the generated model raises MuJoCo warnings {warned}")
    return str(mujoco.__version__)
