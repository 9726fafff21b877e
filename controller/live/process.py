"""``HandProcess``: a ``LocalHand`` in a process of its own, for ``handctl serve``.

Why a process: Zenoh calls Python for every message it delivers, and each call takes the GIL —
a flood of messages (malformed or not) would then delay the loop's ticks. In its own process the
loop shares its GIL with nothing but its own helpers; the serving process checks every message
and forwards only valid commands over a pipe.

Commands are coalesced on their way: only the newest posture matters, so pose commands that come
while the previous one is less than ``forward_gap_s`` old are merged into one (the channels of
both, the newer values, duration and ``seq`` winning) — what the loop would have made of them at
its next deadline anyway. A flood of 10,000 commands a second thus reaches the loop's process as at
most one per ``forward_gap_s``. Gestures and stops keep their order. A command that finds nothing
queued and the gap passed goes down the pipe at once, from the thread that brought it (no hand-over
to the forwarding thread on the way: one wake-up less between a command and its tick).

States come back from the loop's own reads: the loop process sends a read when one is due at
``state_hz`` — or at once when it is the first to show a new command (``seq``), a phase change or a
fault — and the serving process publishes each as it arrives (one resampling stage, not two).

The child ignores the stop signals (a Ctrl-C reaches the whole process group): the parent decides
and sends ``close`` with the ending's reason. If the parent dies, the pipe ends and the child
closes the hand all the same — ramp to rest, torque off — and says so in one line on stderr.
"""
from __future__ import annotations

import contextlib
import math
import multiprocessing
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controller.errors import BusFault, UserError
from controller.live.rt import helper_priority, serving_niceness, serving_priority
from controller.live.state import HandState
from controller.play.loop import LoopConfig, LoopResult

if TYPE_CHECKING:
    from controller.live.local import LocalHand

CHILD_SWITCH_INTERVAL_S = 0.0002
MIN_FORWARD_GAP_S = 0.001     # at most 1,000 pose commands a second reach the loop's process
MOTION_CACHE = 64             # gestures checked in the serving process, kept by file and mtime
SERVING_NICE = 5              # without rt: the serving process this much nicer than the loop's

StateListener = Callable[[HandState], None]


