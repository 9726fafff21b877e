"""`handctl play` at 300 Hz on a lossy line: 1 % of the replies dropped, 0.5 % corrupted.

Issue 12's target: for 10 minutes on the built-in emulator with
``--sim-faults 'drop:rate=0.01;crc:rate=0.005'`` the run meets >= 99 % of its deadlines, never stops,
sends no goal outside the calibrated limits, and counts its lost and retried replies. The same
run on a clean line (no faults) is the baseline, measured in the same session, one after the
other. Each run is the real command in its own process (`python -m controller play`, the
default hand: 15 Dynamixel servos), with --record (every goal is checked against the servo's
calibrated limits afterwards) and --stats.

    .venv/bin/python benchmarks/bench_lossy.py                  # 600 s lossy, then 600 s clean
    .venv/bin/python benchmarks/bench_lossy.py --seconds 30     # a quick look
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import StealMeter, describe  # noqa: E402

LOSSY = "drop:rate=0.01;crc:rate=0.005"
MET_TARGET = 0.99
GESTURE = ROOT / "gestures" / "three.yaml"


def goals_outside_limits(record: Path, hand: str | None) -> int:
    """Goals in ``record`` outside their servo's calibrated limits (must be 0)."""
    from controller.play.config import load_play_setup
    from controller.play.recorder import goals_outside_limits as outside

    return outside(record, load_play_setup(hand).mapping.limits())


def play(seconds: float, rate: float, faults: str | None, hand: str | None) -> dict[str, Any]:
    """One `handctl play` run of about ``seconds``; its stats plus exit code, bad goals and steal."""
    from controller.model.hand import load_hand
    from controller.motion.load import load_motion

    motion = load_motion(GESTURE, load_hand(hand) if hand else load_hand(ROOT / "configs" / "hand.yaml"))
    loops = max(1, math.ceil(seconds / motion.duration))
    with tempfile.TemporaryDirectory() as tmp:
        stats, record = Path(tmp) / "stats.json", Path(tmp) / "record.csv"
        cmd = [sys.executable, "-m", "controller", "play", str(GESTURE), "--rate", f"{rate:g}",
               "--loop", str(loops), "--stats", str(stats), "--record", str(record)]
        if hand:
            cmd += ["--hand", hand]
        if faults:
            cmd += ["--sim-faults", faults]
        meter = StealMeter().start()
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        steal = meter.share()
        if not stats.exists():
            raise SystemExit(f"play wrote no stats (exit {proc.returncode}):\n{proc.stderr}")
        out = json.loads(stats.read_text())
        out["exit_code"] = proc.returncode
        out["goals_outside_limits"] = goals_outside_limits(record, hand)
        out["steal"] = steal
        out["stderr_tail"] = proc.stderr.strip().splitlines()[-3:]
    return out


def row(name: str, s: dict[str, Any]) -> str:
    stopped = "no" if s["stop_reason"] == "finished" else f"yes ({s['stop_reason']}: {s.get('fault')})"
    return (f"{name:<7} {s['duration_s']:8.1f} {s['achieved_hz']:8.1f} {100 * s['deadlines_met_fraction']:8.2f} "
            f"{stopped:<5} {s.get('lost_replies', 0):7d} {s.get('retried_reads', 0):8d} "
            f"{s.get('recovered_replies', 0):9d} {s.get('partial_reads', 0):8d} {s['goals_outside_limits']:6d} "
            f"{100 * (s['steal'] or 0):6.2f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="motion time of each run (default 600)")
    ap.add_argument("--rate", type=float, default=300.0, help="loop rate, Hz (default 300)")
    ap.add_argument("--faults", default=LOSSY, help=f"emulator fault spec of the lossy run (default {LOSSY!r})")
    ap.add_argument("--hand", help="hand config (default: configs/hand.yaml)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the clean-line run")
    args = ap.parse_args()
    print(describe())
    print(f"play {GESTURE.name} at {args.rate:g} Hz for ~{args.seconds:g} s; lossy line: {args.faults}")
    runs = [("lossy", play(args.seconds, args.rate, args.faults, args.hand))]
    if not args.no_baseline:
        runs.append(("clean", play(args.seconds, args.rate, None, args.hand)))
    print(f"{'line':<7} {'time s':>8} {'Hz':>8} {'met %':>8} {'stop':<5} {'lost':>7} {'retried':>8} "
          f"{'recovered':>9} {'partial':>8} {'bad':>6} {'steal%':>6}")
    for name, s in runs:
        print(row(name, s))
    lossy = runs[0][1]
    ok = (lossy["deadlines_met_fraction"] >= MET_TARGET and lossy["stop_reason"] == "finished"
          and lossy["goals_outside_limits"] == 0 and lossy.get("lost_replies", 0) > 0)
    print(f"target (lossy: >= {100 * MET_TARGET:g} % met, no stop, no goal outside limits, losses counted): "
          f"{'met' if ok else 'NOT met'}")
    for name, s in runs:
        if s["exit_code"] != 0:
            print(f"{name}: exit {s['exit_code']}: " + " | ".join(s["stderr_tail"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
