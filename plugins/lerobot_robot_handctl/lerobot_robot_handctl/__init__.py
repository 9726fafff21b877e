"""LeRobot robot plugin for handctl: ``--robot.type=handctl`` drives any hand handctl drives.

LeRobot imports this package by its name (``register_third_party_plugins``); importing it registers
``HandctlRobotConfig`` as ``handctl``, and ``make_robot_from_config`` finds ``HandctlRobot`` here.
"""
from .config_handctl import HandctlRobotConfig
from .handctl_robot import HandctlRobot

__all__ = ["HandctlRobot", "HandctlRobotConfig"]
