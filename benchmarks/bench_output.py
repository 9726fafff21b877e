"""Writing a render: CSV rows per second (target ≥ 1 M rows/s, issue 29), beside the row-by-row
"%.6f"/"%.4f" writer it replaced (in this script, as the baseline), and the binary formats (.npz,
.parquet) written and read back, all on the same render: the 60 s, 15-channel gesture of
bench_render at 1 kHz (60,001 rows, 31 columns). Times are the best of --repeats, wall and CPU.
Run: .venv/bin/python benchmarks/bench_output.py
"""
from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import StealMeter, describe

from controller.formats import yamlio
from controller.formats.tables import TableFormat, read_table
from controller.model.hand import load_hand
from controller.model.pose import Pose
from controller.motion.gesture import parse_gesture
from controller.motion.render import csv_header, render, write_csv, write_output

ROOT = Path(__file__).resolve().parents[1]


def old_write_csv(r, out) -> None:
    """The writer before issue 29: one "%"-formatted row at a time, 4,096 rows a write."""
    n = r.t.shape[0]
    table = np.empty((n, 1 + 2 * len(r.channels)))
    table[:, 0] = r.t
    table[:, 1::2] = r.u
    table[:, 2::2] = r.theta
    row_format = ",".join(["%.6f"] + ["%.6f", "%.4f"] * len(r.channels))
    out.write(",".join(csv_header(r.channels)) + "\n")
    for start in range(0, n, 4096):
        chunk = table[start:start + 4096]
        out.write("\n".join(row_format % tuple(row) for row in chunk.tolist()))
        out.write("\n")


def best(fn, repeats: int) -> tuple[float, float]:
    """(wall s, CPU s), each the best of ``repeats``."""
    walls, cpus = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--hand", default=str(ROOT / "configs" / "hand.yaml"))
    args = ap.parse_args()
    from bench_render import sixty_second_gesture

    hand = load_hand(args.hand)
    g = parse_gesture(yamlio.loads(sixty_second_gesture(hand.channels), "bench60.yaml"), "bench60.yaml", hand)
    r = render(g, Pose(hand, g.given), rate=args.rate)
    rows = r.t.shape[0]
    meter = StealMeter().start()
    print(f"{hand.name}: {rows:,} rows x {1 + 2 * len(r.channels)} columns; {describe()}")

    old_text, new_text = io.StringIO(), io.StringIO()
    old_write_csv(r, old_text)
    write_csv(r, new_text)
    same = old_text.getvalue() == new_text.getvalue()
    mb = len(new_text.getvalue()) / 1e6
    print(f"CSV text identical to the row-by-row writer: {'yes' if same else 'NO'} ({mb:.1f} MB)")

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        def to_file(name, write, binary=True):
            path = os.path.join(tmp, name)

            def run():
                with open(path, "wb" if binary else "w", **({} if binary else {"encoding": "ascii", "newline": ""})) as fh:
                    write(fh)
            return run

        # interleaved: baseline, new, baseline, new ... so both see the same machine
        rounds = [("CSV, row-by-row writer (baseline)", to_file("old.csv", lambda fh: old_write_csv(r, fh), False)),
                  ("CSV, vectorized writer", to_file("new.csv", lambda fh: write_output(r, fh, TableFormat.CSV)))]
        for _ in range(args.repeats):
            for label, fn in rounds:
                w, c = best(fn, 1)
                old = results.get(label, (np.inf, np.inf))
                results[label] = (min(old[0], w), min(old[1], c))
        binaries = [("npz", TableFormat.NPZ)]
        try:
            import pyarrow  # noqa: F401
            binaries.append(("parquet", TableFormat.PARQUET))
        except ImportError:
            print("(.parquet skipped: the [parquet] extra, pyarrow, is not installed)")
        for suffix, fmt in binaries:
            path = os.path.join(tmp, f"r.{suffix}")
            results[f".{suffix} write"] = best(to_file(f"r.{suffix}", lambda fh, fmt=fmt: write_output(r, fh, fmt)),
                                               args.repeats)
            results[f".{suffix} read back"] = best(lambda path=path, fmt=fmt: read_table(path, fmt, 1 << 30),
                                                   args.repeats)
            results[f".{suffix} size MB"] = (os.path.getsize(path) / 1e6, 0.0)

    print(f"\n{'':36s} {'wall ms':>9s} {'CPU ms':>9s} {'k rows/s (CPU)':>15s}")
    for label, (w, c) in results.items():
        if label.endswith("size MB"):
            print(f"{label:36s} {w:9.1f}")
            continue
        print(f"{label:36s} {w * 1e3:9.1f} {c * 1e3:9.1f} {rows / c / 1e3:15.0f}")
    old_c = results["CSV, row-by-row writer (baseline)"][1]
    new_c = results["CSV, vectorized writer"][1]
    print(f"\nCSV: {rows / new_c / 1e6:.2f} M rows/s (CPU; wall {rows / results['CSV, vectorized writer'][0] / 1e6:.2f}), "
          f"{old_c / new_c:.1f}x the row-by-row writer (target >= 1 M rows/s: "
          f"{'met' if rows / new_c >= 1e6 else 'NOT met'}); {describe(meter)}")


if __name__ == "__main__":
    main()
