"""``HandctlLandmarks``: actions from hand landmarks, retargeted to the robot hand's joints.

The sources of ``handctl teleop`` (docs/teleop.md): a landmark clip (JSONL, CSV) replayed at its own
frame times from the first ``get_action``, a video file or a camera through MediaPipe's hand
landmarker (handctl's ``[camera]`` extra, which installs the model). Every frame goes through
handctl's chain — angles, One Euro filter, the hand's ``retarget:`` section, its rules and
constraints — and ``get_action`` returns the newest posture: feasible, held for ``hold_ms`` when
the hand is lost, then ramped to the rest pose. A clip that has ended holds its last posture.
"""
from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from .base import PostureTeleoperator
from .config_handctl import HandctlLandmarksConfig

CLIP_SUFFIXES = (".jsonl", ".ndjson", ".csv")
HOLD_MS_MAX = 10_000.0


class HandctlLandmarks(PostureTeleoperator):
    config_class = HandctlLandmarksConfig
    name = "handctl_landmarks"

    def __init__(self, config: HandctlLandmarksConfig) -> None:
        super().__init__(config)
        if (config.source is None) == (config.camera is None):
            raise ValueError("handctl_landmarks: give source (a landmark clip or a video file) or camera, "
                             "exactly one of them")
        if config.camera is not None and (not isinstance(config.camera, int) or config.camera < 0):
            raise ValueError(f"camera: expected a camera index >= 0, got {config.camera!r}")
        if not (isinstance(config.hold_ms, (int, float)) and math.isfinite(config.hold_ms)
                and 0 <= config.hold_ms <= HOLD_MS_MAX):
            raise ValueError(f"hold_ms: expected 0..{HOLD_MS_MAX:g} ms, got {config.hold_ms!r}")
        from controller.errors import UserError
        from controller.teleop.retarget import load_retarget

        try:
            self.retarget = load_retarget(self.model, config.retarget)
        except UserError as err:
            raise ValueError(str(err)) from None
        self.params = self.retarget.filter if config.filter else replace(self.retarget.filter, enabled=False)
        self.clip: Any = None
        if config.source is not None and config.source.lower().endswith(CLIP_SUFFIXES):
            from controller.teleop.frames import load_clip

            try:
                self.clip = load_clip(config.source)     # read and checked now: a bad line is one error
            except UserError as err:
                raise ValueError(str(err)) from None
        self._stream: Any = None

    def _start(self) -> None:
        from controller.teleop.pipeline import Pipeline
        from controller.teleop.stream import ReplayFeed, StreamSource, ThreadFeed

        hold_s = float(self.config.hold_ms) / 1000.0
        pipeline = Pipeline(self.model, self.retarget, self.params, None, hold_s)
        first = None
        feed: Any
        if self.clip is not None:
            feed = ReplayFeed(self.clip)
            first = feed.first()
        else:
            spec = self._camera_spec()
            from controller.teleop.camera import camera_frames

            feed = ThreadFeed(lambda stop: camera_frames(spec, stop))
        self._stream = StreamSource(pipeline, feed, self.rest(), hold_s, float(self.setup.safety.stop_ramp_s),
                                    time.perf_counter, first)
        self._stream.target(0.0, None)          # the startup sample: the clip's first posture, or rest
        self._last = list(self._stream.command) if self._stream.command is not None else self.rest()

    def _camera_spec(self) -> Any:
        from controller.errors import UserError
        from controller.teleop.camera import CameraSpec, check_model, require_mediapipe

        where: int | str = self.config.camera if self.config.camera is not None else str(self.config.source)
        try:
            model = check_model(self.config.model)
            require_mediapipe()
        except UserError as err:
            raise ValueError(str(err)) from None
        return CameraSpec(where, model, self.config.mirrored, None)

    def _stop(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            stream.feed.close()

    def _posture(self) -> Sequence[float] | None:
        return self._stream.target(time.perf_counter(), None)

    @property
    def frames_used(self) -> int:
        """Frames that became a posture so far (the rest were dropouts or below the score)."""
        return 0 if self._stream is None else int(self._stream.used)