def summary_line(result: LoopResult) -> str:
    """The one line a served run ends with (as play's summary)."""
    s = result.stats
    return (f"handctl: {result.stop_reason}: {s['ticks']} ticks at {s['achieved_hz']:.1f} Hz "
            f"(target {s['target_hz']:g}), {s['missed_deadlines']} missed deadlines, {s['bus_errors']} bus errors; "
            f"{result.exit_action or 'no exit action'}")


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
        self._cv = threading.Condition()
        self._queue: deque[list[Any]] = deque()     # commands not yet sent (the last pose one merges)
        self._last_sent = -math.inf                  # when the last command went down the pipe
        self._stopping = False
        self._latest: HandState | None = None
        self._listeners: list[StateListener] = []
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
        self.forward_gap_s = MIN_FORWARD_GAP_S
        self.rest: dict[str, float] = {}
        self.stop_ramp_s = 1.0
        self._info: dict[str, Any] = {}
        self._model: Any = None
        self._motions: dict[tuple[str, int, int], tuple[bool, float]] = {}
        self.notes: list[str] = []     # what ``rt`` could not get for this process (said by the caller)
        self._reader = threading.Thread(target=self._read, name="handctl-serve-pipe", daemon=True)
        self._forwarder = threading.Thread(target=self._forward, name="handctl-serve-forward", daemon=True)

    # -- starting and the pipe -------------------------------------------------------------------
    def start(self) -> None:
        """Start the child and wait until its loop runs; its start-up error is raised here.

        With ``rt`` every thread of this process (Zenoh's too, if its session is open already)
        then takes its serving priority (``serving_priority``) before the pipe's reader starts, so
        the reader inherits it: at normal priority it could be preempted while it holds the GIL
        unpickling a state, and a command arriving in a Zenoh thread would wait for the GIL.
        Without ``rt`` this process becomes nicer than the loop's instead (``serving_niceness``)."""
        self._proc.start()
        self._child_conn.close()
        try:
            kind, *body = self._conn.recv()
        except (EOFError, OSError):
            self._proc.join()
            raise BusFault(f"the hand's process ended at start (exit {self._proc.exitcode})") from None
        if kind == "failed":
            self._proc.join()
            raise _rebuilt(body[0])
        self._info, channels, self.rest, self.stop_ramp_s = body
        self.channels = tuple(channels)
        self.what = str(self._info.get("bus", ""))
        self.rate_hz = float(self._info.get("rate_hz", 0.0))
        if self.rate_hz > 0:
            self.forward_gap_s = max(MIN_FORWARD_GAP_S, 0.25 / self.rate_hz)
        if self._info.get("rate_rule"):
            self.notes.append(str(self._info["rate_rule"]))
        if self._options.get("rt"):
            self.notes += serving_priority(LoopConfig().rt_priority, self._options.get("cpu"))
        else:
            serving_niceness(SERVING_NICE)
        self._reader.start()
        self._forwarder.start()

    def _read(self) -> None:
        try:
            while True:
                kind, *body = self._conn.recv()
                if kind == "state":
                    self._latest, self._playing, self._handled = body
                    for listener in list(self._listeners):
                        try:
                            listener(body[0])
                        except Exception as err:    # a listener's bug must not stop the states
                            with contextlib.suppress(OSError, ValueError):
                                print(f"handctl: warning: state listener: {type(err).__name__}: {err}",
                                      file=sys.stderr)
                elif kind == "result":
                    self.result = body[0]
                    return
        except (EOFError, OSError):
            pass
        finally:
            self._ended.set()

    def _forward(self) -> None:
        """Send queued commands, at most one per ``forward_gap_s`` (pose commands merge meanwhile).
        Sent under ``_cv``, as ``_enqueue``'s direct sends are, so the two keep the commands' order."""
        while True:
            with self._cv:
                while not self._queue and not self._stopping:
                    self._cv.wait()
                if self._stopping:
                    return
                wait = self._last_sent + self.forward_gap_s - time.monotonic()
                if wait > 0:
                    self._cv.wait(wait)
                    continue
                message = self._queue.popleft()
                try:
                    self._send(*message)
                except RuntimeError:
                    return        # the child is gone: the reader ends too
                self._last_sent = time.monotonic()

    def _enqueue(self, message: list[Any], mergeable: bool) -> None:
        if self._ended.is_set() or self._closed:
            raise RuntimeError("the hand has stopped")
        with self._cv:
            if not self._queue and not self._stopping and time.monotonic() >= self._last_sent + self.forward_gap_s:
                self._send(*message)        # nothing waits and the gap has passed: straight down the pipe
                self._last_sent = time.monotonic()
                return
            tail = self._queue[-1] if self._queue else None
            if mergeable and tail is not None and tail[0] == message[0]:
                tail[1].update(message[1])          # the channels of both, the newer values
                tail[2:] = message[2:]              # the newer duration and seq
                return
            self._queue.append(message)
            if len(self._queue) == 1:
                self._cv.notify()

    def _send(self, *message: Any) -> None:
        if self._ended.is_set() or self._closed:
            raise RuntimeError("the hand has stopped")
        with self._send_lock:
            try:
                self._sent += 1
                if message[0] == "play":
                    self._play_at = self._sent
                self._conn.send(message)
            except (OSError, ValueError):   # the child is gone
                raise RuntimeError("the hand has stopped") from None

    # -- what Server calls ------------------------------------------------------------------------
    def pose(self, joints: Mapping[int, float], duration: float | None = None, seq: int = 0) -> None:
        """Go to these angles (deg by channel index, checked by the caller); coalesced, see the module."""
        self._enqueue(["pose", dict(joints), duration, seq], mergeable=True)

    def u(self, u: Mapping[int, float], seq: int = 0) -> None:
        self._enqueue(["u", dict(u), seq], mergeable=True)

    def play(self, path: str, seq: int = 0) -> None:
        """Start the gesture file at ``path`` (checked with ``load_motion`` first); never waits."""
        self._enqueue(["play", str(path), seq], mergeable=False)

    def stop(self, seq: int = 0) -> None:
        self._enqueue(["stop", seq], mergeable=False)

    def on_state(self, listener: StateListener) -> None:
        """``listener(state)`` for every state the loop's process sends, in the pipe's reader thread."""
        self._listeners.append(listener)

    def last_state(self) -> HandState | None:
        return self._latest

    @property
    def ended(self) -> bool:
        """The loop's process has gone (its result, if it sent one, is in ``result``)."""
        return self._ended.is_set()

    @property
    def forwarded(self) -> int:
        """Commands sent to the loop's process so far (after coalescing)."""
        return self._sent

    @property
    def exitcode(self) -> int | None:
        return self._proc.exitcode

    @property
    def playing(self) -> bool:
        """A gesture is under way, or a play command the child has not taken yet."""
        with self._cv:
            queued = any(m[0] == "play" for m in self._queue)
        return queued or self._handled < self._play_at or self._playing

    def info(self) -> dict[str, Any]:
        return dict(self._info)

    def load_motion(self, path: str | Path) -> tuple[bool, float]:
        """Check the gesture file at ``path`` here, as the child will load it: (loops, duration).
        UserError if it does not load. Checked once per file version."""
        from controller.model.hand import load_hand
        from controller.motion.load import load_motion

        st = Path(path).stat()
        key = (str(path), st.st_mtime_ns, st.st_size)
        found = self._motions.get(key)
        if found is not None:
            return found
        if self._model is None:
            self._model = load_hand(self._info.get("hand"))
        motion = load_motion(str(path), self._model)
        found = (bool(getattr(motion, "loop", False)), float(getattr(motion, "duration", math.inf)))
        if len(self._motions) >= MOTION_CACHE:
            self._motions.clear()
        self._motions[key] = found
        return found

    def close(self, reason: str = "stopped") -> None:
        """Ask the child to ramp to rest and turn torque off; wait for it and its result."""
        if self._closed:
            return
        with self._cv:
            self._stopping = True
            self._queue.clear()
            self._cv.notify()
        try:
            with self._send_lock:
                self._conn.send(("close", reason))
        except (OSError, ValueError):
            pass
        self._closed = True
        self._ended.wait()
        self._proc.join()
        self._conn.close()


