"""`handctl serve` under load: command → first state showing it, and a flood of valid commands.

Two measurements, each with a baseline from the same run:

- ``latency``: from ``set_pose`` in the client to the first state the client receives whose ``seq``
  is that command's (the client's own clock only), ``Hand.connect`` to a serve at ``--state-hz``
  (default 200), beside the same on a local ``Hand.open`` (no network, no serving process) at the
  same loop rate. Commands every 40-60 ms, random phase against the loop. Target: p99 <= one state
  period + 3 ms; a command also waits for the loop's next deadline (up to one loop period), which
  is the same on both paths.
- ``flood``: the loop's missed deadlines while a peer sends 10,000 valid commands a second for
  ``--seconds``, beside a quiet window of the same length before and after it (no ``--rt``).
  Target: the flood window misses <= 1 % of its ticks.

    .venv/bin/python benchmarks/bench_serve.py                      # both, default rates
    .venv/bin/python benchmarks/bench_serve.py latency --rates 100,500 --n 300
    .venv/bin/python benchmarks/bench_serve.py flood --seconds 5 --runs 3
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests" / "live"))   # the serve and raw-client rig of the live tests

from live_helpers import HAND, RawClient, Served  # noqa: E402
from machine import StealMeter, describe  # noqa: E402

from firmware_sim import Emulator  # noqa: E402


def _realtime(pid: int, priority: int) -> None:
    """A process of the rig (the emulator, this client) at SCHED_FIFO, every thread; ignored if refused."""
    import contextlib

    with contextlib.suppress(OSError):
        for tid in os.listdir(f"/proc/{pid}/task"):
            with contextlib.suppress(OSError):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(q * len(s) + 0.999999) - 1))] * 1e3


class FirstState:
    """on_state callback: the perf_counter time of the first state with seq >= each awaited one."""

    def __init__(self) -> None:
        self.waiting: dict[int, float] = {}
        self.seen: dict[int, float] = {}
        self._lock = threading.Lock()

    def expect(self, seq: int) -> None:
        with self._lock:
            self.waiting[seq] = 0.0

    def __call__(self, state: Any) -> None:
        t = time.perf_counter()
        with self._lock:
            for seq in [s for s in self.waiting if s <= state.seq]:
                del self.waiting[seq]
                self.seen[seq] = t


def drive(hand: Any, n: int) -> list[float]:
    """``n`` commands 40-60 ms apart; the time from each to the first state showing it."""
    first = FirstState()
    hand.on_state(first)
    hand.set_pose({"index.mcp": 20.0})
    time.sleep(1.0)
    sent: dict[int, float] = {}
    rng = random.Random(1)
    for k in range(n):
        t = time.perf_counter()
        seq = hand.set_pose({"index.mcp": 20.0 + 0.4 * ((k + 1) % 2)})
        first.expect(seq)
        sent[seq] = t
        time.sleep(rng.uniform(0.04, 0.06))
    time.sleep(0.3)
    return [first.seen[s] - t for s, t in sent.items() if s in first.seen]


def latency(rates: list[float], n: int, state_hz: float, rt: bool) -> None:
    from controller import Hand

    print(f"command -> first state showing it, --state-hz {state_hz:g} (target p99 <= "
          f"{1e3 / state_hz + 3:.1f} ms){'; --rt, and the emulator and this client at SCHED_FIFO' if rt else ''}")
    print(f"{'rate':>6} {'path':>7} {'loop Hz':>7} {'n':>4} {'p50 ms':>7} {'p90 ms':>7} {'p99 ms':>7} {'max ms':>7} "
          f"{'p99 ok':>6}")
    for rate in rates:
        for path in ("local", "remote"):
            if path == "local":
                with Hand.open(rate_hz=rate, rt=rt) as hand:
                    loop_hz = float(hand.info().get("rate_hz", rate))
                    lat = drive(hand, n)
            else:
                with tempfile.TemporaryDirectory() as tmp, Emulator(protocol="dynamixel", hand=HAND) as emu:
                    if rt:
                        _realtime(emu._proc.pid, 5)
                    with Served(Path(tmp), "--watchdog", "0", "--rate", f"{rate:g}", "--state-hz", f"{state_hz:g}",
                                "--max-age", "1", *(["--rt"] if rt else []), emulator=emu) as served, \
                            Hand.connect(served.endpoint, name="h1", timeout_s=30) as hand:
                        if rt:
                            _realtime(os.getpid(), 40)
                        loop_hz = float(hand.info().get("rate_hz", rate))   # serve may raise it (--state-hz)
                        try:
                            lat = drive(hand, n)
                        finally:
                            if rt:
                                _normal(os.getpid())
            ok = pct(lat, 0.99) <= 1e3 / state_hz + 3
            print(f"{rate:>6g} {path:>7} {loop_hz:>7g} {len(lat):>4} {pct(lat, 0.5):>7.2f} {pct(lat, 0.9):>7.2f} "
                  f"{pct(lat, 0.99):>7.2f} {max(lat) * 1e3:>7.2f} {'yes' if ok else 'NO':>6}", flush=True)


def _normal(pid: int) -> None:
    import contextlib

    for tid in os.listdir(f"/proc/{pid}/task"):
        with contextlib.suppress(OSError):
            os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))


def _window(raw: RawClient, seconds: float, flood_with: list[str] | None) -> tuple[int, float, int]:
    """(missed deadlines, loop seconds, messages sent) over one window; ``flood_with``: the command
    line of the flooding peer (a process of its own), None for a quiet window."""
    start = raw.states.items[-1]
    sent = 0
    if flood_with is None:
        time.sleep(seconds)
    else:
        run = subprocess.run(flood_with, capture_output=True, text=True, timeout=seconds + 60)
        sent = int(run.stdout.split()[-1]) if run.returncode == 0 else 0
    time.sleep(0.2)
    end = raw.states.items[-1]
    return end["missed"] - start["missed"], end["t"] - start["t"], sent


def flood_child(endpoint: str, token: str, per_s: int, seconds: float) -> None:
    """The flooding peer: valid commands at ``per_s`` for ``seconds``, then the count on stdout."""
    import zenoh

    from controller.live.net import open_session

    session = open_session(connect=[endpoint])
    pub = session.declare_publisher("handctl/h1/cmd/pose", congestion_control=zenoh.CongestionControl.BLOCK)
    payloads = [json.dumps({"joints": {"index.mcp": 10.0 + i, "middle.pip": 20.0}, "seq": i, "token": token,
                            "client": "flood"}).encode() for i in range(1, 21)]
    time.sleep(0.5)
    sent = 0
    t0 = time.monotonic()
    while (now := time.monotonic()) - t0 < seconds:
        due = int((now - t0) * per_s)
        while sent < due:
            pub.put(payloads[sent % len(payloads)])
            sent += 1
        time.sleep(0.005)
    session.close()
    print(sent)


def flood(seconds: float, runs: int, per_s: int, rt: bool, sender_nice: int) -> None:
    print(f"missed deadlines: quiet / {per_s:,} valid commands a second / quiet, {seconds:g} s windows"
          f"{', --rt' if rt else ', no --rt'}; the flooding peer a process of its own at nice {sender_nice} "
          f"(target: flood <= 1 % of its ticks)")
    print(f"{'run':>3} {'rate':>5} {'quiet before':>13} {'flood':>13} {'quiet after':>13} {'sent/s':>8} "
          f"{'accepted':>9} {'forwarded':>9}")
    for k in range(runs):
        with tempfile.TemporaryDirectory() as tmp, Emulator(protocol="dynamixel", hand=HAND) as emu:
            if rt:
                _realtime(emu._proc.pid, 5)
            args = ["--watchdog", "0", "--max-age", "5"] + (["--rt"] if rt else [])
            with Served(Path(tmp), *args, emulator=emu) as served, RawClient(served.endpoint) as raw:
                raw.states.wait_for(lambda s: s["t"] > 2.0)
                child = ["nice", "-n", str(sender_nice), sys.executable, __file__, "--flood-child", served.endpoint,
                         raw.token, str(per_s), f"{seconds:g}"]
                rows = [_window(raw, seconds, None), _window(raw, seconds, child), _window(raw, seconds, None)]
                accepted = raw.states.items[-1]["extra"]["counts"]["accepted"]
            stats = served.stats()
        cells = [f"{m:>4} {100 * m / max(1, span * stats['target_hz']):5.2f} %" for m, span, _ in rows]
        print(f"{k + 1:>3} {stats['target_hz']:>5g} {cells[0]:>13} {cells[1]:>13} {cells[2]:>13} "
              f"{rows[1][2] / seconds:>8.0f} {accepted:>9} {stats['serve'].get('forwarded', '-'):>9}", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", nargs="?", choices=("latency", "flood", "both"), default="both")
    ap.add_argument("--rates", default="100,500", help="loop rates for latency (Hz)")
    ap.add_argument("--n", type=int, default=200, help="commands per path and rate (latency)")
    ap.add_argument("--state-hz", type=float, default=200.0)
    ap.add_argument("--seconds", type=float, default=5.0, help="length of each flood window")
    ap.add_argument("--runs", type=int, default=2, help="flood runs")
    ap.add_argument("--per-s", type=int, default=10_000, help="valid commands a second in the flood")
    ap.add_argument("--sender-nice", type=int, default=0, help="flood: the niceness of the flooding peer")
    ap.add_argument("--flood-child", nargs=4, help=argparse.SUPPRESS)
    ap.add_argument("--rt", action="store_true",
                    help="serve --rt (Hand.open(rt=True)), the emulator (and the latency client) at SCHED_FIFO")
    args = ap.parse_args()
    if args.flood_child:
        endpoint, token, per_s, seconds = args.flood_child
        flood_child(endpoint, token, int(per_s), float(seconds))
        return 0
    steal = StealMeter().start()
    print(describe())
    if args.what in ("latency", "both"):
        latency([float(r) for r in args.rates.split(",")], args.n, args.state_hz, args.rt)
    if args.what in ("flood", "both"):
        flood(args.seconds, args.runs, args.per_s, args.rt, args.sender_nice)
    print(f"during the run: {describe(steal)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
