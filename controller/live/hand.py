"""``Hand``: the one API of a live hand, whether its loop runs here (``Hand.open``) or in a
``handctl serve`` elsewhere (``Hand.connect``). Both are context managers."""
from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Mapping
from types import TracebackType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from controller.live.local import LocalHand
    from controller.live.remote import RemoteHand
    from controller.live.state import HandState

StateCallback = Callable[["HandState"], None]
Motionish = Any          # a gesture/sequence file path, a library name, or a loaded Motion


class Hand:
    """What every live hand does; see docs/live.md. Commands return at once (``play`` waits if asked)."""

    channels: tuple[str, ...]

    @staticmethod
    def open(hand: str | os.PathLike[str] | None = None, port: str | None = None, protocol: str | None = None,
             rate_hz: float | None = None, calibration: str | os.PathLike[str] | None = None,
             **options: Any) -> LocalHand:
        """Run the realtime loop on ``port`` (None: the built-in emulator) in a background thread.
        ``options``: ``baud``, ``feedback_every``, ``record`` (a CSV as ``play --record``),
        ``force``, ``sim_faults`` (built-in emulator only)."""
        from controller.live.local import LocalHand

        return LocalHand.start(hand, port, protocol, rate_hz, calibration, **options)

    @staticmethod
    def handle_signals() -> None:
        """Install handctl's stop-signal handler now (main thread only; ``Hand.open`` in the main
        thread does it too): hands opened later from other threads then end safe on SIGINT,
        SIGTERM, SIGHUP and SIGQUIT as well (docs/live.md, "Signals")."""
        from controller.live.signals import GUARD

        if not GUARD.install():
            raise RuntimeError("Hand.handle_signals() must be called from the main thread")

    @staticmethod
    def connect(endpoint: str, name: str = "hand", timeout_s: float = 10.0, *, stale_s: float | None = None,
                user: str | None = None, password: str | None = None, tls_ca: str | None = None,
                tls_cert: str | None = None, tls_key: str | None = None,
                zenoh_config: str | None = None) -> RemoteHand:
        """A hand that ``handctl serve --name NAME`` drives, reached at a Zenoh ``endpoint``
        (``tcp/127.0.0.1:7447``, ``tls/host:7447``), with the credentials that serve asks for
        (docs/live.md, "Security"). Needs the [net] extra."""
        from controller.live.remote import RemoteHand

        return RemoteHand.connect(endpoint, name, timeout_s, stale_s=stale_s, user=user, password=password,
                                  tls_ca=tls_ca, tls_cert=tls_cert, tls_key=tls_key, zenoh_config=zenoh_config)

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

    def __enter__(self) -> Hand:
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None) -> None:
        if err is None:
            self.close()
            return
        with contextlib.suppress(Exception):   # the exception in flight is the one to see
            self.close()