def _portable(err: BaseException) -> tuple[str, str, int | None]:
    """A start-up error as plain values: exceptions with their own constructors (``PortBusy``) do
    not survive pickling."""
    if isinstance(err, BusFault):
        return "bus", err.message, err.servo_id
    if isinstance(err, (UserError, ValueError)):
        return "user", str(err), None
    return "error", f"{type(err).__name__}: {err}", None


def _rebuilt(body: tuple[str, str, int | None]) -> BaseException:
    kind, message, servo = body
    if kind == "bus":
        return BusFault(message, servo)
    if kind == "user":
        return UserError(message)
    return RuntimeError(message)


@dataclass
class _ChildLink:
    """The child's end of the pipe, shared by its main thread (commands in) and its state sender."""

    conn: Any
    state_hz: float
    lock: threading.Lock = field(default_factory=threading.Lock)     # one sender at a time
    handled: int = 0                                                 # commands taken, sent with each state
    gone: bool = False                                               # the parent's end is closed


class StateGate:
    """Which reads the loop's process sends: one per ``1/state_hz``, and at once any read that is the
    first to show a new command, a phase or a fault (so a command's effect is never held back)."""

    def __init__(self, state_hz: float) -> None:
        self.period = 1.0 / state_hz
        self.slack = 0.25 * self.period      # a read this early for its slot still takes it
        self._due = -math.inf
        self._shown: tuple[int, str, str | None] | None = None

    def due(self, state: HandState, now: float) -> bool:
        shown = (state.seq, state.phase, state.fault)
        periodic = now >= self._due - self.slack
        if shown == self._shown and not periodic:
            return False
        self._shown = shown
        if periodic:     # keep to the grid of slots; after a gap (no reads), start it again
            self._due = self._due + self.period if now - self._due < self.period else now + self.period
        return True


