"""The hand config as firmware_sim.mjcf's plain description, built from the controller's own objects.

`handctl export mjcf`, `view` and `render --video` use it. The MJCF text itself comes from
firmware_sim.mjcf (one generator for the controller and the emulator's MuJoCo plant; firmware_sim
never imports the controller, the controller may use this one module of it). The plant's physics
constants (tendon stiffness, preload, spring gain) are the emulator's defaults: a config the
controller accepts has no `sim:` section to change them.
"""
from __future__ import annotations

import math
from typing import Any

from controller.bus.tables import default_registry
from controller.errors import UserError
from controller.model.hand import JointKind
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
    nominal_bones,
    parse_object,
    servo_desc,
)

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
