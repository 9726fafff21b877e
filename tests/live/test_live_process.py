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


def test_a_command_with_nothing_queued_goes_down_the_pipe_from_its_own_thread_and_later_ones_merge() -> None:
    # No hand-over to the forwarding thread when nothing waits: one wake-up less on a command's way
    # to its tick. Within the gap commands queue and the pose ones merge; the forwarder sends the
    # merged one after the gap, in order after the direct one.
    import threading
    import time

    hand = HandProcess({}, 50.0)
    hand.forward_gap_s = 0.2
    sent: list[tuple[str, tuple]] = []
    hand._send = lambda *message: sent.append((threading.current_thread().name, message))  # type: ignore[method-assign]
    hand.pose({0: 10.0}, None, 1)
    assert sent == [(threading.current_thread().name, ("pose", {0: 10.0}, None, 1))]
    hand.pose({1: 20.0}, 0.5, 2)
    hand.pose({0: 30.0}, None, 3)
    assert len(sent) == 1 and len(hand._queue) == 1       # within the gap: queued, merged
    hand._forwarder.start()
    try:
        deadline = time.monotonic() + 5.0
        while len(sent) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sent[1] == ("handctl-serve-forward", ("pose", {0: 30.0, 1: 20.0}, None, 3))
        assert time.monotonic() - hand._last_sent < 5.0 and len(sent) == 2
    finally:
        with hand._cv:
            hand._stopping = True
            hand._cv.notify_all()
        hand._forwarder.join(2.0)
