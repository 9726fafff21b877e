"""What both handctl teleoperators share: the hand their actions are for, the action keys, the
parts of LeRobot's ``Teleoperator`` that a source of postures has nothing to do for."""
from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from typing import Any

from lerobot.teleoperators import Teleoperator
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError
from lerobot_robot_handctl.features import joint_features, joint_key
from lerobot_robot_handctl.hands import resolve_hand


class PostureTeleoperator(Teleoperator):
    """A teleoperator whose action is a feasible posture of one hand, ``{"<channel>.pos": deg}``."""

    def __init__(self, config: Any) -> None:
        super().__init__(config)
        self.config = config
        self.hand_path = resolve_hand(config.hand)
        from controller.play.config import load_play_setup

        self.setup = load_play_setup(self.hand_path)
        self.model = self.setup.hand
        self.channels: tuple[str, ...] = tuple(getattr(self.model, "channels", None) or _fixed_channels())
        self._keys = [joint_key(ch) for ch in self.channels]
        self._connected = False
        self._last: list[float] = self.rest()

    def rest(self) -> list[float]:
        """The hand's rest pose (``safety.rest_pose``), feasible."""
        rest = [float(v) for v in self.setup.safety.rest_pose]
        return [float(v) for v in self.model.constraints.apply_tick(rest)[0]]

    @cached_property
    def action_features(self) -> dict[str, type]:
        return joint_features(self.channels)

    @cached_property
    def feedback_features(self) -> dict[str, type]:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to calibrate here (a person's retargeting is `handctl retarget`, docs/teleop.md)."""

    def configure(self) -> None:
        """Nothing to configure."""

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        """No feedback channel (a camera or a file cannot feel)."""

    def connect(self, calibrate: bool = True) -> None:
        if self._connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        self._start()
        self._connected = True

    def disconnect(self) -> None:
        if not self._connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        self._connected = False
        self._stop()

    def get_action(self) -> dict[str, float]:
        if not self._connected:
            raise DeviceNotConnectedError(f"{self} is not connected; call connect() first")
        posture = self._posture()
        if posture is not None:
            self._last = [float(v) for v in posture]
        return self._action(self._last)

    def _action(self, posture: Sequence[float]) -> dict[str, float]:
        return dict(zip(self._keys, posture, strict=True))

    # -- what each teleoperator does -------------------------------------------------------------
    def _start(self) -> None:
        raise NotImplementedError

    def _stop(self) -> None:
        raise NotImplementedError

    def _posture(self) -> Sequence[float] | None:
        """The posture now, or None to keep the last one (a clip or a motion that has ended)."""
        raise NotImplementedError


def _fixed_channels() -> tuple[str, ...]:
    from controller.names import CHANNELS

    return tuple(CHANNELS)
