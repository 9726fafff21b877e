"""``--teleop.type=handctl_landmarks`` and ``--teleop.type=handctl_gesture`` (docs/lerobot.md).

Both make actions for one hand config: give them the robot's (``--teleop.hand`` = ``--robot.hand``).
"""
from __future__ import annotations

from dataclasses import dataclass

from lerobot.teleoperators import TeleoperatorConfig


@TeleoperatorConfig.register_subclass("handctl_landmarks")
@dataclass
class HandctlLandmarksConfig(TeleoperatorConfig):
    # A landmark clip (.jsonl, .csv: replayed at its own times) or a video file (MediaPipe).
    source: str | None = None
    # A camera index instead of source (MediaPipe).
    camera: int | None = None
    # MediaPipe's hand_landmarker.task; None: the one handctl's [camera] extra installs.
    model: str | None = None
    # Camera or video frames that are already mirrored (a selfie view).
    mirrored: bool = False
    # The hand the actions are for (a path or a shipped config's name): the robot's.
    hand: str = "configs/hand.yaml"
    # A retarget file (handctl retarget); None: the hand config's retarget: section.
    retarget: str | None = None
    # The One Euro filter on the human angles (its parameters: the retarget section's).
    filter: bool = True
    # Hold the last posture this long when the hand is lost, then ramp to the rest pose.
    hold_ms: float = 250.0


@TeleoperatorConfig.register_subclass("handctl_gesture")
@dataclass
class HandctlGestureConfig(TeleoperatorConfig):
    # A gesture or sequence file, or a library name (three, asl/b).
    motion: str = "three"
    # The hand the actions are for (a path or a shipped config's name): the robot's.
    hand: str = "configs/hand.yaml"
    # Times to play it (0: forever; None: the motion's own repeat/loop); then its last posture holds.
    repeat: int | None = None
    # Time scale on top of the motion's own speed.
    speed: float = 1.0
