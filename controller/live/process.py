"""``HandProcess``: a ``LocalHand`` in a process of its own, for ``handctl serve``.

Why a process: Zenoh calls Python for every message it delivers, and each call takes the GIL —
a flood of messages (malformed or not) would then delay the loop's ticks. In its own process the
loop shares its GIL with nothing but its own helpers; the serving process checks every message
and forwards only valid commands over a pipe. States come back at the serving rate.

The child ignores the stop signals (a Ctrl-C reaches the whole process group): the parent decides
and sends ``close`` with the ending's reason. If the parent dies, the pipe ends and the child
closes the hand all the same: ramp to rest, torque off.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import signal
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from controller.errors import BusFault
from controller.live import checks
from controller.live.rt import helper_priority, serving_priority
from controller.live.state import HandState
from controller.play.loop import LoopConfig, LoopResult

if TYPE_CHECKING:
    from controller.live.local import LocalHand

CHILD_SWITCH_INTERVAL_S = 0.0002


class HandProcess:
    """The part of a live hand that ``Server`` uses, with the hand's loop in a child process."""

    def __init__(self, options: Mapping[str, Any], state_hz: float) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_child_main, args=(child, dict(options), state_hz), name="handctl-loop",
                                 daemon=False)
        self._child_conn = child
        self._options = dict(options)
        self._send_lock = threading.Lock()
        self._latest: HandState | None = None
        self._playing = False
        self._sent = 0           # commands sent to the child
        self._handled = 0        # ... of which it had taken when it sent its last state
        self._play_at = 0        # the number of the last play command
        self.result: LoopResult | None = None
        self._ended = threading.Event()
        self._closed = False
        self.channels: tuple[str, ...] = ()
        self.what = ""
        self.rate_hz = 0.0
        self.rest: dict[str, float] = {}
        self.stop_ramp_s = 1.0
        self._info: dict[str, Any] = {}
        self._model: Any = None
        self.notes: list[str] = []     # what ``rt`` could not get for this process (said by the caller)
        self._reader = threading.Thread(target=self._read, name="handctl-serve-pipe", daemon=True)

    # -- starting and the pipe -------------------------------------------------------------------
    def start(self) -> None:
        """Start the child and wait until its loop runs; its start-up error is raised here.

        With ``rt`` this process then takes its serving priority (``serving_priority``) before the
        pipe's reader starts, so the reader inherits it: at normal priority it could be preempted
        while it holds the GIL unpickling a state, and a command arriving in a Zenoh thread (at
        realtime priority) would wait for the GIL a whole time slice."""
        self._proc.start()
        self._child_conn.close()
        try:
            kind, *body = self._conn.recv()
        except EOFError:
            self._proc.join()
            raise BusFault(f"the hand's process ended at start (exit {self._proc.exitcode})") from None
        if kind == "failed":
            self._proc.join()
            raise body[0]
        self._info, channels, self.rest, self.stop_ramp_s = body
        self.channels = tuple(channels)
        self.what = str(self._info.get("bus", ""))
        self.rate_hz = float(self._info.get("rate_hz", 0.0))
        if self._options.get("rt"):
            self.notes = serving_priority(LoopConfig().rt_priority, self._options.get("cpu"))
        self._reader.start()

    def _read(self) -> None:
        try:
            while True:
                kind, *body = self._conn.recv()
                if kind == "state":
                    self._latest, self._playing, self._handled = body
                elif kind == "result":
                    self.result = body[0]
                    return
        except (EOFError, OSError):
            pass
        finally:
            self._ended.set()

    def _send(self, *message: Any) -> None:
        if self._ended.is_set() or self._closed:
            raise RuntimeError("the hand has stopped")
        with self._send_lock:
            try:
                self._sent += 1
                if message[0] == "play":
                    self._play_at = self._sent
                self._conn.send(message)
            except (OSError, ValueError) as err:   # the child is gone
                raise RuntimeError(f"the hand has stopped ({err})") from None

    # -- what Server calls ------------------------------------------------------------------------
    def set_pose(self, joints: Mapping[str, float], duration: float | None = None) -> None:
        checks.joint_command(joints, self.channels)
        self._send("pose", dict(joints), checks.duration(duration))

    def set_u(self, u: Mapping[str, float]) -> None:
        checks.u_command(u, self.channels)
        self._send("u", dict(u))

    def play(self, motion: str, wait: bool = False) -> None:
        """Start a gesture by name or path (checked with ``load_motion`` first); never waits."""
        self._send("play", motion)

    def stop(self) -> None:
        self._send("stop")

    def last_state(self) -> HandState | None:
        return self._latest

    @property
    def playing(self) -> bool:
        """A gesture is under way, or a play command the child has not taken yet."""
        return self._handled < self._play_at or self._playing

    def info(self) -> dict[str, Any]:
        return dict(self._info)

    def load_motion(self, ref: str) -> Any:
        """Check a gesture here (the same resolution the child uses); returns the Motion."""
        from controller.live.local import load_live_motion
        from controller.model.hand import load_hand

        if self._model is None:
            self._model = load_hand(self._info.get("hand"))
        return load_live_motion(ref, self._model)

    def close(self, reason: str = "stopped") -> None:
        """Ask the child to ramp to rest and turn torque off; wait for it and its result."""
        if self._closed:
            return
        try:
            with self._send_lock:
                self._conn.send(("close", reason))
        except (OSError, ValueError):
            pass
        self._closed = True
        self._ended.wait()
        self._proc.join()
        self._conn.close()


