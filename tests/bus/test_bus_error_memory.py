"""Bus errors cost no memory: a failed read leaves nothing behind once it is handled.

The realtime loop runs with the garbage collector off (docs/play.md), so an exception that keeps
itself alive through a reference cycle (error → traceback → a frame whose local is the error) is
never freed during a run, with everything those frames held: about 15 KB per lost reply, 87 MB in
a 90 s soak on a lossy line. Each failed read here runs with the collector off, as in the loop;
afterwards a collection must find next to nothing unreachable, and the memory traced across the
reads must stay within a small bound per error.
"""
from __future__ import annotations

import gc
import tracemalloc

import pytest

from controller.bus import open_bus
from controller.bus.base import BusError, StateField

IDS = list(range(1, 16))
FIELDS = (StateField.POSITION, StateField.LOAD, StateField.TEMPERATURE)
LOSSY = "drop:rate=0.04;crc:rate=0.02;truncate:rate=0.01;garbage:rate=0.01"
ERRORS = 300                  # failed reads per case
BYTES_PER_ERROR = 1024        # traced growth allowed per failed read (it was ~15,000)


def _read_until_errors(bus, errors: int) -> int:
    """Sync-read until ``errors`` reads failed; returns how many reads it took."""
    failed = reads = 0
    while failed < errors:
        reads += 1
        try:
            bus.read_states(IDS, FIELDS)
        except BusError as err:
            assert err.servo_id is not None or err.partial is not None
            failed += 1
        assert reads < 100 * errors, "the faults do not fail reads"
    return reads


@pytest.mark.parametrize("protocol, fast", [("dynamixel", True), ("dynamixel", False), ("feetech", None)],
                         ids=["dynamixel-fast", "dynamixel-each", "feetech"])
def test_failed_reads_leave_no_cycles_and_no_growth(emulator, protocol, fast):
    emu = emulator(protocol, ids=IDS)
    model = "XL330-M288" if protocol == "dynamixel" else "STS3215"
    kw = {"fast_read": fast} if protocol == "dynamixel" else {}
    with open_bus(protocol, emu.port, 1_000_000, IDS, models=model, warn=lambda m: None, **kw) as bus:
        if protocol == "dynamixel":
            assert bus.fast_read is fast
        emu.inject(LOSSY)
        was_enabled = gc.isenabled()
        gc.collect()
        gc.disable()                      # as in the realtime loop
        tracemalloc.start()
        try:
            _read_until_errors(bus, 20)   # warm-up: caches, the SDK's buffers
            before, _ = tracemalloc.get_traced_memory()
            _read_until_errors(bus, ERRORS)
            after, _ = tracemalloc.get_traced_memory()
            unreachable = gc.collect()    # what only a collection could free: cycles
        finally:
            tracemalloc.stop()
            if was_enabled:
                gc.enable()
        emu.clear_faults()
    assert unreachable < ERRORS // 10, f"{unreachable} objects in cycles after {ERRORS} failed reads"
    assert after - before < ERRORS * BYTES_PER_ERROR, (
        f"{(after - before) / ERRORS:.0f} bytes per failed read stay allocated")


def test_the_loop_on_a_lossy_line_keeps_no_cycles_per_error():
    """The whole tick (read, retry, partial states, safety, feedback) on the built-in emulator at
    300 Hz with lost and corrupt replies: a collection in the loop's thread, with the collector
    still off, finds next to nothing the run's errors left behind."""
    import threading
    from pathlib import Path

    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.play.config import load_play_setup
    from controller.play.loop import LoopConfig, MotionSource, RealtimeLoop
    from controller.play.target import target_bus

    root = Path(__file__).resolve().parents[2]
    setup = load_play_setup(root / "configs" / "hand.yaml")
    motion = load_motion(root / "gestures" / "three.yaml", setup.hand)
    faults = "drop:rate=0.02,at=0.5;crc:rate=0.01,at=0.5"
    seen: dict[str, int] = {}
    with target_bus(setup.hand, setup.mapping, None, None, None, sim_faults=faults) as (bus, _):
        loop = RealtimeLoop(setup.hand, bus, setup.mapping, LoopConfig(rate_hz=300, handle_signals=False),
                            safety=setup.safety_policy())

        def probe(_feedback: object) -> None:
            errors = bus.stats.errors
            if "start" not in seen and errors > 0:
                gc.collect()                       # the loop froze what was there; this clears the rest
                seen["start"] = errors
            elif "start" in seen and "unreachable" not in seen and errors - seen["start"] >= 150:
                seen["errors"] = errors - seen["start"]
                seen["unreachable"] = gc.collect()
                seen["enabled"] = gc.isenabled()
                loop.request_stop()

        loop.on_feedback = probe
        timer = threading.Timer(60.0, loop.request_stop)   # a bound, should the faults not come
        timer.start()
        try:
            result = loop.run(MotionSource(motion, Pose(setup.hand, motion.given), repeat=1000))
        finally:
            timer.cancel()
    assert result.stop_reason == "stopped" and "unreachable" in seen, (result.stop_reason, seen)
    assert seen["enabled"] is False                       # measured as the loop runs: collector off
    assert seen["unreachable"] < seen["errors"] // 10, seen
