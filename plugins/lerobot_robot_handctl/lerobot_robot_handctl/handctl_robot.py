"""``HandctlRobot``: handctl's live ``Hand`` behind LeRobot's ``Robot`` interface.

The hand runs handctl's realtime loop in a thread (``Hand.open``: the startup ramp, the constraints,
the slew limit, the calibrated clamp, the safety policy). ``get_observation`` reads the newest state
the loop already holds (no bus round trip); ``send_action`` makes the posture feasible through the
hand's constraints, hands it to the loop (on the wire at the next deadline) and returns it;
``disconnect`` ramps to rest and ends limp or holding, as the hand's ``safety.at_exit`` says.
"""
from __future__ import annotations

import math
import sys
from functools import cached_property
from pathlib import Path
from typing import Any

from lerobot.cameras.utils import make_cameras_from_configs
from lerobot.robots import Robot
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from .config_handctl import HandctlRobotConfig
from .features import joint_features, joint_key, parse_action, servo_features
from .hands import resolve_hand
from .trace import Trace

CALIBRATION_SUFFIX = ".handctl.yaml"


class HandctlRobot(Robot):
    """See the module docstring and docs/lerobot.md."""

    config_class = HandctlRobotConfig
    name = "handctl"

    def __init__(self, config: HandctlRobotConfig) -> None:
        super().__init__(config)
        self.config = config
        self.hand_path = resolve_hand(config.hand)
        self.setup = self._load_setup()
        model = self.setup.hand
        self.channels: tuple[str, ...] = tuple(getattr(model, "channels", None) or _fixed_channels())
        self.servo_ids: tuple[int, ...] = tuple(self.setup.mapping.ids)
        self.constraints = model.constraints
        self.cameras = make_cameras_from_configs(config.cameras)
        self.hand_options: dict[str, Any] = {}    # more Hand.open options (benchmarks: wrap_bus)
        self._hand: Any = None
        self._command: list[float] = []
        self._keys = [joint_key(ch) for ch in self.channels]
        self._trace: Trace | None = None

    # -- where the calibration is -------------------------------------------------------------------
    @property
    def handctl_calibration_fpath(self) -> Path:
        """Where ``calibrate()`` writes handctl's calibration file: beside LeRobot's ``<id>.json``."""
        return self.calibration_dir / f"{self.id}{CALIBRATION_SUFFIX}"

    def calibration_file(self) -> str | None:
        """The calibration the hand runs with: the option; else, for a Feetech hand with LeRobot names
        (HopeJr), LeRobot's own ``<id>.json`` (handctl's file of the same run instead while its limits
        are the JSON's: it also keeps the open hand, which LeRobot's format has no field for); else the
        handctl file ``calibrate()`` stored, else LeRobot's ``<id>.json`` (handctl reads LeRobot's
        format, docs/hands.md); else None, the hand config's own."""
        from .calibration import companion_of, stores_lerobot_json

        if self.config.calibration is not None:
            return self.config.calibration
        if stores_lerobot_json(self._hand_setup) and self.calibration_fpath.is_file():
            if companion_of(self.calibration_fpath, self.handctl_calibration_fpath):
                return str(self.handctl_calibration_fpath)
            return str(self.calibration_fpath)
        for stored in (self.handctl_calibration_fpath, self.calibration_fpath):
            if stored.is_file():
                return str(stored)
        return None

    @cached_property
    def _hand_setup(self) -> Any:
        """The hand with its own calibration file: which kind of calibration it stores."""
        from controller.play.config import load_play_setup

        return load_play_setup(self.hand_path)

    def _load_setup(self) -> Any:
        from controller.play.config import load_play_setup

        return load_play_setup(self.hand_path, self.calibration_file())

    # -- features -----------------------------------------------------------------------------------
    @cached_property
    def observation_features(self) -> dict[str, type | tuple]:
        features: dict[str, type | tuple] = dict(joint_features(self.channels))
        if self.config.servo_feedback:
            features.update(servo_features(self.servo_ids))
        for key, cam in self.config.cameras.items():
            features[key] = (cam.height, cam.width, 3)
        return features

    @cached_property
    def action_features(self) -> dict[str, type]:
        return joint_features(self.channels)

    # -- connection ---------------------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        return self._hand is not None and all(cam.is_connected for cam in self.cameras.values())

    @property
    def hand(self) -> Any:
        """The live ``controller.Hand`` while connected (docs/live.md: play a gesture, read ``info()``),
        else None."""
        return self._hand

    @property
    def is_calibrated(self) -> bool:
        """The built-in emulator is what its hand config says; a real hand needs a measured calibration
        (the shipped files are ``method: nominal``)."""
        return self.config.port is None or self.setup.calibration.method != "nominal"

    def connect(self, calibrate: bool = True) -> None:
        if self._hand is not None:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        if calibrate and not self.is_calibrated:
            self.calibrate()
        self._open()
        try:
            for cam in self.cameras.values():
                cam.connect()
            self.configure()
        except BaseException:
            self._close()
            raise

    def _open(self) -> None:
        from controller import Hand

        if self.config.trace:
            self._trace = Trace(self.config.trace)
        self._hand = Hand.open(self.hand_path, port=self.config.port, rate_hz=self.config.rate_hz,
                               calibration=self.calibration_file(), **self.hand_options)
        state = self._hand.state()
        self._command = [float(state.commanded[ch]) for ch in self.channels]

    def configure(self) -> None:
        """Nothing to do: handctl sets every servo's mode and limits when the hand opens."""

    def calibrate(self) -> None:
        """``handctl calibrate`` on this hand (docs/lerobot.md): a Feetech hand with LeRobot names
        (HopeJr) stored as LeRobot's JSON at ``<calibration_dir>/<id>.json`` (and read back into
        ``self.calibration``), any other in handctl's format at ``<calibration_dir>/<id>.handctl.yaml``;
        the hand then runs with it. On a real port handctl asks before anything moves."""
        from .calibration import calibrate_hand, calibrate_to_lerobot, stores_lerobot_json

        was_open = self._hand is not None
        if was_open:
            self._close()
        lerobot_json = stores_lerobot_json(self.setup)
        out = self.calibration_fpath if lerobot_json else self.handctl_calibration_fpath
        try:
            if lerobot_json:
                calibrate_to_lerobot(self.setup, self.hand_path, self.config.port, out,
                                     self.handctl_calibration_fpath)
                self._load_calibration()          # LeRobot's MotorCalibration of it, as its robots keep
            else:
                calibrate_hand(self.setup, self.hand_path, self.config.port, out)
            print(f"handctl: calibration written to {out}", file=sys.stderr)
            if self.config.calibration is not None:
                print(f"handctl: note: this robot keeps running with --robot.calibration={self.config.calibration} "
                      f"until that option is dropped", file=sys.stderr)
            self.setup = self._load_setup()
        finally:
            if was_open:          # connected before, connected after, whatever the calibration did
                self._open()

    # -- the loop -----------------------------------------------------------------------------------
    def _live(self) -> Any:
        if self._hand is None:
            raise DeviceNotConnectedError(f"{self} is not connected; call connect() first")
        return self._hand

    def get_observation(self) -> dict[str, Any]:
        hand = self._live()
        state = hand.state()
        joints = state.joints
        obs: dict[str, Any] = {key: float(joints[ch]) for key, ch in zip(self._keys, self.channels, strict=True)}
        if self.config.servo_feedback:
            for sid in self.servo_ids:
                obs[f"servo{sid}.load"] = _or_nan(state.load.get(sid))
                obs[f"servo{sid}.temperature"] = _or_nan(state.temperature_c.get(sid))
        for key, cam in self.cameras.items():
            obs[key] = cam.read_latest()
        if self._trace is not None:
            self._trace.observation(state.t, obs)
        return obs

    def send_action(self, action: dict[str, Any]) -> dict[str, Any]:
        hand = self._live()
        values = parse_action(action, self.channels, "send_action")
        posture = list(self._command)
        for i, x in values.items():
            posture[i] = x
        feasible = [float(v) for v in self.constraints.apply_tick(posture)[0]]
        hand.set_pose(dict(zip(self.channels, feasible, strict=True)))
        self._command = feasible
        sent = dict(zip(self._keys, feasible, strict=True))
        if self._trace is not None:
            self._trace.action(action, sent)
        return sent

    def disconnect(self) -> None:
        if self._hand is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        self._close()

    def _close(self) -> None:
        hand, self._hand = self._hand, None
        try:
            for cam in self.cameras.values():
                if cam.is_connected:
                    cam.disconnect()
        finally:
            try:
                if hand is not None:
                    hand.close()      # ramp to rest, then torque off or hold (safety.at_exit)
            finally:
                if self._trace is not None:
                    self._trace.close()
                    self._trace = None


def _fixed_channels() -> tuple[str, ...]:
    from controller.names import CHANNELS

    return tuple(CHANNELS)


def _or_nan(value: float | None) -> float:
    return float(value) if value is not None and math.isfinite(value) else math.nan
