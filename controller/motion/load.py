"""One loader for everything that moves the hand: gesture and sequence files (docs/architecture.md "Motions").

A file whose top-level mapping has a ``sequence:`` key is a sequence (``controller.motion.sequence``);
anything else is a gesture (``controller.motion.gesture``); ``motion_from_data`` in the sequence module
tells them apart, since a sequence's own steps are loaded the same way. ``render``, ``plot``, ``play``
and ``validate`` load through here, so they accept both.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING

from controller.formats.yamlio import load_file
from controller.motion.gesture import ignoring_missing, ignoring_missing_now
from controller.motion.protocol import Motion
from controller.motion.sequence import is_sequence_data, motion_from_data

if TYPE_CHECKING:
    from controller.model.hand import HandModel

__all__ = ["Motion", "is_sequence_data", "load_motion", "motion_from_data"]


def load_motion(path: str | os.PathLike[str], hand: HandModel, ignore_missing: bool = False) -> Motion:
    """Load a gesture or sequence file; ``UserError`` (FILE:LINE) on bad input. ``ignore_missing``:
    channels the hand lacks are skipped with a warning (else one error naming the channel); False
    keeps what an enclosing ``ignoring_missing()`` says (a sequence's steps load inside its command's)."""
    source = os.fspath(path)
    with ignoring_missing(ignore_missing or ignoring_missing_now()):
        return motion_from_data(load_file(source), source, hand)
