"""``HandProcess`` (the loop of ``handctl serve`` in a process of its own) on the built-in emulator."""
from __future__ import annotations

import contextlib
import os

import pytest

from controller.live.process import HandProcess, StateGate
from controller.live.state import HandState


def _fifo_permitted() -> bool:
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, *old)
    except (AttributeError, PermissionError, OSError):
        return False
    return True


@pytest.mark.skipif(not _fifo_permitted(), reason="SCHED_FIFO is not permitted here")
def test_with_rt_the_pipe_reader_runs_at_the_serving_priority() -> None:
    # The reader unpickles the loop's states while holding the GIL; at normal priority it can be
    # preempted there, and a command's Zenoh thread (at the serving priority) waits for the GIL.
    policy, param, cpus = os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0)
    hand = HandProcess({"rt": True}, 50.0)
    try:
        hand.start()
        reader = hand._reader.native_id
        assert reader is not None
        assert os.sched_getscheduler(reader) == os.SCHED_FIFO, getattr(hand, "notes", None)
        assert os.sched_getparam(reader).sched_priority == os.sched_getparam(0).sched_priority
        assert os.sched_getaffinity(reader) == os.sched_getaffinity(0)
    finally:
        with contextlib.suppress(BaseException):
            hand.close()
        for tid in [int(t) for t in os.listdir("/proc/self/task")]:   # every thread took the serving priority
            with contextlib.suppress(OSError):
                os.sched_setscheduler(tid, policy, param)
                os.sched_setaffinity(tid, cpus)


def _state(seq: int = 0, phase: str = "running") -> HandState:
    return HandState(t=0.0, joints={}, commanded={}, goals={}, present={}, load={}, temperature_c={}, seq=seq,
                     phase=phase)


def test_the_state_gate_passes_one_read_per_period_and_at_once_a_new_command():
    gate = StateGate(50.0)             # reads every 10 ms (a 100 Hz loop), states every 20 ms
    passed = [k for k in range(20) if gate.due(_state(), k * 0.010)]
    assert passed == list(range(0, 20, 2))
    gate = StateGate(50.0)
    assert gate.due(_state(1), 0.000)
    assert not gate.due(_state(1), 0.010)
    assert gate.due(_state(2), 0.011)            # the first read showing command 2 goes at once
    assert gate.due(_state(2, "stopped"), 0.012)   # and the end
