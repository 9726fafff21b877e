"""LeRobot teleoperator plugin for handctl: actions for ``--robot.type=handctl`` from hand landmarks
(``--teleop.type=handctl_landmarks``: a camera, a video or a landmark clip) or from a gesture or
sequence (``--teleop.type=handctl_gesture``: scripted demonstrations).

LeRobot imports this package by its name (``register_third_party_plugins``); importing it registers
both configs, and ``make_teleoperator_from_config`` finds the teleoperators here.
"""
from .config_handctl import HandctlGestureConfig, HandctlLandmarksConfig
from .gesture import HandctlGesture
from .landmarks import HandctlLandmarks

__all__ = ["HandctlGesture", "HandctlGestureConfig", "HandctlLandmarks", "HandctlLandmarksConfig"]
