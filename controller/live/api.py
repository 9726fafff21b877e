"""``LiveHand``: what every live hand does, whether its loop runs here (controller/live/local.py)
or in a ``handctl serve`` elsewhere (controller/live/remote.py). The two implementations build on
this; ``Hand`` (controller/live/hand.py), the one public name, makes them and counts them as its own
(``isinstance(h, Hand)``) without importing them at its level: no import circle."""
from __future__ import annotations

import contextlib
from abc import ABC
from collections.abc import Callable, Mapping
from types import TracebackType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from controller.live.state import HandState

StateCallback = Callable[["HandState"], None]
Motionish = Any          # a gesture/sequence file path, a library name, or a loaded Motion


class LiveHand(ABC):
    """What every live hand does; see docs/live.md. Commands return at once (``play`` waits if asked)."""

    channels: tuple[str, ...]

    # -- the API -----------------------------------------------------------------------------------
    def set_pose(self, joints: Mapping[str, float], duration: float | None = None) -> int:
        """Command joint angles (deg) for some channels; the others keep theirs. Returns its seq."""
        raise NotImplementedError

    def set_u(self, u: Mapping[str, float]) -> int:
        """Command contractions u (0..1) for some channels; the others keep theirs."""
        raise NotImplementedError

    def play(self, motion: Motionish, wait: bool = True) -> int:
        """Play a gesture or sequence (a path, a library name, or a Motion) from where the hand is."""
        raise NotImplementedError

    def stop(self) -> int:
        """End a motion or transition where it is; the hand holds that posture."""
        raise NotImplementedError

    def state(self) -> HandState:
        raise NotImplementedError

    def on_state(self, callback: StateCallback) -> None:
        """Call ``callback(state)`` for every feedback sample (in a helper thread)."""
        raise NotImplementedError

    def info(self) -> dict[str, Any]:
        raise NotImplementedError

    def close(self) -> None:
        """Ramp to rest, torque off (local); release the hand (remote)."""
        raise NotImplementedError

    def __enter__(self) -> LiveHand:
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None) -> None:
        if err is None:
            self.close()
            return
        with contextlib.suppress(Exception):   # the exception in flight is the one to see
            self.close()
