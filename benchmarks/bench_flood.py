"""A malformed-message flood against `handctl serve`: the loop's missed deadlines in a window with
10,000 malformed messages (about 5,000 a second) beside a quiet window of the same length, same run.

Issue 15: the flood must not cost a single missed deadline more than the quiet window. The loop and
the emulator run at realtime priority where permitted, with feedback on every 100th tick only, so
what makes a tick late is the loop's own scheduling, the thing a flood could disturb. Run it on a
machine doing nothing else: a late tick caused by other work can land in either window. (That every
malformed message is refused, counted and kept from the loop is a test: tests/live/test_live_serve.py.)
Run: .venv/bin/python benchmarks/bench_flood.py [--runs 3]
"""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "live"))   # the serve and raw-client rig of the live tests

from live_helpers import HAND, MALFORMED, RawClient, Served  # noqa: E402

from firmware_sim import Emulator  # noqa: E402


def _realtime(pid: int) -> None:
    """The emulator beside the loop: SCHED_FIFO below it, on the CPU ``--rt`` pins the loop to."""
    with contextlib.suppress(AttributeError, PermissionError, OSError):
        os.sched_setaffinity(pid, {sorted(os.sched_getaffinity(0))[-1]})
    with contextlib.suppress(AttributeError, PermissionError, OSError):
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(5))


def one_run(tmp: Path) -> tuple[float, int, int, int]:
    """(window s, missed with the flood, missed in the quiet window, commands that reached the loop)."""
    bad = [p for _, p in MALFORMED[:-1]]
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        _realtime(emu._proc.pid)
        with Served(tmp, "--watchdog", "0", "--rt", "--feedback-every", "100", emulator=emu) as served, \
                RawClient(served.endpoint) as raw:
            raw.states.wait_for(lambda s: s["t"] > 1.0)
            before = raw.states.items[-1]
            for i in range(10_000):             # 5,000 a second: 50 messages per loop tick
                raw.pose.put(bad[i % len(bad)])
                if i % 50 == 49:
                    time.sleep(0.01)
            flooded = raw.states.wait_for(lambda s: s["extra"]["counts"]["malformed_total"] == 10_000, timeout=120)
            span = flooded["t"] - before["t"]
            quiet = raw.states.wait_for(lambda s: s["t"] >= flooded["t"] + span)
    accepted = flooded["extra"]["counts"]["accepted"]
    return span, flooded["missed"] - before["missed"], quiet["missed"] - flooded["missed"], accepted


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'run':>3} {'window s':>9} {'missed, flood':>14} {'missed, quiet':>14} {'reached loop':>13}")
    worse = 0
    for k in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            span, flood, quiet, accepted = one_run(Path(tmp))
        worse += flood > quiet
        print(f"{k + 1:3d} {span:9.2f} {flood:14d} {quiet:14d} {accepted:13d}")
    print(f"runs where the flood cost a missed deadline more than the quiet window: {worse} of {args.runs}; "
          f"load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
