"""``HandctlGesture``: a handctl gesture or sequence played as actions (scripted demonstrations).

The motion is sampled as ``handctl play`` samples it (the pose pipeline: kinematics, the dip rule,
the constraints), from the first ``get_action`` on; once it is over its last posture holds.
"""
from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

from .base import PostureTeleoperator
from .config_handctl import HandctlGestureConfig


class HandctlGesture(PostureTeleoperator):
    config_class = HandctlGestureConfig
    name = "handctl_gesture"

    def __init__(self, config: HandctlGestureConfig) -> None:
        super().__init__(config)
        if not (isinstance(config.speed, (int, float)) and 0 < config.speed <= 100):
            raise ValueError(f"speed: expected a time scale in (0, 100], got {config.speed!r}")
        if config.repeat is not None and (not isinstance(config.repeat, int) or config.repeat < 0):
            raise ValueError(f"repeat: expected a count >= 0 (0: forever), got {config.repeat!r}")
        self.motion = self._load(config.motion)
        self._source: Any = None
        self._t0: float | None = None

    def _load(self, ref: str) -> Any:
        """A Motion from a gesture or sequence path or a library name; ValueError (one line) if none."""
        from controller.errors import UserError
        from controller.motion.library import GestureNotFound, is_path_reference, resolve
        from controller.motion.load import load_motion

        try:
            path = ref if is_path_reference(ref) or os.path.isfile(ref) else resolve(ref, os.getcwd())
            return load_motion(path, self.model)
        except GestureNotFound as err:
            raise ValueError(f"motion: {err}") from None
        except UserError as err:
            raise ValueError(str(err)) from None

    def _start(self) -> None:
        from controller.model.pose import Pose
        from controller.play.source import MotionSource

        self._source = MotionSource(self.motion, Pose(self.model, self.motion.given), repeat=self.config.repeat,
                                    speed=float(self.config.speed))
        self._t0 = None

    def _stop(self) -> None:
        self._source = None

    def _posture(self) -> Sequence[float] | None:
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now
        return self._source.target(now - self._t0, None)
