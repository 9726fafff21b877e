"""``RemoteHand``: ``Hand.connect`` — the live API for a hand that ``handctl serve`` drives.

Commands are checked here against the served hand's channels (from its ``info``) before they are
sent, with the same ``ValueError`` as a local hand; each carries this client's secret ``token``
(what makes it the writer; never shown to other peers), a ``seq`` (the server echoes it: a
state's ``seq`` is the number ``set_pose`` returned for the command in effect) and the sender time
``t`` (the server drops commands older than its ``--max-age``).

States are read in a daemon thread of this module from a small ring (the newest win), so a slow
``on_state`` callback never holds Zenoh up and a script that ends without ``close()`` exits; the
hand is released at interpreter exit. Each state carries when it came (``state().age_s``); when no
state has come for ``stale_s``, every call raises ``ConnectionError``. A fault the state reports is
raised as ``BusFault`` from the next call, and a refusal of this client's commands (another client
is the writer) as ``PermissionError``.
"""
from __future__ import annotations

import atexit
import contextlib
import itertools
import json
import os
import secrets
import sys
import threading
import time
from collections.abc import Mapping
from typing import Any

from controller.errors import BusFault
from controller.live import checks, wire
from controller.live.api import LiveHand, Motionish, StateCallback
from controller.live.net import open_session, zenoh_module
from controller.live.security import Security, check
from controller.live.state import HandState
from controller.transmission import coupled

PLAY_ACK_S = 5.0      # play(wait=True): the server must start (or refuse) the gesture within this
STATE_RING = 8        # states kept for the reader thread (older ones dropped if callbacks are slow)
STALE_MIN_S = 1.0     # the default stale_s: this, or three state periods if longer
_labels = itertools.count(1)


