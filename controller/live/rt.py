"""Realtime priority for a live hand's helper threads.

With ``rt`` the loop's thread runs SCHED_FIFO (``LoopConfig.rt``). Its helpers (the state thread,
the pipe of ``serve``) take the GIL too, briefly; at normal priority the OS may preempt one while
it holds it, and the loop then waits a whole time slice for the GIL (priority inversion). So with
``rt`` each helper asks for SCHED_FIFO one step below the loop: it is never preempted by ordinary
processes, and never by the loop's own priority either. Refused (no privilege): nothing changes.
"""
from __future__ import annotations

import contextlib
import os
import threading


def serving_priority(loop_priority: int, loop_cpu: int | None) -> list[str]:
    """For ``serve --rt``: SCHED_FIFO two steps below the loop and the CPUs other than the loop's, for
    every thread of this process (Zenoh's included, whether its session opened before or after) and
    so for every thread started later, which inherits both: a command is taken at once and a flood
    of them never lands on the loop's CPU. Returns notes on what was refused."""
    notes: list[str] = []
    try:
        cpus = sorted(os.sched_getaffinity(0))
        loop = loop_cpu if loop_cpu is not None else cpus[-1]
        others = set(cpus) - {loop}
        if others:
            for tid in _threads():
                with contextlib.suppress(ProcessLookupError):      # a thread that has just ended
                    os.sched_setaffinity(tid, others)
    except (AttributeError, PermissionError, OSError) as err:
        notes.append(f"serving threads not kept off the loop's CPU ({err})")
    try:
        for tid in _threads():
            with contextlib.suppress(ProcessLookupError):
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(max(1, loop_priority - 2)))
    except (AttributeError, PermissionError, OSError) as err:
        notes.append(f"realtime priority for the serving threads not permitted ({err})")
    return notes


def serving_niceness(step: int) -> bool:
    """Without ``rt``: this process's threads (Zenoh's too) ``step`` nicer than they are, so when CPUs
    are short the loop's process (started before, at the old niceness) runs first and a flood of
    messages costs the serving process's time, not the loop's. True if done."""
    try:
        for tid in _threads():
            with contextlib.suppress(ProcessLookupError):
                now = os.getpriority(os.PRIO_PROCESS, tid)
                os.setpriority(os.PRIO_PROCESS, tid, min(19, now + step))
    except (AttributeError, PermissionError, OSError):
        return False
    return True


def _threads() -> list[int]:
    """This process's threads (Linux: /proc/self/task), the calling one first; [0] elsewhere."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]
    me = threading.get_native_id()
    return [me] + [t for t in tids if t != me]


def helper_priority(loop_priority: int) -> bool:
    """Ask SCHED_FIFO at ``loop_priority - 1`` for the calling thread; True if granted."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(max(1, loop_priority - 1)))
    except (AttributeError, PermissionError, OSError):
        return False
    return True
