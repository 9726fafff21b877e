"""``Server``: a live hand (``HandProcess`` or ``LocalHand``) on Zenoh — what ``handctl serve`` runs (docs/live.md).

Commands arrive on ``handctl/NAME/cmd/pose`` and ``cmd/play`` in Zenoh's threads and are checked
there (``wire``), never in the loop's thread: a malformed message (too large, not JSON, an
unknown channel, a NaN, 1e308) is dropped, counted by kind and said once on stderr. A command
whose sender time ``t`` is older than ``max_age_s`` is dropped and counted. One client writes at a
time: another client's commands are refused with the reason in the state, until the writer
releases it (``{"release": true}``) or the watchdog frees it (``takeover``: the newest client wins).
Watchdog: no command for ``watchdog_s`` since the last one (a finite gesture counts as one until
it ends; a writer's release does not stop the count) → the hand holds what it was doing and ramps
to rest; the writer is released.
State is published at ``state_hz`` from a thread of its own; ``info`` is a queryable.
"""
from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from controller.errors import BusFault, UserError
from controller.live import wire
from controller.live.state import HandState
from controller.live.wire import Malformed, Rejected

FUTURE_SLACK_S = 1.0     # a sender time further ahead than this is a bad clock, not a command


class ServedHand(Protocol):
    """What the server needs of a hand: a ``LocalHand`` or a ``HandProcess``."""

    channels: tuple[str, ...]
    rest: dict[str, float]
    stop_ramp_s: float

    def set_pose(self, joints: Mapping[str, float], duration: float | None = None) -> Any: ...
    def set_u(self, u: Mapping[str, float]) -> Any: ...
    def play(self, motion: str, wait: bool = False) -> Any: ...
    def stop(self) -> Any: ...
    def load_motion(self, ref: str) -> Any: ...
    def last_state(self) -> HandState | None: ...
    def info(self) -> dict[str, Any]: ...

    @property
    def playing(self) -> bool: ...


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
        self.say = say or (lambda line: print(f"handctl: serve: {line}", file=sys.stderr, flush=True))
        self.clock = clock
        self.counts = Counts()
        self.fault: BusFault | None = None
        self._lock = threading.Lock()
        self._said: set[str] = set()
        self._writer: str | None = None
        self._active = False             # commanded since the hand was last sent to rest
        self._last_command = 0.0
        self._refusal: dict[str, str] | None = None
        self._rejected: dict[str, Any] | None = None
        self._motion: dict[str, Any] | None = None
        self._was_playing = False
        self._closed = threading.Event()
        self._declared: list[Any] = []
        self._publisher: Any = None
        self._thread = threading.Thread(target=self._publish_loop, name="handctl-serve-state", daemon=True)
        self._rest = dict(hand.rest)

    # -- lifetime --------------------------------------------------------------------------------
    def start(self) -> None:
        s = self.session
        self._publisher = s.declare_publisher(self.keys.state)
        self._declared = [s.declare_subscriber(self.keys.pose, self._on_pose),
                          s.declare_subscriber(self.keys.play, self._on_play),
                          s.declare_queryable(self.keys.info, self._on_info), self._publisher]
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
                    if self._writer == cmd.client:
                        self._writer = None
                        self._refusal = None      # the hand is free: nobody is refused now
                return
            if not self._admit(cmd.client):
                return
            if cmd.joints is not None:
                self.hand.set_pose({self.channels[i]: x for i, x in cmd.joints.items()}, cmd.duration)
            elif cmd.u is not None:
                self.hand.set_u({self.channels[i]: x for i, x in cmd.u.items()})
            with self._lock:
                self._motion = None
        except Rejected as err:
            self._malformed(err, self.keys.pose)
        except (BusFault, RuntimeError):
            pass           # the hand stopped: the state thread reports it

    def _on_play(self, sample: Any) -> None:
        try:
            size = len(sample.payload)
            payload = sample.payload.to_bytes() if size <= wire.MAX_PAYLOAD else b""
            cmd = wire.parse_play(payload, size)
            if not self._fresh(cmd.t):
                return
            if cmd.gesture is not None:
                self._check_gesture(cmd)   # before _admit: a bad gesture is malformed, never the hand's writer
            if not self._admit(cmd.client):
                return
            if cmd.stop:
                self.hand.stop()
                with self._lock:
                    self._motion = None
                return
            self.hand.play(cmd.gesture or "", wait=False)
            with self._lock:
                self._motion = {"client": cmd.client, "seq": cmd.seq, "gesture": cmd.gesture, "done": False}
                self._was_playing = True
        except Rejected as err:
            self._malformed(err, self.keys.play)
        except (BusFault, RuntimeError):
            pass

    def _check_gesture(self, cmd: wire.PlayCommand) -> None:
        """A library gesture that exists and ends (the watchdog must be able to end it), else Rejected;
        the client that asked learns why from the state (``Hand.connect`` raises it from ``play``)."""
        gesture = cmd.gesture or ""
        try:
            try:
                motion = self.hand.load_motion(gesture)
            except (ValueError, UserError) as err:
                raise Rejected(Malformed.BAD_GESTURE, str(err)) from None
            if motion.loop or not motion.duration < float("inf"):
                raise Rejected(Malformed.BAD_GESTURE, f"{gesture} loops forever; over the network only finite "
                                                      f"motions play (the watchdog must be able to end them)")
        except Rejected as err:
            with self._lock:
                self._rejected = {"client": cmd.client, "seq": cmd.seq, "reason": err.detail}
            raise

    def _on_info(self, query: Any) -> None:
        info = dict(self.hand.info())
        info.update(name=self.options.name, keys={"pose": self.keys.pose, "play": self.keys.play,
                                                  "state": self.keys.state, "info": self.keys.info},
                    state_hz=self.options.state_hz, watchdog_s=self.options.watchdog_s,
                    max_age_s=self.options.max_age_s, takeover=self.options.takeover)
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

    def _admit(self, client: str) -> bool:
        with self._lock:
            writer = self._writer
            if writer is None or writer == client:
                self._writer = client
            elif self.options.takeover:
                self._writer = client
                self._refusal = None
                took = f"client {client} took over from {writer} (--takeover)"
            else:
                self.counts.refused += 1
                self._refusal = {"client": client, "reason": f"hand {self.options.name} is driven by client {writer}; "
                                                             f"commands from {client} are refused until it releases "
                                                             f"(or serve --takeover)"}
                reason = self._refusal["reason"]
                took = ""
            if self._writer == client:
                self._last_command = self.clock()
                self._active = True
                self.counts.accepted += 1
                ok = True
            else:
                ok = False
        if writer is not None and writer != client:
            if ok:
                self.say(took)
            else:
                self._once(f"refused:{client}", reason)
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

    # -- what goes out (the state thread) ----------------------------------------------------------
    def _extra(self) -> dict[str, Any]:
        with self._lock:
            return {"name": self.options.name, "writer": self._writer, "counts": self.counts.as_json(),
                    "refused": self._refusal, "rejected": self._rejected,
                    "motion": dict(self._motion) if self._motion else None}

    def _publish_loop(self) -> None:
        period = 1.0 / self.options.state_hz
        due = time.monotonic()
        while not self._closed.is_set():
            state = self.hand.last_state()
            self._watchdog()
            if state is not None:
                self._publish(state)
                if state.fault is not None or state.phase == "stopped":
                    if state.fault is not None:
                        self.fault = BusFault(state.fault, state.fault_servo)
                    self._closed.set()
                    return
            due += period
            delay = due - time.monotonic()
            if delay < -period:
                due = time.monotonic()     # fell behind (a long pause): no burst of states
            elif delay > 0:
                self._closed.wait(delay)

    def _publish(self, state: HandState) -> None:
        data = state.to_json()
        data["extra"] = self._extra()
        try:
            self._publisher.put(wire.encode(data))
        except Exception as err:   # the session is closing; the next round sees _closed
            self._once("publish", f"could not publish the state: {err}")

    def _watchdog(self) -> None:
        limit = self.options.watchdog_s
        now = self.clock()
        with self._lock:
            playing = self.hand.playing
            if self._was_playing and not playing:
                self._was_playing = False
                self._last_command = now          # the gesture it started has just ended
                if self._motion is not None:
                    self._motion["done"] = True
            writer = self._writer
            if limit <= 0 or not self._active or playing or now - self._last_command <= limit:
                return
            self._active = False
            self._writer = None
            self._refusal = None
            self._motion = None
            self.counts.watchdog += 1
        who = f"client {writer}" if writer is not None else "any client (the last one released the hand)"
        self.say(f"watchdog: no command from {who} for {limit:g} s; holding, then ramping to rest")
        try:
            self.hand.stop()
            self.hand.set_pose(self._rest, duration=self.hand.stop_ramp_s)
        except (BusFault, RuntimeError):
            pass