def _child_main(conn: Any, options: dict[str, Any], state_hz: float) -> None:
    """The child: the hand, its loop, a state sender, and the pipe's commands on the main thread."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
        signal.signal(sig, signal.SIG_IGN)
    sys.setswitchinterval(CHILD_SWITCH_INTERVAL_S)
    from controller.live.local import LocalHand

    try:
        hand = LocalHand.start(**options)
    except BaseException as err:   # handed to the parent, which raises it
        with contextlib.suppress(OSError, ValueError):
            conn.send(("failed", _portable(err)))
        return
    if hand.config.rt:
        helper_priority(hand.config.rt_priority)    # this thread reads the pipe (see controller/live/rt.py)
    link = _ChildLink(conn, state_hz)
    rest = {ch: float(x) for ch, x in zip(hand.channels, hand.setup.safety.rest_pose, strict=True)}
    try:
        conn.send(("started", hand.info(), list(hand.channels), rest, float(hand.setup.safety.stop_ramp_s)))
    except (OSError, ValueError):
        link.gone = True
    gate = StateGate(state_hz)
    hand.on_state(lambda state: _send_state(hand, link, gate, state))
    reason = "hung_up" if link.gone else _take_commands(hand, link)
    with contextlib.suppress(BaseException):   # the result carries the fault
        hand.close(reason)
    result = hand.result
    try:
        with link.lock:
            conn.send(("state", hand.last_state(), False, link.handled))
            conn.send(("result", result))
    except (OSError, ValueError):
        link.gone = True
    if link.gone and result is not None:
        with contextlib.suppress(OSError, ValueError):
            print(f"handctl: serve: the serving process is gone; the hand was ended by its own process\n"
                  f"{summary_line(result)}", file=sys.stderr, flush=True)


def _send_state(hand: LocalHand, link: _ChildLink, gate: StateGate, state: HandState) -> None:
    """The loop's state thread (each read): pass the read on if the gate says so."""
    if link.gone or not gate.due(state, time.monotonic()):
        return
    try:
        with link.lock:
            link.conn.send(("state", state, hand.playing, link.handled))
    except (OSError, ValueError):
        link.gone = True          # the parent is gone; the command thread sees the pipe end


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
                return str(message[1])
            # a fault shows in the state; the parent checked the command already
            with contextlib.suppress(BusFault, RuntimeError, ValueError, UserError, OSError):
                _apply(hand, message)
            link.handled += 1
    except (EOFError, OSError):
        return "hung_up"     # the parent is gone: end safely all the same


def _apply(hand: LocalHand, message: tuple[Any, ...]) -> None:
    """One command on the hand's live source, numbered with the client's ``seq`` (what ``LocalHand``'s
    own calls do, with that number instead of the source's)."""
    from controller.model.pose import Pose

    source = hand.source
    kind = message[0]
    if kind == "pose":
        _, values, duration, seq = message
        source.set_pose(source.merged(values), duration, seq=seq)
    elif kind == "u":
        _, values, seq = message
        kin = hand.model.kinematics
        base = kin.u_from_theta_tick(source.merged({}))
        for i, x in values.items():
            base[i] = x
        source.set_pose(list(kin.theta_deg_tick(base)), None, seq=seq)
    elif kind == "play":
        _, path, seq = message
        motion = hand.load_motion(path)
        source.play(motion, Pose(hand.model, motion.given), seq=seq)
    elif kind == "stop":
        source.stop(seq=message[1])
