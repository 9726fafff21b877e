"""Every way a run ends (``Ending``), its exit code, and the stop signals that mean one: data that
the loop, its config and result, the signal handling (controller/play/ending.py) and live/ read,
kept below all of them."""
from __future__ import annotations

import signal
from enum import Enum

from controller.errors import EXIT_BUS_FAULT, EXIT_INVALID, EXIT_OK


class Ending(str, Enum):
    """Every way a run ends. The value is the word the summary line and the stats JSON use."""

    FINISHED = "finished"          # the motion (or session) is over
    STOPPED = "stopped"            # asked to stop: a session's 'q', ``request_stop``
    INTERRUPTED = "interrupted"    # SIGINT (Ctrl-C)
    TERMINATED = "terminated"      # SIGTERM
    HUNG_UP = "hung_up"            # SIGHUP: the terminal closed, the ssh connection dropped
    QUIT = "quit"                  # SIGQUIT (Ctrl-\)
    FAULT = "fault"                # a bus or servo fault stopped the hand
    VANISHED = "vanished"          # the port itself went away (adapter unplugged)
    ERROR = "error"                # an unexpected exception (a bug): the hand is made safe first

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self]

    @property
    def by_signal(self) -> bool:
        return self in SIGNAL_OF.values()

    @classmethod
    def of(cls, reason: str) -> Ending:
        """The ending a loop's ``stop_reason`` names (an unknown word is an error ending)."""
        try:
            return cls(reason)
        except ValueError:
            return cls.ERROR


EXIT_CODES: dict[Ending, int] = {
    Ending.FINISHED: EXIT_OK,
    Ending.STOPPED: EXIT_OK,
    Ending.INTERRUPTED: 128 + signal.SIGINT,     # 130
    Ending.TERMINATED: 128 + signal.SIGTERM,     # 143
    Ending.HUNG_UP: 128 + signal.SIGHUP,         # 129
    Ending.QUIT: 128 + signal.SIGQUIT,           # 131
    Ending.FAULT: EXIT_BUS_FAULT,
    Ending.VANISHED: EXIT_BUS_FAULT,
    Ending.ERROR: EXIT_INVALID,
}

# The signals that end a run, and the ending each one means.
SIGNAL_OF: dict[Ending, signal.Signals] = {
    Ending.INTERRUPTED: signal.SIGINT,
    Ending.TERMINATED: signal.SIGTERM,
    Ending.HUNG_UP: signal.SIGHUP,
    Ending.QUIT: signal.SIGQUIT,
}
ENDING_OF: dict[int, Ending] = {int(sig): ending for ending, sig in SIGNAL_OF.items()}
STOP_SIGNALS: frozenset[int] = frozenset(ENDING_OF)
