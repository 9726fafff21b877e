"""A hand config's model sections → a validated ``HandModel``: channels, kinematics, constraints.

The hand config is read by controller/config/ (``HandConfig``); this module builds the model from
its ``fingers:`` and ``couplings:`` sections — the kinematics (u ↔ θ: the chord model for tendon
joints, controller/model/kinematics.py; linear maps for the others, controller/model/linear.py),
the dip rules and the constraint set, which is refused at load if it is infeasible. The other
sections are built by their own parts from ``hand.config`` (the mapping from ``servos``, the bus
from ``bus``, the safety policy from ``safety``, teleop from ``retarget``).

The hand's **channels are its joints, in the config's order** (``HandModel.channels``); every array
is in that order. Every problem is a ``UserError`` ``FILE:LINE: what is wrong, what is expected``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller.config.couplings import Table
from controller.config.fingers import JOINT_RANK, FingerSpec, JointKind, JointSpec
from controller.config.handconfig import HandConfig, Side, load_hand_config, loads_hand_config, parse_hand_config
from controller.model.constraints import Constraints, CouplingSpec
from controller.model.kinematics import JointGeometry, Kinematics
from controller.model.linear import LinearGeometry, MixedKinematics, make_kinematics
from controller.model.pwlinear import PiecewiseLinear

__all__ = ["FingerSpec", "HandModel", "JointKind", "JointSpec", "Rule", "Side", "default_hand_path", "load_hand",
           "loads_hand", "model_of", "parse_hand"]


@dataclass(frozen=True)
class Rule:
    """θ_joint = k · θ_of (channel indices). ``always``: a passive joint; else only when unwritten."""

    joint: int
    of: int
    k: float
    always: bool


@dataclass(frozen=True)
class HandModel:
    """A validated hand: its channels, geometry, kinematics, constraints; arrays in channel order."""

    source: str
    name: str
    description: str
    fingers: dict[str, FingerSpec]
    joints: dict[str, JointSpec]
    kinematics: Kinematics | MixedKinematics
    constraints: Constraints
    config: HandConfig = field(repr=False)
    u0: np.ndarray = field(repr=False)
    theta_min_deg: np.ndarray = field(repr=False)
    theta_max_deg: np.ndarray = field(repr=False)
    max_speed_dps: np.ndarray = field(repr=False)
    channels: tuple[str, ...] = ()
    channel_index: dict[str, int] = field(default_factory=dict, repr=False)
    rules: tuple[Rule, ...] = ()
    side: Side = Side.RIGHT

    def kind(self, channel: str) -> JointKind:
        return self.joints[channel].kind

    @property
    def actuated(self) -> tuple[str, ...]:
        """Channels a motion can drive (every joint but the passive ones)."""
        return tuple(c for c in self.channels if self.joints[c].kind is not JointKind.PASSIVE)

    def finger_joints(self, finger: str) -> tuple[str, ...]:
        """The joint names of a finger in this hand, proximal to distal (empty if it has none)."""
        spec = self.fingers.get(finger)
        if spec is None:
            return ()
        return tuple(sorted((j.joint for j in spec.joints), key=lambda n: JOINT_RANK[n]))


def default_hand_path() -> Path:
    """configs/hand.yaml of this checkout (the package sits next to configs/)."""
    return Path(__file__).resolve().parents[2] / "configs" / "hand.yaml"


def load_hand(path: str | os.PathLike[str] | None = None) -> HandModel:
    """Load and validate a hand config (default: ``default_hand_path()``)."""
    return model_of(load_hand_config(path if path is not None else default_hand_path()))


def loads_hand(text: str, source: str = "<string>") -> HandModel:
    """Parse a hand config from YAML text (tests, generated configs)."""
    return model_of(loads_hand_config(text, source))


def parse_hand(data: Any, source: str) -> HandModel:
    """Validate a loaded YAML document as a hand config and build the model."""
    return model_of(parse_hand_config(data, source))


def model_of(config: HandConfig) -> HandModel:
    """The model of a hand config: its name, side, joints and couplings."""
    source = config.source
    name, description, side = config.name, config.description, config.side
    fingers = dict(config.fingers)
    joints = dict(config.joints)
    channels = tuple(joints)
    index = {c: i for i, c in enumerate(channels)}
    rules = tuple(Rule(index[c], index[j.follows[0]], j.follows[1], j.kind is JointKind.PASSIVE)
                  for c, j in joints.items() if j.follows is not None)
    couplings = [CouplingSpec(c.joint, c.by, _table(c.lo), _table(c.hi), c.mode, c.name, c.line)
                 for c in config.couplings]
    geometry: list[JointGeometry | LinearGeometry] = []
    for c in channels:
        j = joints[c]
        if j.kind is JointKind.TENDON:
            geometry.append(JointGeometry(j.a_mm, j.b_mm, j.u0, j.min_deg, j.max_deg))
        else:
            geometry.append(LinearGeometry(j.u0, j.neutral_deg, j.min_deg, j.max_deg))
    kin = make_kinematics(geometry)
    cons = Constraints([joints[c].min_deg for c in channels], [joints[c].max_deg for c in channels],
                       couplings, source=source, channels=channels)

    def frozen(values: list[float]) -> np.ndarray:
        arr = np.array(values, dtype=float)
        arr.setflags(write=False)
        return arr

    return HandModel(
        source=source, name=name, description=description, fingers=fingers, joints=joints,
        kinematics=kin, constraints=cons, config=config,
        u0=frozen([joints[c].u0 for c in channels]),
        theta_min_deg=frozen([joints[c].min_deg for c in channels]),
        theta_max_deg=frozen([joints[c].max_deg for c in channels]),
        max_speed_dps=frozen([joints[c].max_speed_dps for c in channels]),
        channels=channels, channel_index=index, rules=rules, side=side,
    )


def _table(table: Table | None) -> PiecewiseLinear | None:
    return PiecewiseLinear(table.xs, table.ys) if table is not None else None
