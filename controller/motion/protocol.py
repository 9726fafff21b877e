"""``Motion``: what every motion (a gesture, a sequence) offers the pose pipeline, render, plot and the loop.

It sits below the modules that make motions (``controller.motion.gesture``, ``controller.motion.sequence``)
and the loader that picks between them (``controller.motion.load``), so that none of them imports another
for it.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike


@runtime_checkable
class Motion(Protocol):
    """What the pose pipeline, render, plot and the realtime loop need from a motion."""

    name: str
    description: str
    duration: float            # seconds of one pass
    given: frozenset[str]      # channels the file writes (the others hold u0; dip rule where no .dip)
    final: dict[str, str]      # expected final posture letters per finger (may be empty)
    warnings: list[str]        # load-time warnings, `FILE:LINE: message`
    repeat: int                # passes to play (1 or more)
    loop: bool                 # play until stopped (then ``repeat`` is 1)

    def sample(self, t: float) -> list[float]: ...

    def sample_many(self, ts: ArrayLike) -> np.ndarray: ...

    def sample_rows(self, ts: ArrayLike, out: np.ndarray | None = None) -> np.ndarray: ...
