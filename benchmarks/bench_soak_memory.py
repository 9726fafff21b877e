"""Memory of `handctl play` over a long run on a lossy line, beside the same run on a clean one.

Issue 26's target: 10 minutes at 300 Hz on the built-in emulator with lost and corrupt replies
grow the play process by < 5 MB. The run is the real command in its own process; its resident
memory (VmRSS) is sampled every second, and the growth is the highest sample after a warm-up (the
first ``--warmup`` seconds: imports, caches, the SDK's buffers) less the sample at its end: the
peak, because the loop turns the garbage collector back on at the end, which frees what only it
could free (memory held in reference cycles) and hides a leak from the last sample. The clean
run, one after the other in the same session, is the baseline. The play's own ``--stats`` give
the bus errors, so the growth per error is printed too.

    .venv/bin/python benchmarks/bench_soak_memory.py                  # 600 s lossy, then 600 s clean
    .venv/bin/python benchmarks/bench_soak_memory.py --seconds 90     # a quick look
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402

LOSSY = "drop:rate=0.02,at=1;crc:rate=0.01,at=1"
GESTURE = ROOT / "gestures" / "three.yaml"
TARGET_MB = 5.0


def rss_kb(pid: int) -> int | None:
    """The process's resident set in KiB, None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def soak(seconds: float, rate: float, faults: str | None, warmup: float) -> dict[str, Any]:
    """One `handctl play` run of about ``seconds`` of motion; RSS samples, stats, exit code."""
    from controller.model.hand import load_hand
    from controller.motion.load import load_motion

    motion = load_motion(GESTURE, load_hand(ROOT / "configs" / "hand.yaml"))
    loops = max(1, math.ceil(seconds / motion.duration))
    with tempfile.TemporaryDirectory() as tmp:
        stats = Path(tmp) / "stats.json"
        cmd = [sys.executable, "-m", "controller", "play", str(GESTURE), "--rate", f"{rate:g}",
               "--loop", str(loops), "--stats", str(stats)]
        if faults:
            cmd += ["--sim-faults", faults]
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        samples: list[tuple[float, int]] = []
        while proc.poll() is None:
            kb = rss_kb(proc.pid)
            if kb is not None:
                samples.append((time.monotonic() - t0, kb))
            time.sleep(1.0)
        err = proc.stderr.read() if proc.stderr is not None else ""
        out: dict[str, Any] = json.loads(stats.read_text()) if stats.exists() else {}
    out["exit_code"] = proc.returncode
    out["stderr_tail"] = err.strip().splitlines()[-2:]
    after = [kb for t, kb in samples if t >= warmup]
    out["rss_start_mb"] = after[0] / 1024 if after else math.nan
    out["rss_end_mb"] = after[-1] / 1024 if after else math.nan
    out["rss_peak_mb"] = max(after) / 1024 if after else math.nan
    out["growth_mb"] = out["rss_peak_mb"] - out["rss_start_mb"]
    half = [kb for t, kb in samples if t >= (warmup + (samples[-1][0] if samples else 0)) / 2]
    out["second_half_mb"] = (max(half) - half[0]) / 1024 if len(half) > 1 else math.nan
    return out


def row(name: str, s: dict[str, Any]) -> str:
    errors = int(s.get("bus_errors", 0))
    per = f"{1024 * 1024 * s['growth_mb'] / errors:8.0f}" if errors else f"{'-':>8}"
    return (f"{name:<6} {s.get('duration_s', math.nan):8.1f} {s.get('achieved_hz', math.nan):6.0f} "
            f"{errors:7d} {s['rss_start_mb']:9.1f} "
            f"{s['rss_end_mb']:8.1f} {s['rss_peak_mb']:8.1f} {s['growth_mb']:8.2f} {s['second_half_mb']:8.2f} {per}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="motion time of each run (default 600)")
    ap.add_argument("--rate", type=float, default=300.0, help="loop rate, Hz (default 300)")
    ap.add_argument("--faults", default=LOSSY, help=f"emulator fault spec of the lossy run (default {LOSSY!r})")
    ap.add_argument("--warmup", type=float, default=15.0, help="seconds before the growth is counted (default 15)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the clean-line run")
    args = ap.parse_args()
    print(describe())
    print(f"play {GESTURE.name} at {args.rate:g} Hz for ~{args.seconds:g} s; lossy line: {args.faults}")
    runs = [("lossy", soak(args.seconds, args.rate, args.faults, args.warmup))]
    if not args.no_baseline:
        runs.append(("clean", soak(args.seconds, args.rate, None, args.warmup)))
    print(f"{'line':<6} {'time s':>8} {'Hz':>6} {'errors':>7} {'RSS0 MB':>9} {'end MB':>8} {'peak MB':>8} "
          f"{'grow MB':>8} {'2nd half':>8} {'B/error':>8}")
    for name, s in runs:
        print(row(name, s))
    for name, s in runs:   # the stats' timings are fixed histograms (play/quantiles.py), not per-tick arrays
        print(f"{name}: {int(s.get('ticks', 0))} ticks; their timings are kept in fixed histograms "
              f"(the per-tick arrays they replace would take {3 * 8 * int(s.get('ticks', 0)) / 1e6:.1f} MB)")
    lossy = runs[0][1]
    ok = lossy["growth_mb"] < TARGET_MB and lossy.get("bus_errors", 0) > 0 and lossy["exit_code"] == 0
    print(f"target (lossy: growth < {TARGET_MB:g} MB over the run, errors counted, exit 0): "
          f"{'met' if ok else 'NOT met'}")
    for name, s in runs:
        if s["exit_code"] != 0:
            print(f"{name}: exit {s['exit_code']}: " + " | ".join(s["stderr_tail"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
