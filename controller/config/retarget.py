"""The ``retarget:`` section of a hand config: where the hand's retargeting is written.

Inline (a mapping in the hand config, its lines kept) or the name of a file relative to the config
(``retarget: hand.retarget.yaml``, what ``handctl retarget`` writes), or absent (the defaults). What
the mapping may say — measured angles, scales, clamps, the filter — is teleop's vocabulary, so
controller/teleop/retarget.py reads it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.formats.yamlio import LineDict, load_file


@dataclass(frozen=True)
class RetargetSection:
    """The retarget mapping as written (``data``: None when the hand gives none) and the file it is in."""

    data: Any
    source: str


def parse_retarget_section(document: LineDict, source: str) -> RetargetSection:
    """The section of a hand config document; a file name is read here, relative to the config."""
    section = document.get("retarget")
    if isinstance(section, str):
        name = str(Path(source).parent / section)
        return RetargetSection(load_file(name), name)
    return RetargetSection(section, source)
