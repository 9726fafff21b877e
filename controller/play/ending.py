"""How a run on a hand ends: the signal handling that `play`, `pose`, `session` and `calibrate`
share (docs/play.md, "Endings"); the endings themselves and their exit codes are data below it
(controller/play/end_reason.py, re-exported here).

``signal_endings()`` installs handlers for SIGINT, SIGTERM, SIGHUP and SIGQUIT for the whole command
and restores the old ones after. A signal is never lost and never kills the process: while a
realtime loop runs, it goes to the loop (``listen``: ramp to rest, then torque off); while the
command waits or sets up, it raises ``Stopped`` so the command unwinds through its ``finally``
blocks; during the end itself (``quiet``) it is only recorded. ``critical()`` blocks the four
signals around writes that must not be cut in half (EEPROM, operating modes, their restore), so a
second signal cannot skip a restore either. On a hang-up whose terminal is gone, standard output
and error are pointed at /dev/null first, so the messages of the ending cannot fail on a dead tty.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from enum import Enum
from types import FrameType
from typing import TYPE_CHECKING, Any, TextIO

from controller.errors import BusFault
from controller.play.end_reason import ENDING_OF, EXIT_CODES, SIGNAL_OF, STOP_SIGNALS, Ending

__all__ = ["ENDING_OF", "EXIT_CODES", "SIGNAL_OF", "STOP_SIGNALS", "Ending", "RunOutcome", "SignalEndings",
           "Stopped", "before_motion", "critical", "is_vanished", "run_command", "run_loop", "signal_endings"]

if TYPE_CHECKING:
    from controller.play.loop import RealtimeLoop
    from controller.play.loop_config import LoopResult
    from controller.play.source import Source


class Stopped(BaseException):
    """A stop signal arrived while no loop was running. A BaseException (like KeyboardInterrupt),
    so ``except Exception`` blocks do not swallow it on its way out through the ``finally``s."""

    def __init__(self, ending: Ending) -> None:
        super().__init__(ending.value)
        self.ending = ending


class _Mode(Enum):
    RAISE = "raise"      # unwind the command (Stopped)
    LISTEN = "listen"    # hand it to a running loop
    QUIET = "quiet"      # record only: the end is under way


class SignalEndings:
    """The state behind ``signal_endings()``: which stop signal came first and how many came."""

    def __init__(self) -> None:
        self.first: Ending | None = None
        self.count = 0
        self.installed = False
        self._mode = _Mode.RAISE
        self._listener: Callable[[Ending], None] | None = None
        self._old: dict[int, Callable[[int, FrameType | None], Any] | int | None] = {}
        self._tty_fds: tuple[int, ...] = ()
        self._mask: set[int] = set()      # the thread's signal mask before install

    # -- installing ----------------------------------------------------------------------------
    def install(self) -> None:
        """The handlers, installed with the signals blocked (none comes half-way); then unblocked.
        A signal that came since the command started (``controller/cli.py`` blocks them until
        here) is only recorded here; ``run_command`` ends on it first thing (``check``)."""
        if threading.current_thread() is not threading.main_thread():
            return   # signals are the main thread's; a helper thread's run leaves them alone
        # which of stdout/stderr is a terminal, asked now: a hung-up tty no longer says it is one
        self._tty_fds = tuple(fd for fd in (1, 2) if _isatty(fd))
        self._mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        for sig in sorted(STOP_SIGNALS):
            self._old[sig] = signal.signal(sig, self._handle)
        self.installed = True
        saved, self._mode = self._mode, _Mode.QUIET
        try:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        finally:
            self._mode = saved

    def restore(self) -> None:
        if not self.installed:
            return
        signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()
        self.installed = False
        signal.pthread_sigmask(signal.SIG_SETMASK, self._mask)

    # -- what a signal does --------------------------------------------------------------------
    def _handle(self, signum: int, frame: FrameType | None) -> None:
        ending = ENDING_OF[signum]
        self.count += 1
        if self.first is None:
            self.first = ending
        if ending is Ending.HUNG_UP:
            _detach_dead_terminal(self._tty_fds)
        if self._mode is _Mode.LISTEN and self._listener is not None:
            self._listener(ending)
        elif self._mode is _Mode.RAISE:
            raise Stopped(ending)

    @contextlib.contextmanager
    def listen(self, listener: Callable[[Ending], None]) -> Iterator[None]:
        """Hand stop signals to ``listener`` (a loop's stop request) for the block. A signal that
        came before the block is handed over at once."""
        saved = self._mode, self._listener
        self._mode, self._listener = _Mode.LISTEN, listener
        try:
            if self.first is not None:
                listener(self.first)
            yield
        finally:
            self._mode, self._listener = saved

    @contextlib.contextmanager
    def quiet(self) -> Iterator[None]:
        """Only record stop signals for the block (the end is already under way)."""
        saved = self._mode
        self._mode = _Mode.QUIET
        try:
            yield
        finally:
            self._mode = saved

    def settle(self) -> None:
        """From now on only record stop signals (the run has begun: its own end handles them; a
        ``listen`` block inside hands them to the loop)."""
        self._mode = _Mode.QUIET

    def check(self) -> None:
        """Raise ``Stopped`` if a stop signal has come (for loops that poll instead of listening)."""
        if self.first is not None:
            raise Stopped(self.first)


@dataclass
class RunOutcome:
    """A run's result, kept however the run ends (an exception out of it carries the result)."""

    result: LoopResult | None = None


def run_loop(loop: RealtimeLoop, source: Source, endings: SignalEndings, outcome: RunOutcome,
             start_line: str = "") -> LoopResult | None:
    """Run ``loop`` on ``source`` with every stop signal turned into its ramp to rest; ``outcome``
    gets the result whichever way the run ends, for the command's report in its ``finally``.
    ``start_line`` (the command's "playing ..." line) is said on stderr once the signals are the
    run's, so a signal that follows the line always ends in the ramp it announces."""
    endings.settle()    # from here the run's own end handles every signal
    if start_line:
        print(start_line, file=sys.stderr)
    with endings.listen(lambda ending: loop.request_stop(ending.value)):
        try:
            outcome.result = loop.run(source)
        except BaseException as err:   # the hand is safe; the stats of the run are still reported
            outcome.result = getattr(err, "result", None)
            raise
    return outcome.result


def before_motion(ending: Ending) -> str:
    """The one line for a stop signal that came before any servo was moved."""
    return f"{ending.value} before the motion began; no servo was moved"


def is_vanished(err: BaseException) -> bool:
    """Whether a fault is the port itself going away (nothing reaches the servos any more)."""
    run = getattr(err, "result", None)
    if run is not None and Ending.of(str(getattr(run, "stop_reason", ""))) is Ending.VANISHED:
        return True
    return str(err).startswith("port vanished")


def run_command(body: Callable[[SignalEndings], int], stream: TextIO, nothing_moved: str = "") -> int:
    """The one ending path of a command that drives a hand (play, pose, session, calibrate).

    ``body(endings)`` runs with the stop signals installed and returns its exit code; it hands them
    to its loop with ``endings.listen`` (or polls ``endings.check``) once servos move. A stop signal
    before that ends the command here with its exit code and one line (``nothing_moved`` appended);
    a vanished port is one line and exit 3 (no "stopped safely": nothing could be sent). Any other
    fault propagates to the CLI (exit 3), a user error too (exit 1)."""
    with signal_endings() as endings:
        try:
            endings.check()    # a signal that came while the command was starting
            return body(endings)
        except Stopped as stop:
            print(f"handctl: {before_motion(stop.ending)}{nothing_moved}", file=stream)
            return stop.ending.exit_code
        except BusFault as err:
            if not is_vanished(err):
                raise
            print(f"handctl: {err}", file=stream)
            return Ending.VANISHED.exit_code


@contextlib.contextmanager
def signal_endings() -> Iterator[SignalEndings]:
    """Stop signals for the whole command (see the module docstring); old handlers restored after."""
    endings = SignalEndings()
    endings.install()
    try:
        yield endings
    finally:
        endings.restore()


@contextlib.contextmanager
def critical() -> Iterator[None]:
    """Block the stop signals (``pthread_sigmask``) for the block: a signal that comes meanwhile is
    delivered when it ends, so the writes inside are never cut short. Nests."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _isatty(fd: int) -> bool:
    try:
        return os.isatty(fd)
    except OSError:
        return False


def _detach_dead_terminal(fds: tuple[int, ...]) -> None:
    """After a hang-up, point ``fds`` (those of stdout/stderr that were a terminal) at /dev/null:
    the terminal is gone, and a write to it would fail (EIO) in the middle of the ending."""
    if not fds:
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        return
    try:
        for fd in fds:
            with contextlib.suppress(OSError):
                os.dup2(null, fd)
    finally:
        os.close(null)
