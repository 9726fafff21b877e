"""One loader for everything that moves the hand: gestures and sequences (docs/architecture.md "Motions").

A file whose top-level mapping has a ``sequence:`` key is a sequence, handed to
``controller.motion.sequence.load_sequence(data, source, hand)`` (the sequences part, imported only when
needed); anything else is a gesture (``controller.motion.gesture``). ``render``, ``plot``, ``play`` and
``validate`` load through here, so they accept both.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from controller.errors import UserError
from controller.formats.yamlio import load_file
from controller.motion.gesture import parse_gesture

if TYPE_CHECKING:
    from controller.model.hand import HandModel


@runtime_checkable
class Motion(Protocol):
    """What the pose pipeline, render, plot and the realtime loop need from a motion."""

    name: str
    description: str
    duration: float            # seconds of one pass
    given: frozenset[str]      # channels the file writes (the others hold u0; dip rule where no .dip)
    final: dict[str, str]      # expected final posture letters per finger (may be empty)
    warnings: list[str]        # load-time warnings, `FILE:LINE: message`
    repeat: int
    loop: bool

    def sample(self, t: float) -> list[float]: ...

    def sample_many(self, ts: ArrayLike) -> np.ndarray: ...

    def sample_rows(self, ts: ArrayLike) -> np.ndarray: ...


def is_sequence_data(data: Any) -> bool:
    return isinstance(data, dict) and "sequence" in data


def motion_from_data(data: Any, source: str, hand: HandModel) -> Motion:
    """A Motion from already-loaded YAML."""
    if is_sequence_data(data):
        try:
            from controller.motion.sequence import load_sequence
        except ModuleNotFoundError as err:
            if err.name != "controller.motion.sequence":
                raise
            raise UserError("this is a sequence file (it has `sequence:`), but this handctl has no sequence "
                            "support (controller.motion.sequence is missing)", source,
                            getattr(data, "line_of", lambda k: None)("sequence")) from None
        return load_sequence(data, source, hand)
    return parse_gesture(data, source, hand)


def load_motion(path: str | os.PathLike[str], hand: HandModel, ignore_missing: bool = False) -> Motion:
    """Load a gesture or sequence file; ``UserError`` (FILE:LINE) on bad input. ``ignore_missing``:
    channels the hand lacks are skipped with a warning (else one error naming the channel); False
    keeps what an enclosing ``ignoring_missing()`` says (a sequence's steps load inside its command's)."""
    from controller.motion.gesture import ignoring_missing, ignoring_missing_now

    source = os.fspath(path)
    with ignoring_missing(ignore_missing or ignoring_missing_now()):
        return motion_from_data(load_file(source), source, hand)
