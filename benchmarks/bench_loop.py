"""Realtime loop against firmware_sim on a pty: 15 servos, sync-write + sync-read every tick.

Headline: the loop at --rate (default 500 Hz) for --seconds (default 60): share of deadlines met
(target >= 99.5 %) and p99 period error (target <= 0.5 ms). Then a search over rates (shorter runs,
--search-seconds) for the highest rate that meets both. Every run goes through the real stack:
MotionSource (gesture sampling, pose, constraints) -> slew -> mapping -> clamp -> Dynamixel driver
(dynamixel-sdk) -> pty -> emulator, and back for the feedback, safety policy included.

    .venv/bin/python benchmarks/bench_loop.py                       # 60 s at 500 Hz + rate search
    .venv/bin/python benchmarks/bench_loop.py --seconds 10 --search 200,300,400,500
    .venv/bin/python benchmarks/bench_loop.py --pin                 # emulator and loop on their own CPUs

Prints one table; ratios are achieved/target rate and p99 period error / 0.5 ms budget.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import StealMeter, describe  # noqa: E402

MET_TARGET = 0.995
P99_ERROR_BUDGET_US = 500.0


class TimedSource:
    """A looping gesture that ends after ``seconds`` of motion time."""

    def __init__(self, inner: Any, seconds: float) -> None:
        self.inner = inner
        self.seconds = seconds

    def target(self, t: float, feedback: Any) -> Any:
        return None if t > self.seconds else self.inner.target(t, feedback)


def run_loop(bus: Any, setup: Any, rate: float, seconds: float, feedback_every: int = 1,
             read_fields: Any = "default", gesture: str = "three.yaml", rt: bool = False) -> dict[str, Any]:
    """One loop run on ``bus``; returns its stats dict, with the run's CPU steal share added ("steal")."""
    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.play.loop import LoopConfig, MotionSource, RealtimeLoop

    hand = setup.hand
    motion = load_motion(ROOT / "gestures" / gesture, hand)
    source = TimedSource(MotionSource(motion, Pose(hand, motion.given), repeat=0), seconds)
    kwargs: dict[str, Any] = {"rate_hz": rate, "feedback_every": feedback_every, "rt": rt, "handle_signals": False}
    if read_fields != "default":
        kwargs["read_fields"] = read_fields
    # measure the motion, not the ramps
    setup.safety = dataclasses.replace(setup.safety, on_finish="stay", at_exit="hold", startup_speed_dps=300.0)
    loop = RealtimeLoop(hand, bus, setup.mapping, LoopConfig(**kwargs), safety=setup.safety_policy())
    meter = StealMeter().start()
    stats = dict(loop.run(source).stats)
    stats["steal"] = meter.share()
    return stats


def open_emulated(protocol: str = "dynamixel", wire_timing: bool = False, baud: int = 1_000_000,
                  pin: bool = False, rt: bool = False) -> tuple[Any, Any, Any]:
    """(emulator, bus, setup) for the default hand of ``protocol``; close with ``close_emulated``."""
    from controller.bus import open_bus
    from controller.play.config import load_play_setup
    from firmware_sim import Emulator

    hand = ROOT / "configs" / ("hand.yaml" if protocol == "dynamixel" else "hand-feetech.yaml")
    setup = load_play_setup(hand)
    emu = Emulator(protocol=protocol, hand=hand, wire_timing=wire_timing, baud=baud).start()
    if pin:
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) >= 2:
            os.sched_setaffinity(emu._proc.pid, {cpus[0]})
            os.sched_setaffinity(0, {cpus[-1]})
    if rt:   # the emulator stands in for servo firmware, which does not share a CPU with anyone
        try:
            os.sched_setscheduler(emu._proc.pid, os.SCHED_FIFO, os.sched_param(10))
        except (AttributeError, PermissionError, OSError) as err:
            print(f"bench: emulator realtime priority not permitted ({err})")
    bus = open_bus(protocol, emu.port, baud, list(setup.mapping.ids), hand=setup.hand, warn=lambda m: None)
    return emu, bus, setup


def close_emulated(emu: Any, bus: Any) -> None:
    try:
        bus.close()
    finally:
        emu.stop()


class _Sink:
    def write(self, text: str) -> int:
        return len(text)


