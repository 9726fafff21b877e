"""`handctl fit` on long recordings: wall time and peak RSS for 10^6 and 10^7 rows of a smooth motion and
10^6 rows of a busy one (a sawtooth of 500 cycles: ~1,000 corners), beside a baseline.

Each run is a fresh ``python -m controller fit`` process; its peak RSS comes from ``os.wait4``. The
baseline is the same command run from a ``git archive`` of ``--baseline REF`` (default: the commit
before fit decimated long recordings), in the same run, so both see the same machine load. The
recording is a shipped gesture's index.mcp and index.pip (rendered, slowed to N × 10 µs, plus 0.1°
noise) sampled N times, written once per N into the work directory (about 22 bytes a row: 10^7 rows stay
under fit's 256 MiB file cap). ``--rounds`` repeats every case, baseline and current in turn, and ends
each case with the ratio of their median CPU times; every line says the load average and the CPU steal
during that run (benchmarks/machine.py), since CPU time too grows on a busy shared machine. The sawtooth is index.mcp between 10° and 60°, 2 s a cycle at 1 kHz, plus
0.1° noise: its fit is bounded by the corners, not by the rows (issue 29 item 4: ≤ 10 s, ≤ 200 MB). Children get an address-space limit (``--limit-gb``) so a baseline that
runs away fails with MemoryError instead of pushing the machine into swap.

    .venv/bin/python benchmarks/bench_fit_rows.py                 # 10^6 and 10^7 rows
    .venv/bin/python benchmarks/bench_fit_rows.py --rows 1000000 --baseline HEAD~3
    .venv/bin/python benchmarks/bench_fit_rows.py --rows --sawtooth-rows 1000000 --timeout 300
    .venv/bin/python benchmarks/bench_fit_rows.py --rows 1000000 --baseline-tree /tmp/before --rounds 3
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import StealMeter, describe

ROOT = Path(__file__).resolve().parents[1]
GESTURE = "paper_fig4.yaml"


@dataclass
class Run:
    seconds: float
    peak_mb: float
    code: int
    last_line: str
    eps: str = ""            # "index.mcp 0.13%, ...": the ε column of fit's table
    cpu: float = 0.0         # user + system CPU seconds of the fit process
    machine: str = ""        # load average at the start, CPU steal during the run


def write_recording(path: Path, rows: int, seed: int = 1) -> None:
    """``GESTURE`` rendered at 1 kHz, slowed down to last ``rows`` × 10 µs (at least its own duration),
    its index.mcp and index.pip interpolated to ``rows`` samples, plus 0.1° noise."""
    from controller.model.handfile import load_hand_arg
    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.motion.render import render
    from controller.names import CHANNEL_INDEX

    hand = load_hand_arg(None)
    motion = load_motion(ROOT / "gestures" / GESTURE, hand)
    r = render(motion, Pose(hand, motion.given), rate=1000.0)
    mcp_ref = r.theta[:, CHANNEL_INDEX["index.mcp"]]
    pip_ref = r.theta[:, CHANNEL_INDEX["index.pip"]]
    own = float(r.t[-1])
    duration = max(own, rows * 1e-5)
    rng = np.random.default_rng(seed)
    chunk = 1_000_000
    with open(path, "w", encoding="ascii") as fh:
        fh.write("t,index.mcp.deg,index.pip.deg\n")
        for start in range(0, rows, chunk):
            k = np.arange(start, min(rows, start + chunk))
            t = k * (duration / (rows - 1))
            mcp = np.interp(t * (own / duration), r.t, mcp_ref) + rng.normal(0, 0.1, k.size)
            pip = np.interp(t * (own / duration), r.t, pip_ref) + rng.normal(0, 0.1, k.size)
            cells = zip(t.tolist(), mcp.tolist(), pip.tolist(), strict=True)
            fh.write("\n".join(f"{a:.6f},{b:.2f},{c:.2f}" for a, b, c in cells))
            fh.write("\n")


def write_sawtooth(path: Path, rows: int, cycles: int = 500, seed: int = 1) -> None:
    """index.mcp as a triangle wave of ``cycles`` cycles over ``rows`` samples at 1 kHz, plus 0.1° noise."""
    rng = np.random.default_rng(seed)
    chunk = 1_000_000
    period = rows / cycles                    # samples a cycle
    with open(path, "w", encoding="ascii") as fh:
        fh.write("t,index.mcp.deg\n")
        for start in range(0, rows, chunk):
            k = np.arange(start, min(rows, start + chunk))
            phase = (k / period) % 1.0
            tri = np.where(phase < 0.5, 2.0 * phase, 2.0 - 2.0 * phase)
            theta = 10.0 + 50.0 * tri + rng.normal(0, 0.1, k.size)
            fh.write("\n".join(f"{a:.6f},{b:.2f}" for a, b in zip((k * 1e-3).tolist(), theta.tolist(), strict=True)))
            fh.write("\n")


def run_fit(tree: Path, recording: Path, out: Path, limit_gb: float, timeout_s: float) -> Run:
    def limit() -> None:
        size = int(limit_gb * (1 << 30))
        resource.setrlimit(resource.RLIMIT_AS, (size, size))

    args = [sys.executable, "-m", "controller", "fit", str(recording), "--out", str(out)]
    if out.exists():
        out.unlink()
    env = dict(os.environ, PYTHONPATH=str(tree))
    load = os.getloadavg()[0]
    meter = StealMeter().start()
    start = time.perf_counter()
    proc = subprocess.Popen(args, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            preexec_fn=limit)
    deadline = start + timeout_s
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() > deadline:
            proc.kill()
            pid, status, usage = os.wait4(proc.pid, 0)
            break
        time.sleep(0.05)
    seconds = time.perf_counter() - start
    output = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
    code = os.waitstatus_to_exitcode(status)
    lines = [line for line in output.splitlines() if line.strip()]
    last = lines[-1] if lines else ""
    if seconds > timeout_s:
        last = f"killed after {timeout_s:g} s"
    first = next((line for line in lines if line.startswith(("fitted", "decimated"))), last)
    eps = ", ".join(f"{parts[0]} {parts[2]}" for parts in (line.split() for line in lines)
                    if len(parts) > 2 and parts[2].endswith("%") and "." in parts[0])
    machine = describe(meter).replace("load average ", f"load {load:.2f}→").replace("CPU steal", "steal")
    return Run(seconds, usage.ru_maxrss / 1024.0, code, first if code == 0 else last, eps,
               usage.ru_utime + usage.ru_stime, machine)


def baseline_tree(ref: str, into: Path) -> Path:
    tree = into / "baseline"
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, nargs="*", default=[1_000_000, 10_000_000],
                        help="rows of the smooth recording(s); none to skip them")
    parser.add_argument("--sawtooth-rows", type=int, nargs="*", default=[1_000_000],
                        help="rows of the sawtooth recording(s) (500 cycles); none to skip")
    parser.add_argument("--baseline", default="db6c22f", help="git ref to compare with ('' for none)")
    parser.add_argument("--baseline-tree", help="a checked-out tree to compare with instead of --baseline")
    parser.add_argument("--rounds", type=int, default=1, help="runs of each case per tree, interleaved")
    parser.add_argument("--limit-gb", type=float, default=4.0, help="address-space limit per fit process")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds before a fit is killed")
    parser.add_argument("--workdir", help="keep recordings here (default: a temporary directory)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.workdir or tmp)
        work.mkdir(parents=True, exist_ok=True)
        trees = [("current", ROOT)]
        if args.baseline_tree:
            trees.insert(0, (f"baseline {Path(args.baseline_tree).name}", Path(args.baseline_tree).resolve()))
        elif args.baseline:
            trees.insert(0, (f"baseline {args.baseline}", baseline_tree(args.baseline, Path(tmp))))
        print(f"{'rows':>10}  {'code':<22} {'wall s':>8} {'CPU s':>8} {'peak MB':>8} {'exit':>4}  first line")
        cases = [(rows, "", write_recording) for rows in args.rows]
        cases += [(rows, "sawtooth ", write_sawtooth) for rows in args.sawtooth_rows]
        for rows, label, writer in cases:
            recording = work / f"fit-{label.strip() or 'smooth'}-{rows}.csv"
            if not recording.exists():
                writer(recording, rows)
            cpu: dict[str, list[float]] = {name: [] for name, _ in trees}
            for _round in range(args.rounds):
                for name, tree in trees:
                    run = run_fit(tree, recording, work / "fitted.yaml", args.limit_gb, args.timeout)
                    print(f"{label}{rows:>10}  {name:<22} {run.seconds:>8.1f} {run.cpu:>8.2f} {run.peak_mb:>8.0f} "
                          f"{run.code:>4}  {run.last_line[:110]}", flush=True)
                    print(f"{'':>10}  {'':<22} {run.machine}" + (f"; ε (eq. 9) per channel: {run.eps}"
                                                              if run.code == 0 and run.eps else ""), flush=True)
                    if run.code == 0:
                        cpu[name].append(run.cpu)
            if len(trees) == 2 and all(cpu.values()):
                before, after = (float(np.median(cpu[name])) for name, _ in trees)
                print(f"{'':>10}  current / baseline, median CPU: {after:.2f} / {before:.2f} s = {after / before:.2f}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
