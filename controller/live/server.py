"""``Server``: a live hand (``HandProcess``) on Zenoh — what ``handctl serve`` runs (docs/live.md).

Commands arrive on ``handctl/NAME/cmd/pose`` and ``cmd/play`` in Zenoh's threads and are checked
there (``wire``), never in the loop's process: a malformed message (too large, not JSON, an
unknown channel, a NaN, 1e308, no client token) is dropped, counted by kind and said once on
stderr. A command whose sender time ``t`` is older than ``max_age_s`` is dropped and counted.

One client writes at a time, and a client is its secret token (``wire``): the first token to
command the hand makes its client the writer, and only that token releases it
(``{"release": true}``); a peer that copies the writer's label or fingerprint from the state is
still another client, refused with the reason in the state (``takeover``: the newest client wins).
Watchdog: no command for ``watchdog_s`` since the last one (a finite gesture counts as one until
it ends; a writer's release does not stop the count) → the hand holds what it was doing and ramps
to rest; the writer is released.

``cmd/play`` takes names of the served gestures only (``gestures.ServedGestures``); a refusal says
``unknown gesture 'NAME'`` and nothing of the server's files. The state is published as the loop's
process sends it (one stage, from the loop's own reads); ``info`` is a queryable.
"""
from __future__ import annotations

import contextlib
import hmac
import math
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from controller.errors import BusFault, UserError
from controller.live import wire
from controller.live.gestures import ServedGestures, UnknownGesture
from controller.live.state import HandState
from controller.live.wire import Malformed, Rejected, Sender

FUTURE_SLACK_S = 1.0     # a sender time further ahead than this is a bad clock, not a command
WATCH_PERIOD_S = 0.01    # how often the watchdog looks
INFO_HIDDEN = ("hand", "bus")    # server paths and ports: not for peers


class ServedHand(Protocol):
    """What the server needs of a hand: a ``HandProcess``."""

    channels: tuple[str, ...]
    rest: dict[str, float]
    stop_ramp_s: float

    def pose(self, joints: Mapping[int, float], duration: float | None = None, seq: int = 0) -> Any: ...
    def u(self, u: Mapping[int, float], seq: int = 0) -> Any: ...
    def play(self, path: str, seq: int = 0) -> Any: ...
    def stop(self, seq: int = 0) -> Any: ...
    def load_motion(self, path: Any) -> tuple[bool, float]: ...
    def last_state(self) -> HandState | None: ...
    def on_state(self, listener: Callable[[HandState], None]) -> None: ...
    def info(self) -> dict[str, Any]: ...

    @property
    def playing(self) -> bool: ...

    @property
    def ended(self) -> bool: ...


@dataclass(frozen=True)
class ServeOptions:
    name: str = "hand"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    state_hz: float = 50.0
    watchdog_s: float = 0.5          # 0: no watchdog
    max_age_s: float = 0.1
    takeover: bool = False
    scouting: bool = False
    gestures: tuple[str, ...] = ()   # directories of gestures served beside the project's library
    insecure: bool = False           # serving beyond loopback without authentication (said in info)


@dataclass
class Counts:
    accepted: int = 0
    stale: int = 0
    refused: int = 0
    watchdog: int = 0
    malformed: dict[str, int] = field(default_factory=lambda: {k.value: 0 for k in Malformed})

    def as_json(self) -> dict[str, Any]:
        return {"accepted": self.accepted, "stale": self.stale, "refused": self.refused,
                "watchdog": self.watchdog, "malformed": dict(self.malformed),
                "malformed_total": sum(self.malformed.values())}


