"""``Hand``: the one API of a live hand, whether its loop runs here (``Hand.open``) or in a
``handctl serve`` elsewhere (``Hand.connect``). Both are context managers."""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

from controller.live.api import LiveHand, Motionish, StateCallback

if TYPE_CHECKING:
    from controller.live.local import LocalHand
    from controller.live.remote import RemoteHand

__all__ = ["Hand", "LiveHand", "Motionish", "StateCallback"]


class Hand(LiveHand):
    """What every live hand does (``LiveHand``, controller/live/api.py; see docs/live.md), and where
    one comes from: ``Hand.open`` (the loop here) or ``Hand.connect`` (a serve elsewhere). Every
    ``LiveHand`` counts as a ``Hand`` (``isinstance``), the local and the remote one included."""

    @classmethod
    def __subclasshook__(cls, sub: type) -> bool:
        return True if cls is Hand and issubclass(sub, LiveHand) else NotImplemented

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
