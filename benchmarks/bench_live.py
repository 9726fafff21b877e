"""Live control latency: from ``set_pose`` in the caller to the goal's sync write on the bus.

Two paths, side by side in one run, at each loop rate (default 100 and 500 Hz):
- ``local`` (the baseline): ``Hand.open`` in this process, ``set_pose`` from the main thread;
- ``remote``: ``handctl serve``'s pieces (HandProcess + Server on Zenoh, loopback, scouting off)
  in a process of its own, ``Hand.connect`` here — client → Zenoh → serve → pipe → loop.

Each command moves index.mcp by 0.4° (one slew step even at 500 Hz), so the first write whose goal
for servo 4 equals the new one is the command's write; a tap between the loop and the bus stamps
every write (perf_counter: CLOCK_MONOTONIC, one clock for every process on the machine). Commands
go out every 40-60 ms (random phase against the loop). Target: p99 <= one loop period + 2 ms.

    .venv/bin/python benchmarks/bench_live.py                  # 150 commands per path and rate
    .venv/bin/python benchmarks/bench_live.py --n 300 --rates 100,200,500 --rt
"""
from __future__ import annotations

import argparse
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import StealMeter, describe  # noqa: E402

SERVO = 4                       # index.mcp's first tendon servo in configs/hand.yaml
BASE, STEP = 20.0, 0.4          # degrees


class GoalTap:
    """Between the loop and the bus: stamps each goal write (after it returns) with servo SERVO's goal.
    ``path``: append ``t goal`` lines there (the remote path: the loop runs in another process)."""

    def __init__(self, path: str | None = None) -> None:
        self.path = path
        self.bus: Any = None
        self.writes: list[tuple[float, int]] = []
        self._fh: Any = None

    def __call__(self, bus: Any) -> GoalTap:
        self.bus = bus
        if self.path:
            # line-buffered and open for the whole run: the loop's process ends with os._exit
            self._fh = open(self.path, "a", buffering=1)  # noqa: SIM115
        return self

    def _stamp(self, goals: Any) -> None:
        t = time.perf_counter()
        goal = goals.get(SERVO)
        if goal is None:
            return
        if self._fh is not None:
            self._fh.write(f"{t:.9f} {goal}\n")
        else:
            self.writes.append((t, goal))

    def write_goals(self, goals: Any) -> None:
        self.bus.write_goals(goals)
        self._stamp(goals)

    def write_prepared(self, prepared: Any) -> None:
        self.bus.write_prepared(prepared)
        self._stamp(prepared.goals)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "bus":   # unpickling asks before bus is set
            raise AttributeError(name)
        return getattr(self.bus, name)


def goal_of(deg: float) -> int:
    from controller.play.config import load_play_setup

    setup = load_play_setup()
    theta = [0.0] * 15
    theta[3] = deg
    goals, _ = setup.mapping.clamp(setup.mapping.goal_ticks(theta))
    return goals[setup.mapping.index_of(SERVO)]


def drive(hand: Any, n: int) -> list[tuple[float, int]]:
    """Send ``n`` commands alternating BASE and BASE+STEP; (send time, expected goal) each."""
    goals = {BASE: goal_of(BASE), BASE + STEP: goal_of(BASE + STEP)}
    assert goals[BASE] != goals[BASE + STEP]
    hand.set_pose({"index.mcp": BASE})
    time.sleep(1.0)
    sent = []
    rng = random.Random(1)
    for k in range(n):
        deg = BASE + STEP * ((k + 1) % 2)
        t = time.perf_counter()
        hand.set_pose({"index.mcp": deg})
        sent.append((t, goals[deg]))
        time.sleep(rng.uniform(0.04, 0.06))
    time.sleep(0.2)
    return sent


def latencies(sent: list[tuple[float, int]], writes: list[tuple[float, int]]) -> list[float]:
    out = []
    j = 0
    for t, goal in sent:
        while j < len(writes) and writes[j][0] < t:
            j += 1
        k = j
        while k < len(writes) and writes[k][1] != goal:
            k += 1
        if k < len(writes):
            out.append(writes[k][0] - t)
    return out


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(q * len(s) + 0.999999) - 1))] * 1e3


def run_local(rate: float, n: int, rt: bool) -> tuple[list[float], int]:
    from controller import Hand

    tap = GoalTap()
    with Hand.open(rate_hz=rate, wrap_bus=tap, rt=rt) as hand:
        sent = drive(hand, n)
        missed = hand.state().missed
    return latencies(sent, tap.writes), missed


def serve_child(rate: float, endpoint: str, tap_path: str, rt: bool) -> None:
    """The remote path's server: what `handctl serve` runs, with a tap on the bus."""
    from controller.live.net import open_session
    from controller.live.process import HandProcess
    from controller.live.server import ServeOptions, Server

    sys.setswitchinterval(0.0002)
    hand = HandProcess({"rate_hz": rate, "wrap_bus": GoalTap(tap_path), "rt": rt}, 50.0)
    hand.start()
    session: Any = open_session(listen=[endpoint])
    server = Server(hand, ServeOptions(name="bench", listen=(endpoint,), watchdog_s=0.0, max_age_s=1.0), session)
    server.start()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print("ready", flush=True)
    while not stop.wait(0.1) and not server.wait(0):
        pass
    server.close()
    session.close()
    hand.close()


def run_remote(rate: float, n: int, rt: bool, tmp: Path) -> tuple[list[float], int]:
    from controller import Hand

    tap_path = tmp / f"tap-{rate:g}.txt"
    tap_path.unlink(missing_ok=True)
    port = 17500 + int(rate) % 400
    endpoint = f"tcp/127.0.0.1:{port}"
    child = subprocess.Popen([sys.executable, __file__, "--serve-child", str(rate), endpoint, str(tap_path)]
                             + (["--rt"] if rt else []), stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        with Hand.connect(endpoint, name="bench", timeout_s=20) as hand:
            sent = drive(hand, n)
            missed = hand.state().missed
    finally:
        child.send_signal(signal.SIGTERM)
        child.wait(timeout=60)
    writes = []
    for line in tap_path.read_text().splitlines():
        t, g = line.split()
        writes.append((float(t), int(g)))
    return latencies(sent, writes), missed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=150, help="commands per path and rate")
    ap.add_argument("--rates", default="100,500")
    ap.add_argument("--rt", action="store_true", help="SCHED_FIFO for the loop (noted by the loop if refused)")
    ap.add_argument("--serve-child", nargs=3, metavar=("RATE", "ENDPOINT", "TAP"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve_child:
        rate, endpoint, tap = args.serve_child
        serve_child(float(rate), endpoint, tap, args.rt)
        return 0
    import tempfile

    steal = StealMeter().start()
    print(describe())
    print(f"{'rate':>6} {'path':>7} {'n':>4} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'target':>7} "
          f"{'p99 ok':>6} {'missed':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        for rate in (float(r) for r in args.rates.split(",")):
            target = 1e3 / rate + 2.0
            for name in ("local", "remote"):
                lat, missed = (run_local(rate, args.n, args.rt) if name == "local"
                               else run_remote(rate, args.n, args.rt, Path(tmp)))
                p99 = pct(lat, 0.99)
                print(f"{rate:>6g} {name:>7} {len(lat):>4} {pct(lat, 0.5):>7.2f} {p99:>7.2f} {max(lat) * 1e3:>7.2f} "
                      f"{target:>7.2f} {'yes' if p99 <= target else 'NO':>6} {missed:>6}", flush=True)
    print(f"during the run: {describe(steal)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
