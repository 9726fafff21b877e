"""The hand config's calibration keys: ``calibration:``, where the hand's calibration file is, and
``calibration_sequence:``, the order in which ``handctl calibrate`` drives 1:1 servos to their stops.

The calibration file itself (what one physical hand measured) is read by
controller/transmission/calibration_file.py; ORCA's routine by controller/calibration/linear.py.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.config.servos import ServoSpec, Transmission
from controller.errors import UserError
from controller.formats.fields import Fields
from controller.formats.yamlio import line_of


def calibration_path(document: Any, source: str) -> Path:
    """Where the ``calibration:`` key points (relative to the config file); without it
    ``NAME.calibration.yaml`` beside ``NAME.yaml``."""
    fields = Fields(document, source, "hand config")
    name = fields.string("calibration", default=None)
    if name is None:
        stem = Path(source)
        return stem.with_name(stem.stem + ".calibration.yaml")
    path = Path(name)
    return path if path.is_absolute() else Path(source).parent / path


@dataclass(frozen=True)
class CalibrationGroup:
    """One step of the sequence: the channels of 1:1 servos calibrated together."""

    channels: tuple[str, ...]
    line: int | None = None


def parse_calibration_sequence(document: Any, source: str, servos: Sequence[ServoSpec]) -> tuple[CalibrationGroup, ...]:
    """The ``calibration_sequence:`` (absent: empty), each channel that of a linear servo of ``servos``
    and in one group only."""
    by_channel = {s.channel: s for s in servos}
    top = Fields(document, source, "hand config")
    steps: list[object] = top.sequence("calibration_sequence", default=[]) or []
    named: set[str] = set()
    groups = []
    for index, group in enumerate(steps):
        line = line_of(steps, index) or top.line("calibration_sequence")
        if not isinstance(group, list) or not group:
            raise UserError("calibration_sequence: each entry must be a list of channels, like "
                            "[index.abd, middle.abd]", source, line)
        for channel in group:
            spec = by_channel.get(str(channel))
            if spec is None or spec.transmission is not Transmission.LINEAR:
                raise UserError(f"calibration_sequence: {channel!r} is not the channel of a linear servo of this "
                                f"hand", source, line)
            if spec.channel in named:
                raise UserError(f"calibration_sequence: {channel} is in two groups", source, line)
            named.add(spec.channel)
        groups.append(CalibrationGroup(tuple(str(c) for c in group), line))
    return tuple(groups)