class Server:
    """See the module docstring. ``start()`` declares everything; ``wait()`` blocks until a fault or
    ``close()``; the hand itself is closed by whoever opened it."""

    def __init__(self, hand: ServedHand, options: ServeOptions, session: Any,
                 say: Callable[[str], None] | None = None, clock: Callable[[], float] = time.time) -> None:
        self.hand = hand
        self.options = options
        self.session = session
        self.keys = wire.Keys(wire.check_name(options.name))
        self.channels = hand.channels
        self._index = {ch: i for i, ch in enumerate(hand.channels)}
        self.say = say or _say
        self.clock = clock
        self.gestures = ServedGestures(options.gestures)
        self.counts = Counts()
        self.fault: BusFault | None = None
        self._lock = threading.Lock()
        self._said: set[str] = set()
        self._writer: Sender | None = None
        self._active = False             # commanded since the hand was last sent to rest
        self._last_command = 0.0
        self._refusal: dict[str, str] | None = None
        self._rejected: dict[str, Any] | None = None
        self._motion: dict[str, Any] | None = None
        self._was_playing = False
        self._closed = threading.Event()
        self._declared: list[Any] = []
        self._publisher: Any = None
        self._thread = threading.Thread(target=self._watch, name="handctl-serve-watchdog", daemon=True)
        self._rest = {self._index[ch]: x for ch, x in hand.rest.items() if ch in self._index}

    # -- lifetime --------------------------------------------------------------------------------
    def start(self) -> None:
        s = self.session
        self._publisher = s.declare_publisher(self.keys.state)
        self._declared = [s.declare_subscriber(self.keys.pose, self._on_pose),
                          s.declare_subscriber(self.keys.play, self._on_play),
                          s.declare_queryable(self.keys.info, self._on_info), self._publisher]
        self.hand.on_state(self._on_state)
        self._thread.start()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until closed or the hand faulted; True if it ended."""
        return self._closed.wait(timeout)

    def close(self) -> None:
        self._closed.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        for thing in self._declared:
            with contextlib.suppress(Exception):   # the session may be closing already
                thing.undeclare()
        self._declared = []

    # -- what comes in (Zenoh's threads) -----------------------------------------------------------
    def _on_pose(self, sample: Any) -> None:
        try:
            size = len(sample.payload)
            payload = sample.payload.to_bytes() if size <= wire.MAX_PAYLOAD else b""
            cmd = wire.parse_pose(payload, self.channels, size)
            if not self._fresh(cmd.t):
                return
            if cmd.release:
                with self._lock:
                    if self._is_writer(cmd.sender):
                        self._writer = None
                        self._refusal = None      # the hand is free: nobody is refused now
                return
            if not self._admit(cmd.sender):
                return
            seq = cmd.seq or 0
            if cmd.joints is not None:
                self.hand.pose(cmd.joints, cmd.duration, seq)
            elif cmd.u is not None:
                self.hand.u(cmd.u, seq)
            with self._lock:
                self._motion = None
        except Rejected as err:
            self._malformed(err, self.keys.pose)
        except (BusFault, RuntimeError):
            pass           # the hand stopped: the state says so

    def _on_play(self, sample: Any) -> None:
        try:
            size = len(sample.payload)
            payload = sample.payload.to_bytes() if size <= wire.MAX_PAYLOAD else b""
            cmd = wire.parse_play(payload, size)
            if not self._fresh(cmd.t):
                return
            path = self._check_gesture(cmd) if cmd.gesture is not None else None
            # checked before _admit: a bad gesture is malformed, never the hand's writer
            if not self._admit(cmd.sender):
                return
            seq = cmd.seq or 0
            if path is None:
                self.hand.stop(seq)
                with self._lock:
                    self._motion = None
                return
            self.hand.play(path, seq)
            with self._lock:
                self._motion = {"client": cmd.client, "client_id": cmd.sender.id, "seq": cmd.seq,
                                "gesture": cmd.gesture, "done": False}
                self._was_playing = True
        except Rejected as err:
            self._malformed(err, self.keys.play)
        except (BusFault, RuntimeError):
            pass

    def _check_gesture(self, cmd: wire.PlayCommand) -> str:
        """The served gesture's file, if it exists, loads and ends (the watchdog must be able to end
        it), else Rejected. The peer learns ``unknown gesture 'NAME'`` (or that it loops), nothing
        more; the reason goes to the server's stderr once per name."""
        name = cmd.gesture or ""
        try:
            try:
                path = self.gestures.resolve(name)
                loops, duration = self.hand.load_motion(path)
            except UnknownGesture as err:
                self._once(f"gesture:{name}", f"refused gesture {name!r}: {err.detail}")
                raise Rejected(Malformed.BAD_GESTURE, str(err)) from None
            except (UserError, ValueError, OSError) as err:
                self._once(f"gesture:{name}", f"refused gesture {name!r}: {err}")
                raise Rejected(Malformed.BAD_GESTURE, str(UnknownGesture(name))) from None
            if loops or not duration < math.inf:
                raise Rejected(Malformed.BAD_GESTURE, f"gesture {name!r} loops forever; over the network only "
                                                      f"finite motions play (the watchdog must be able to end them)")
        except Rejected as err:
            with self._lock:
                self._rejected = {"client": cmd.client, "client_id": cmd.sender.id, "seq": cmd.seq,
                                  "reason": err.detail}
            raise
        return str(path)

    def _on_info(self, query: Any) -> None:
        info = {k: v for k, v in self.hand.info().items() if k not in INFO_HIDDEN}
        info.update(name=self.options.name, keys={"pose": self.keys.pose, "play": self.keys.play,
                                                  "state": self.keys.state, "info": self.keys.info},
                    state_hz=self.options.state_hz, watchdog_s=self.options.watchdog_s,
                    max_age_s=self.options.max_age_s, takeover=self.options.takeover,
                    insecure=self.options.insecure, gestures=self.gestures.names())
        with contextlib.suppress(Exception):     # the asker may be gone
            query.reply(self.keys.info, wire.encode(info))

    def _fresh(self, t: float | None) -> bool:
        if t is None:
            return True
        age = self.clock() - t
        if age > self.options.max_age_s:
            with self._lock:
                self.counts.stale += 1
            self._once("stale", f"dropped a command {age * 1e3:.0f} ms old (--max-age "
                                f"{self.options.max_age_s * 1e3:g} ms); further ones are counted in the state")
            return False
        if -age > FUTURE_SLACK_S:
            raise Rejected(Malformed.BAD_VALUE, f"t is {-age:.3g} s in the future (the sender's clock is off)")
        return True

    def _is_writer(self, sender: Sender) -> bool:
        writer = self._writer
        return writer is not None and hmac.compare_digest(writer.digest, sender.digest)

    def _admit(self, sender: Sender) -> bool:
        took = reason = ""
        with self._lock:
            writer = self._writer
            other = writer is not None and not self._is_writer(sender)
            if writer is None:
                self._writer = sender
                ok = True
            elif not other:
                ok = True
            elif self.options.takeover:
                self._writer = sender
                self._refusal = None
                took = f"client {_who(sender)} took over from {_who(writer)} (--takeover)"
                ok = True
            else:
                self.counts.refused += 1
                reason = (f"hand {self.options.name} is driven by client {_who(writer)}; commands from "
                          f"{_who(sender)} are refused until it releases (or serve --takeover)")
                self._refusal = {"client": sender.label, "client_id": sender.id, "reason": reason}
                ok = False
            if ok:
                self._last_command = self.clock()
                self._active = True
                self.counts.accepted += 1
        if took:
            self.say(took)
        elif reason:
            self._once(f"refused:{sender.id}", reason)
        return ok

    def _malformed(self, err: Rejected, key: str) -> None:
        with self._lock:
            self.counts.malformed[err.kind.value] += 1
        self._once(f"malformed:{err.kind.value}", f"dropped a malformed message on {key} ({err}); further "
                                                  f"{err.kind.value} messages are counted in the state")

    def _once(self, key: str, line: str) -> None:
        with self._lock:
            if key in self._said:
                return
            self._said.add(key)
        self.say(line)

    # -- what goes out (the pipe's reader thread) ------------------------------------------------------
    def _extra(self) -> dict[str, Any]:
        with self._lock:
            writer = self._writer
            return {"name": self.options.name, "writer": writer.label if writer else None,
                    "writer_id": writer.id if writer else None, "counts": self.counts.as_json(),
                    "refused": self._refusal, "rejected": self._rejected,
                    "motion": dict(self._motion) if self._motion else None}

    def _on_state(self, state: HandState) -> None:
        """A state from the loop's process: published at once; a fault or the end closes the server."""
        if self._closed.is_set():
            return
        self._note_playing()
        data = state.to_json()
        data["extra"] = self._extra()
        try:
            self._publisher.put(wire.encode(data))
        except Exception as err:   # the session is closing
            self._once("publish", f"could not publish the state: {err}")
        if state.fault is not None or state.phase == "stopped":
            if state.fault is not None:
                self.fault = BusFault(state.fault, state.fault_servo)
            self._closed.set()

    def _watch(self) -> None:
        while not self._closed.wait(WATCH_PERIOD_S):
            if self.hand.ended:          # the loop's process is gone (its last state, if any, came)
                self._closed.set()
                return
            self._watchdog()

    def _note_playing(self) -> None:
        with self._lock:
            if self._was_playing and not self.hand.playing:
                self._was_playing = False
                self._last_command = self.clock()     # the gesture it started has just ended
                if self._motion is not None:
                    self._motion["done"] = True

    def _watchdog(self) -> None:
        limit = self.options.watchdog_s
        self._note_playing()
        now = self.clock()
        with self._lock:
            writer = self._writer
            if limit <= 0 or not self._active or self.hand.playing or now - self._last_command <= limit:
                return
            self._active = False
            self._writer = None
            self._refusal = None
            self._motion = None
            self.counts.watchdog += 1
        who = f"client {_who(writer)}" if writer is not None else "any client (the last one released the hand)"
        self.say(f"watchdog: no command from {who} for {limit:g} s; holding, then ramping to rest")
        try:
            self.hand.stop()
            self.hand.pose(self._rest, self.hand.stop_ramp_s)
        except (BusFault, RuntimeError):
            pass


def _who(sender: Sender) -> str:
    return f"{sender.label} ({sender.id})"


def _say(line: str) -> None:
    """A line on stderr; a closed stderr (the terminal is gone) is not an error of the hand."""
    with contextlib.suppress(OSError, ValueError):
        print(f"handctl: serve: {line}", file=sys.stderr, flush=True)
