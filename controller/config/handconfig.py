"""``HandConfig``: a hand config file (configs/hand.yaml and variants), read once.

The file is loaded and its top-level keys checked when it is read; each section is read into its
frozen, typed form the first time it is asked for, and kept. So a command that does not need a
section is not stopped by it (a hand without ``servos:`` can be rendered, not played), and no section
is ever read twice or by two rules. Every problem is a ``UserError`` ``FILE:LINE: what is wrong,
what is expected``.

The sections (docs/model.md, docs/hands.md, docs/play.md, docs/teleop.md):

* ``name``, ``description``, ``side``; ``fingers`` (each finger's geometry and joints; the joints
  in the config's order are the hand's channels) and ``couplings`` — what the hand model is built of;
* ``servos`` (what each servo drives; ``wiring``: just their ids and models), ``bus``, ``safety``,
  ``calibration`` (the calibration file's path) and ``calibration_sequence`` — what play and
  calibrate add;
* ``retarget`` — teleop's.
"""
from __future__ import annotations

import enum
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from controller.config.bus import BusSection, parse_bus
from controller.config.calibration import CalibrationGroup, calibration_path, parse_calibration_sequence
from controller.config.couplings import Coupling, parse_couplings
from controller.config.fingers import Fingers, FingerSpec, JointSpec, parse_fingers
from controller.config.retarget import RetargetSection, parse_retarget_section
from controller.config.safety import SafetyConfig, parse_safety
from controller.config.servos import ServoSpec, Wiring, parse_servos, parse_wiring
from controller.formats.fields import Fields
from controller.formats.yamlio import LineDict, load_file, loads

SECTIONS = ("name", "description", "side", "fingers", "couplings", "servos", "bus", "calibration",
            "calibration_sequence", "safety", "retarget")


class Side(enum.Enum):
    RIGHT = "right"
    LEFT = "left"


@dataclass(frozen=True, eq=False)
class HandConfig:
    """One hand config: ``source`` (the path it was read from) and its sections (module docstring)."""

    source: str
    document: LineDict = field(repr=False)   # the file's data with its lines: only for tools that write
                                             # the file back changed (``handctl mirror``); readers use a section

    @cached_property
    def _top(self) -> Fields:
        return Fields(self.document, self.source, "hand config")

    @cached_property
    def name(self) -> str:
        return self._top.string("name", default=Path(self.source).stem)

    @cached_property
    def description(self) -> str:
        return self._top.string("description", default="")

    @cached_property
    def side(self) -> Side:
        return Side(self._top.string("side", default="right", choices=tuple(s.value for s in Side)))

    @cached_property
    def _fingers(self) -> Fingers:
        return parse_fingers(self.document, self.source)

    @property
    def fingers(self) -> Mapping[str, FingerSpec]:
        """Each finger (and the wrist) by name."""
        return self._fingers.fingers

    @property
    def joints(self) -> Mapping[str, JointSpec]:
        """Every joint by channel, in the config's order (the hand's channels)."""
        return self._fingers.joints

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(self.joints)

    @cached_property
    def couplings(self) -> tuple[Coupling, ...]:
        return parse_couplings(self.document, self.source, self.channels)

    @property
    def has_servos(self) -> bool:
        """Whether the config has a ``servos:`` section (a hand without one renders but does not play)."""
        return "servos" in self.document

    @cached_property
    def servos(self) -> tuple[ServoSpec, ...]:
        """Every servo in the config's order; ``UserError`` for a hand without servos."""
        return parse_servos(self.document, self.source, self.joints)

    @cached_property
    def wiring(self) -> Wiring:
        """The servos' ids and models: what a bus needs (the joints are not read)."""
        return parse_wiring(self.document, self.source)

    @cached_property
    def bus(self) -> BusSection:
        return parse_bus(self.document, self.source)

    @cached_property
    def safety(self) -> SafetyConfig:
        return parse_safety(self.document, self.source, self.channels)

    @cached_property
    def calibration_file(self) -> Path:
        return calibration_path(self.document, self.source)

    @cached_property
    def calibration_sequence(self) -> tuple[CalibrationGroup, ...]:
        return parse_calibration_sequence(self.document, self.source, self.servos)

    @cached_property
    def retarget(self) -> RetargetSection:
        return parse_retarget_section(self.document, self.source)


def load_hand_config(path: str | os.PathLike[str]) -> HandConfig:
    """Read a hand config file."""
    source = os.fspath(path)
    return parse_hand_config(load_file(source), source)


def loads_hand_config(text: str, source: str = "<string>") -> HandConfig:
    """A hand config from YAML text (tests, generated configs)."""
    return parse_hand_config(loads(text, source), source)


def parse_hand_config(data: object, source: str) -> HandConfig:
    """A loaded YAML document as a hand config: a mapping of the known sections."""
    top = Fields(data, source, "hand config")
    top.reject_unknown(SECTIONS)
    return HandConfig(source, top.data)
