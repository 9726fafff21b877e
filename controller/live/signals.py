"""Stop signals in a program whose hands run in threads (``Hand.open``): every one ends safe.

Python runs signal handlers in the main thread only, and only the main thread may install them.
``Hand.open`` from the main thread (or ``Hand.handle_signals()``) installs one handler for SIGINT,
SIGTERM, SIGHUP and SIGQUIT, once per process; a signal that is ignored (``nohup``, the loop
process of ``serve``) or handled outside Python is left as it is. The handler never waits on
anything the code it interrupted may hold: it hands the signal to an ending thread and returns.
That thread ramps every open hand to rest and turns torque off (``close``; a second signal cuts
the ramps short), then sends the signal to the main thread again, whose handler now applies what
the signal did before: its default action (the process ends by it — a shell shows 130, 143, 129,
131) or the program's own handler, which then decides (Python's SIGINT handler raises
KeyboardInterrupt; a handler that returns lets the program go on, its hands closed). While the
end is under way, calls on a hand from the main thread wait for it instead of failing.

A hand opened from another thread is covered only once the main thread has installed the handler;
otherwise those signals end the process as they would without handctl, with the hand torqued (a
note says so once). A process forked from this one starts with no hands: its signals do what they
did before at once.
"""
from __future__ import annotations

import contextlib
import os
import queue
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any, Protocol

from controller.play.end_reason import ENDING_OF, STOP_SIGNALS

Handler = Callable[[int, FrameType | None], Any] | int | None
CUT_POLL_S = 0.02       # the ending thread looks for a further signal this often while hands ramp


class GuardedHand(Protocol):
    """What the ending needs of a hand (``LocalHand``)."""

    def request_stop(self, reason: str) -> None: ...

    def wait_stopped(self, timeout: float) -> bool: ...

    def close(self, reason: str = "stopped") -> None: ...


@contextlib.contextmanager
def stop_signals_blocked() -> Iterator[None]:
    """Block the stop signals in this thread for the block: a thread started inside inherits the
    mask, so those signals always go to the main thread, whose Python handler is the one to run."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class SignalGuard:
    """The process's one guard (``GUARD``); see the module docstring."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._hands: list[GuardedHand] = []
        self._previous: dict[int, Handler] = {}
        self._queue: queue.SimpleQueue[int] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._release: set[int] = set()      # the hands are safe: apply the old disposition
        self._noted = False
        self.ending: int | None = None        # the signal whose end is under way
        self.safe = threading.Event()

    @property
    def installed(self) -> bool:
        return bool(self._previous)

    # -- installing (main thread) ----------------------------------------------------------------
    def install(self) -> bool:
        """Install the handler for the stop signals not yet handled by it; False off the main thread."""
        if threading.current_thread() is not threading.main_thread():
            return False
        with stop_signals_blocked():   # none arrives half-way
            for sig in sorted(STOP_SIGNALS):
                current = signal.getsignal(sig)
                if current == self._handle or current in (signal.SIG_IGN, None) or sig in self._previous:
                    continue
                self._previous[sig] = current
                signal.signal(sig, self._handle)
        return True

    # -- hands -------------------------------------------------------------------------------------
    def register(self, hand: GuardedHand) -> None:
        if not self.install() and not self.installed and not self._noted:
            self._noted = True
            print("handctl: note: Hand.open outside the main thread: Python lets only the main thread install "
                  "signal handlers, so SIGTERM, SIGHUP and SIGQUIT would end this process with the hand "
                  "torqued; call Hand.handle_signals() in the main thread first", file=sys.stderr)
        with self._lock:
            self._hands.append(hand)
            if self._thread is None:
                with stop_signals_blocked():
                    self._thread = threading.Thread(target=self._end_loop, name="handctl-signals", daemon=True)
                    self._thread.start()

    def unregister(self, hand: GuardedHand) -> None:
        with self._lock:
            if hand in self._hands:
                self._hands.remove(hand)

    def wait_if_ending(self) -> None:
        """From the main thread during an end: wait for it (the signal's disposition follows)."""
        if self.ending is not None and threading.current_thread() is threading.main_thread():
            self.safe.wait()

    # -- a signal (main thread: only hand it over) ---------------------------------------------------
    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if signum in self._release:
            self._release.discard(signum)
            self.ending = None
            self.safe.clear()
            self._apply_previous(signum, frame)
        elif self.ending is None and not self._hands:
            self._apply_previous(signum, frame)
        else:
            self._queue.put(signum)     # reentrant-safe: a signal handler may put

    def _apply_previous(self, signum: int, frame: FrameType | None) -> None:
        previous = self._previous.get(signum, signal.SIG_DFL)
        if callable(previous):
            previous(signum, frame)
            return
        for stream in (sys.stdout, sys.stderr):     # what the program wrote, before the default action
            with contextlib.suppress(Exception):
                stream.flush()
        signal.signal(signum, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signum})
        os.kill(os.getpid(), signum)
        os._exit(128 + signum)    # not reached: the default action of a stop signal ends the process

    # -- the ending thread ---------------------------------------------------------------------------
    def _end_loop(self) -> None:
        while True:
            signum = self._queue.get()
            if self.ending is not None:
                continue      # a signal that came after the end was done: the main thread applies it
            self._end(signum)

    def _end(self, signum: int) -> None:
        self.ending = signum
        reason = ENDING_OF[signum].value
        with self._lock:
            hands = list(self._hands)
        for hand in hands:
            hand.request_stop(reason)
        for hand in hands:
            while not hand.wait_stopped(CUT_POLL_S):
                self._cut_short_on_another(hands, reason)
        for hand in hands:
            with contextlib.suppress(BaseException):   # a fault the hand's caller has not seen: it is safe
                hand.close(reason)
        self._release.add(signum)
        with contextlib.suppress(Exception):
            signal.pthread_kill(threading.main_thread().ident or 0, signum)
        self.safe.set()

    def _cut_short_on_another(self, hands: list[GuardedHand], reason: str) -> None:
        """A further stop signal while the hands ramp: skip the rest of their ramps."""
        try:
            self._queue.get_nowait()
        except queue.Empty:
            return
        for hand in hands:
            hand.request_stop(reason)

    def _after_fork_in_child(self) -> None:
        self._lock = threading.Lock()
        self._hands = []
        self._queue = queue.SimpleQueue()
        self._thread = None
        self._release = set()
        self.ending = None
        self.safe = threading.Event()


GUARD = SignalGuard()
os.register_at_fork(after_in_child=GUARD._after_fork_in_child)
