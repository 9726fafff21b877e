"""What a run asks of the OS around the loop: SCHED_FIFO and CPU pinning (noted, never fatal, when
refused) and the stop signals turned into a ramp to rest, each undone when the run ends."""
from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

from controller.play.end_reason import ENDING_OF

SignalHandler = Callable[[int, FrameType | None], Any] | int | None


@dataclass
class RealtimeGrant:
    """What ``enter_realtime`` changed, for ``leave_realtime`` to undo."""

    policy: tuple[int, os.sched_param] | None = None
    affinity: set[int] | None = None


def enter_realtime(priority: int, cpu: int | None, notes: list[str]) -> RealtimeGrant:
    """Ask for SCHED_FIFO at ``priority`` and pin to ``cpu`` (default: the last one); each refusal is a note."""
    grant = RealtimeGrant()
    try:
        previous = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        grant.policy = previous
        notes.append(f"realtime: SCHED_FIFO priority {priority}")
    except (AttributeError, PermissionError, OSError) as err:
        notes.append(f"realtime priority not permitted ({err}); running at normal priority")
    try:
        cpus = sorted(os.sched_getaffinity(0))
        chosen = cpu if cpu is not None else cpus[-1]
        os.sched_setaffinity(0, {chosen})
        grant.affinity = set(cpus)
        notes.append(f"pinned to CPU {chosen}")
    except (AttributeError, PermissionError, OSError, IndexError) as err:
        notes.append(f"CPU pinning not permitted ({err})")
    return grant


def leave_realtime(grant: RealtimeGrant, notes: list[str]) -> None:
    """Undo what ``enter_realtime`` changed."""
    try:
        if grant.policy is not None:
            policy, param = grant.policy
            os.sched_setscheduler(0, policy, param)
        if grant.affinity is not None:
            os.sched_setaffinity(0, grant.affinity)
    except OSError as err:
        notes.append(f"could not restore scheduling: {err}")


@dataclass
class StopSignals:
    """SIGINT/TERM/HUP/QUIT → ``request_stop(ending)`` while installed (main thread only)."""

    request_stop: Callable[[str], None]
    previous: dict[int, SignalHandler] = field(default_factory=dict)

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        names = {sig: ending.value for sig, ending in ENDING_OF.items()}

        def handler(signum: int, frame: FrameType | None) -> None:
            self.request_stop(names.get(signum, "stopped"))

        for sig in names:
            self.previous[sig] = signal.signal(sig, handler)

    def restore(self) -> None:
        for sig, old in self.previous.items():
            signal.signal(sig, old)
        self.previous.clear()