@dataclass
class _ChildLink:
    """The child's end of the pipe, shared by its main thread (commands in) and its state sender."""

    conn: Any
    state_hz: float
    lock: threading.Lock = field(default_factory=threading.Lock)     # one sender at a time
    done: threading.Event = field(default_factory=threading.Event)   # the sender stops
    handled: int = 0                                                 # commands taken, sent with each state


def _child_main(conn: Any, options: dict[str, Any], state_hz: float) -> None:
    """The child: the hand, its loop, a state sender, and the pipe's commands on the main thread."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
        signal.signal(sig, signal.SIG_IGN)
    sys.setswitchinterval(CHILD_SWITCH_INTERVAL_S)
    from controller.live.local import LocalHand

    try:
        hand = LocalHand.start(**options)
    except BaseException as err:   # handed to the parent, which raises it
        conn.send(("failed", err))
        return
    if hand.config.rt:
        helper_priority(hand.config.rt_priority)    # this thread reads the pipe (see controller/live/rt.py)
    link = _ChildLink(conn, state_hz)
    rest = {ch: float(x) for ch, x in zip(hand.channels, hand.setup.safety.rest_pose, strict=True)}
    conn.send(("started", hand.info(), list(hand.channels), rest, float(hand.setup.safety.stop_ramp_s)))
    sender = threading.Thread(target=_send_states, args=(hand, link), name="handctl-state-out", daemon=True)
    sender.start()
    reason = _take_commands(hand, link)
    with contextlib.suppress(BaseException):   # the result carries the fault
        hand.close(reason)
    time.sleep(1.5 / state_hz)   # let the sender pass on the final state
    link.done.set()
    sender.join()
    try:
        with link.lock:
            conn.send(("state", hand.last_state(), False, link.handled))
            conn.send(("result", hand.result))
    except (OSError, ValueError):
        pass


def _send_states(hand: LocalHand, link: _ChildLink) -> None:
    """The state sender's thread: each new state to the parent at the serving rate, until `done`."""
    if hand.config.rt:
        helper_priority(hand.config.rt_priority)
    period = 1.0 / link.state_hz
    last = None
    while not link.done.wait(period):
        state = hand.last_state()
        if state is not None and state is not last:
            last = state
            with link.lock:
                link.conn.send(("state", state, hand.playing, link.handled))


def _take_commands(hand: LocalHand, link: _ChildLink) -> str:
    """Carry out the parent's commands until it says close (its reason), the pipe ends ("hung_up")
    or the loop ends on its own ("stopped": the fault shows in the state)."""
    conn = link.conn
    try:
        while True:
            if not conn.poll(0.1):
                if not hand._thread.is_alive():
                    return "stopped"      # the loop ended (a fault): the parent sees it in the state
                continue
            message = conn.recv()
            kind = message[0]
            if kind == "close":
                return message[1]
            try:
                if kind == "pose":
                    hand.set_pose(message[1], message[2])
                elif kind == "u":
                    hand.set_u(message[1])
                elif kind == "play":
                    hand.play(message[1], wait=False)
                elif kind == "stop":
                    hand.stop()
            except (BusFault, RuntimeError, ValueError):
                pass    # a fault shows in the state; the parent checked the command already
            link.handled += 1
    except (EOFError, OSError):
        return "hung_up"     # the parent is gone: end safely all the same