def null_bus(mapping: Any) -> Any:
    """An in-process bus that answers at once (a dry-run bus writing nowhere): the same loop without
    I/O shows the scheduler's own jitter on this machine, for comparison."""
    from controller.play.target import DryRunBus

    return DryRunBus(mapping, out=_Sink())


def verdict(stats: dict[str, Any]) -> bool:
    return stats["deadlines_met_fraction"] >= MET_TARGET and stats["period_error_us"]["p99"] <= P99_ERROR_BUDGET_US


def row(label: str, stats: dict[str, Any]) -> str:
    s = stats
    return (f"{label:<14} {s['target_hz']:7.0f} {s['achieved_hz']:9.1f} {s['achieved_hz'] / s['target_hz']:6.3f} "
            f"{100 * s['deadlines_met_fraction']:8.2f}% {s['period_error_us']['p50']:8.1f} "
            f"{s['period_error_us']['p99']:8.1f} {s['period_error_us']['p99'] / P99_ERROR_BUDGET_US:6.2f} "
            f"{s['tick_work_us']['p50']:8.0f} {s['tick_work_us']['p99']:8.0f} {s['bus_errors']:5d} "
            f"{100 * (s.get('steal') or 0.0):5.1f}%  {'meets' if verdict(s) else 'misses'}")


HEADER = (f"{'run':<14} {'target':>7} {'achieved':>9} {'ratio':>6} {'met':>9} {'err p50':>8} {'err p99':>8} "
          f"{'/0.5ms':>6} {'work p50':>8} {'work p99':>8} {'errs':>5} {'steal':>6}  verdict\n"
          f"{'':<14} {'Hz':>7} {'Hz':>9} {'':>6} {'':>9} {'us':>8} {'us':>8} {'':>6} {'us':>8} {'us':>8}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the headline run (default 60)")
    ap.add_argument("--rate", type=float, default=500.0, help="headline rate, Hz (default 500)")
    ap.add_argument("--search", default="100,200,300,400,500,600,800",
                    help="rates to try for the highest that meets the targets ('' to skip)")
    ap.add_argument("--search-seconds", type=float, default=10.0)
    ap.add_argument("--protocol", choices=("dynamixel", "feetech"), default="dynamixel")
    ap.add_argument("--pin", action="store_true", help="pin the emulator and the loop to different CPUs")
    ap.add_argument("--rt", action="store_true",
                    help="SCHED_FIFO for the loop (its --rt) and for the emulator process (noted if refused)")
    args = ap.parse_args(argv)

    emu, bus, setup = open_emulated(args.protocol, pin=args.pin, rt=args.rt)
    try:
        print(f"bench_loop: {args.protocol}, 15 servos, sync-write + sync-read (position, load, temperature) every "
              f"tick, against firmware_sim on {emu.port}; {describe()} on "
              f"{os.cpu_count()} CPUs{', pinned' if args.pin else ''}")
        print(f"targets: >= {100 * MET_TARGET:.1f}% of deadlines met, p99 period error <= {P99_ERROR_BUDGET_US:.0f} us")
        print(HEADER)
        baseline = run_loop(null_bus(setup.mapping), setup, args.rate, min(args.seconds, 10.0), rt=args.rt)
        print(row("no bus, 10 s" if args.seconds >= 10 else f"no bus, {args.seconds:g} s", baseline), flush=True)
        headline = run_loop(bus, setup, args.rate, args.seconds, rt=args.rt)
        print(row(f"{args.seconds:g} s", headline), flush=True)
        best = None
        rates = [float(x) for x in args.search.split(",") if x.strip()]
        for rate in rates:
            stats = run_loop(bus, setup, rate, args.search_seconds, rt=args.rt)
            print(row(f"search {args.search_seconds:g} s", stats), flush=True)
            if verdict(stats):
                best = max(best or 0.0, rate)
        if rates:
            print(f"highest rate meeting both targets: {best:g} Hz" if best else
                  "no searched rate meets both targets on this machine now")
        print(f"headline {args.rate:g} Hz for {args.seconds:g} s: {'MEETS' if verdict(headline) else 'MISSES'} the targets "
              f"({100 * headline['deadlines_met_fraction']:.2f}% met, p99 period error "
              f"{headline['period_error_us']['p99']:.0f} us)")
    finally:
        close_emulated(emu, bus)
    return 0


if __name__ == "__main__":
    sys.exit(main())