class RemoteHand(LiveHand):
    """See the module docstring."""

    def __init__(self, session: Any, name: str, info: dict[str, Any], endpoint: str = "",
                 stale_s: float | None = None) -> None:
        zenoh = zenoh_module("Hand.connect")
        self.session = session
        self.name = name
        self.endpoint = endpoint
        self.keys = wire.Keys(name)
        self._info = info
        self.channels = tuple(info["channels"])
        self._coupled = coupled.from_info(info.get("coupled"))
        self._token = secrets.token_urlsafe(24)
        self.client = f"{os.uname().nodename}-{os.getpid()}-{next(_labels)}"     # a label others see
        self.client_id = wire.client_id(self._token)                              # the public fingerprint
        state_hz = float(info.get("state_hz") or 50.0)
        self.stale_s = float(stale_s) if stale_s is not None else max(STALE_MIN_S, 3.0 / state_hz)
        self._seq = itertools.count(1)
        self._lock = threading.Lock()
        self._latest: HandState | None = None
        self._got_state = threading.Event()
        self._callbacks: list[StateCallback] = []
        self._callback_errors: set[str] = set()
        self._closed = False
        self._pose = session.declare_publisher(self.keys.pose, express=True)
        self._play = session.declare_publisher(self.keys.play, express=True)
        self._sub = session.declare_subscriber(self.keys.state, zenoh.handlers.RingChannel(STATE_RING))
        self._states = self._sub.handler
        self._reader = threading.Thread(target=self._read_states, name="handctl-remote-state", daemon=True)
        self._reader.start()
        atexit.register(self._at_exit)

    @classmethod
    def connect(cls, endpoint: str, name: str = "hand", timeout_s: float = 10.0, *,
                stale_s: float | None = None, user: str | None = None, password: str | None = None,
                tls_ca: str | None = None, tls_cert: str | None = None, tls_key: str | None = None,
                zenoh_config: str | None = None) -> RemoteHand:
        """See ``Hand.connect``. ``user``/``password``: for a serve started with ``--users``;
        ``tls_ca``: the CA that signed the server's certificate (a ``tls/`` endpoint);
        ``tls_cert``/``tls_key``: this client's own, for a serve with ``--mtls``; ``zenoh_config``: a
        Zenoh JSON5 config under these settings. ``stale_s``: no state for this long → ConnectionError."""
        wire.check_name(name)
        timeout = checks.number("timeout_s", timeout_s, "seconds")
        if not 0 < timeout <= 3600:
            raise ValueError(f"timeout_s: {timeout:g} is out of range (expected 0 < timeout_s <= 3600)")
        if stale_s is not None and not 0 < checks.number("stale_s", stale_s, "seconds") <= 3600:
            raise ValueError(f"stale_s: {stale_s:g} is out of range (expected 0 < stale_s <= 3600)")
        sec = Security(tls_ca=tls_ca, tls_cert=tls_cert, tls_key=tls_key, user=user, password=password,
                       config_file=zenoh_config)
        check(sec, (), [endpoint], serving=False)
        session: Any = open_session(connect=[endpoint], what="Hand.connect", security=sec,
                                    connect_timeout_s=timeout)
        try:
            info = cls._ask_info(session, wire.Keys(name), endpoint, timeout)
            hand = cls(session, name, info, endpoint, stale_s)
            try:
                if not hand._got_state.wait(timeout):
                    raise ConnectionError(f"hand {name!r} at {endpoint} answered but sent no state within "
                                          f"{timeout:g} s")
            except BaseException:
                hand._close_quietly()
                raise
        except BaseException:
            with contextlib.suppress(Exception):
                session.close()
            raise
        return hand

    @staticmethod
    def _ask_info(session: Any, keys: wire.Keys, endpoint: str, timeout_s: float) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while True:   # the hand may still be starting: ask again until the deadline
            for reply in session.get(keys.info, timeout=max(0.05, min(1.0, deadline - time.monotonic()))):
                if reply.ok is not None:
                    with contextlib.suppress(ValueError, TypeError):
                        info = json.loads(reply.ok.payload.to_bytes())
                        if isinstance(info, dict) and isinstance(info.get("channels"), list):
                            return info
            if time.monotonic() > deadline:
                break
            time.sleep(0.05)
        seen = set()
        for reply in session.get("handctl/*/info", timeout=1.0):
            if reply.ok is not None:
                parts = str(reply.ok.key_expr).split("/")
                if len(parts) == 3:
                    seen.add(parts[1])
        listing = f"hands seen there: {', '.join(sorted(seen))}" if seen else "no hand is served there"
        raise ConnectionError(f"no hand named {keys.name!r} at {endpoint} ({listing}; waited {timeout_s:g} s)")

    # -- incoming (this module's reader thread) ------------------------------------------------------
    def _read_states(self) -> None:
        while True:
            try:
                sample = self._states.recv()
            except Exception:      # the subscriber is undeclared or the session closed
                return
            try:
                state = HandState.from_json(json.loads(sample.payload.to_bytes()), received=time.monotonic())
            except (ValueError, KeyError, TypeError, AttributeError):
                continue
            self._latest = state
            self._got_state.set()
            for callback in list(self._callbacks):
                try:
                    callback(state)
                except Exception as err:   # a callback's bug must not stop the state stream
                    key = f"{getattr(callback, '__qualname__', callback)}: {type(err).__name__}"
                    if key not in self._callback_errors:
                        self._callback_errors.add(key)
                        print(f"handctl: warning: state callback {key}: {err} (said once)", file=sys.stderr)

    def _check(self) -> HandState | None:
        if self._closed:
            raise RuntimeError("this hand is closed")
        state = self._latest
        if state is None:
            return None
        if state.fault is not None:
            raise BusFault(state.fault, state.fault_servo)
        age = state.age_s or 0.0
        if age > self.stale_s:
            raise ConnectionError(f"no state from hand {self.name!r} at {self.endpoint} for {age:.1f} s (more than "
                                  f"stale_s {self.stale_s:g} s): serve is gone or the network is down")
        if state.phase == "stopped":
            raise ConnectionError(f"hand {self.name!r} at {self.endpoint} has stopped (its serve ended)")
        extra = state.extra or {}
        refused = extra.get("refused")
        if refused and refused.get("client_id") == self.client_id and extra.get("writer_id") not in (
                None, self.client_id):
            raise PermissionError(refused.get("reason", "refused"))
        return state

    def _send(self, publisher: Any, message: dict[str, Any]) -> int:
        seq = next(self._seq)
        message.update(client=self.client, token=self._token, seq=seq, t=time.time())
        publisher.put(wire.encode(message))
        return seq

    # -- the API ---------------------------------------------------------------------------------
    def set_pose(self, joints: Mapping[str, float], duration: float | None = None) -> int:
        values = checks.joint_command(joints, self.channels)
        d = checks.duration(duration)
        state = self._check()
        if self._coupled:        # as the served hand would form it, on what it last commanded
            theta = dict(state.commanded) if state is not None else {}
            theta.update({self.channels[i]: x for i, x in values.items()})
            coupled.warn_unformable(self._coupled, theta, {self.channels[i] for i in values})
        message: dict[str, Any] = {"joints": {self.channels[i]: x for i, x in values.items()}}
        if d is not None:
            message["duration"] = d
        return self._send(self._pose, message)

    def set_u(self, u: Mapping[str, float]) -> int:
        values = checks.u_command(u, self.channels)
        self._check()
        return self._send(self._pose, {"u": {self.channels[i]: x for i, x in values.items()}})

    def play(self, motion: Motionish, wait: bool = True) -> int:
        if not isinstance(motion, str) or not wire.GESTURE_RE.match(motion):
            raise ValueError("a remote hand plays gestures by name (the server's library or its --gestures "
                             f"directory, e.g. three or asl/b), got {motion!r}")
        self._check()
        seq = self._send(self._play, {"gesture": motion})
        if wait:
            started = False
            deadline = time.monotonic() + PLAY_ACK_S
            while True:
                time.sleep(0.02)
                state = self._check()
                extra = state.extra if state is not None and state.extra else {}
                rejected = extra.get("rejected")
                if rejected and rejected.get("client_id") == self.client_id and rejected.get("seq") == seq:
                    raise ValueError(rejected.get("reason", f"gesture {motion!r} refused"))
                m = extra.get("motion")
                if m and m.get("client_id") == self.client_id and m.get("seq") == seq:
                    started = True
                    if m.get("done"):
                        return seq
                elif started:
                    return seq      # replaced (another command) or ended by the watchdog
                elif time.monotonic() > deadline:
                    raise TimeoutError(f"hand {self.name!r} did not start {motion!r} within {PLAY_ACK_S:g} s")
        return seq

    def stop(self) -> int:
        self._check()
        return self._send(self._play, {"stop": True})

    def state(self) -> HandState:
        """The newest state (its ``age_s`` says how long ago it came); ConnectionError if it is older
        than ``stale_s``."""
        state = self._check()
        if state is None:
            raise RuntimeError("no state yet")
        return state

    def on_state(self, callback: StateCallback) -> None:
        if not callable(callback):
            raise ValueError(f"on_state takes a callable, got {type(callback).__name__}")
        self._callbacks.append(callback)

    def info(self) -> dict[str, Any]:
        return dict(self._info)

    def close(self) -> None:
        """Release the hand (the server's watchdog then ramps it to rest) and close the session."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        atexit.unregister(self._at_exit)
        try:
            self._pose.put(wire.encode({"release": True, "client": self.client, "token": self._token,
                                        "t": time.time()}))
        finally:
            self._close_quietly()

    def _close_quietly(self) -> None:
        self._closed = True
        for thing in (self._sub, self._pose, self._play):
            with contextlib.suppress(Exception):   # the session may be closing already
                thing.undeclare()
        with contextlib.suppress(Exception):
            self.session.close()

    def _at_exit(self) -> None:
        with contextlib.suppress(BaseException):
            self.close()

    def __enter__(self) -> RemoteHand:
        return self
