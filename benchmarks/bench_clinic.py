"""The clinic's numbers, each beside a same-run baseline.

- importing a 10,000-rep session log (≤ 2 s), beside ``handctl report``'s own work on the same log
  (read and check every line, summarize, the Markdown; no PNG);
- the history page of a patient with 1,000 sessions (≤ 300 ms server time), beside the database
  query alone and the patient list page;
- the live view's update rate (≥ 10 Hz): status events per second on the page's event stream during
  a session on the emulator, beside the terminal progress line's 4 per second.

    .venv/bin/python benchmarks/bench_clinic.py            # needs the [clinic-test] extra
"""
from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "clinic"))

from clinic_helpers import HAND, LONG, make_app, profile, synthetic_log  # noqa: E402

from controller.clinic import forms, records  # noqa: E402
from controller.clinic.importer import LogSummary, import_log, store  # noqa: E402
from controller.rehab.log import read_log  # noqa: E402
from controller.rehab.report import markdown, summarize  # noqa: E402


def best(fn, n: int = 5) -> float:
    """The fastest of ``n`` calls (wall seconds)."""
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def timed(fn) -> tuple[float, float]:
    """Wall and CPU seconds of one call (the CPU time says less about a busy shared machine)."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def bench_import(tmp: Path) -> None:
    log = synthetic_log(tmp / "big.jsonl", "p-big", reps=10_000)
    size = log.stat().st_size
    _, cfg = make_app(tmp / "import")
    report = min((timed(lambda: markdown(summarize(read_log(log)), png_name=None)) for _ in range(2)), key=lambda t: t[0])
    new = timed(lambda: import_log(cfg.db, log))
    again = timed(lambda: import_log(cfg.db, log))
    with open(log, "a") as fh:       # the session went on: one more event
        fh.write(json.dumps({"event": "pause", "session_s": 1.0}) + "\n")
    grown = timed(lambda: import_log(cfg.db, log))
    print(f"import of a 10,000-rep log ({size / 1e6:.1f} MB, 15 joints per rep, a trace second per rep):   wall / CPU")
    print(f"  baseline, handctl report's read + summary + Markdown of the same log: {report[0] * 1e3:7.0f} / {report[1] * 1e3:5.0f} ms")
    print(f"  clinic import, a new session:                                        {new[0] * 1e3:7.0f} / {new[1] * 1e3:5.0f} ms"
          f"  (target <= 2000 ms)")
    print(f"  clinic import, the log grown by an event (read again, row updated):  {grown[0] * 1e3:7.0f} / {grown[1] * 1e3:5.0f} ms")
    print(f"  clinic import, the same log again (its first line only):             {again[0] * 1e3:7.1f} / {again[1] * 1e3:5.1f} ms")
    cfg.db.close()


def bench_history(tmp: Path) -> None:
    client, cfg = make_app(tmp / "history")
    db = cfg.db
    pid = records.create_patient(db, "p-1000", "Many Sessions", "", profile("p-1000"), "bench")
    joints = [f"{f}.{j}" for f in ("index", "middle", "ring", "little") for j in ("mcp", "pip", "dip")] + \
             ["thumb.cmc", "thumb.mcp", "thumb.ip"]
    t0 = time.perf_counter()
    for n in range(1000):
        day = f"2026-{1 + n // 90:02d}-{1 + n % 28:02d}"
        store(db, LogSummary(key=f"k{n}", size=1, patient="p-1000", started=f"{day}T09:{n % 60:02d}:00+00:00", day=day,
                             script="cpm-fist", script_sha256="a", profile_sha256="b", planned_reps=28, reps_done=28 - n % 3,
                             ending="completed", reversals=n % 4, pauses=0, session_s=1200.0, runs=1,
                             rom={j: (0.0, 40.0 + n * 0.02) for j in joints}), f"/logs/{n}.jsonl", "bench")
    build = time.perf_counter() - t0
    from controller.clinic.history import history

    query = best(lambda: history(db, pid), 10)
    listing = best(lambda: client.get("/patients"), 10)

    def page() -> None:
        r = client.get(f"/patients/{pid}/history")
        assert r.status_code == 200 and r.text.count("<svg") == 6
    times, cpus = [], []
    for _ in range(20):
        w, c = timed(page)
        times.append(w)
        cpus.append(c)
    print(f"history of a patient with 1,000 sessions (15 joints each; {build:.1f} s to build the database):")
    print(f"  baseline, the database query alone:   {query * 1e3:6.1f} ms")
    print(f"  baseline, the patient list page:      {listing * 1e3:6.1f} ms")
    print(f"  the history page (table + 6 charts):  p50 {statistics.median(times) * 1e3:6.1f} ms, "
          f"max {max(times) * 1e3:6.1f} ms wall; p50 {statistics.median(cpus) * 1e3:6.1f} ms CPU  (target <= 300 ms)")
    client.close()
    db.close()


def bench_live(tmp: Path) -> None:
    from controller.model.hand import load_hand

    client, cfg = make_app(tmp / "live")
    hand = load_hand(HAND)
    pid = records.create_patient(cfg.db, "p-live", "", "", profile("p-live"), "bench")
    sid = records.add_script(cfg.db, LONG, forms.script_text(LONG, hand), "bench")[0]
    client.get("/live")                 # the page first: its cookie lets the stream in
    run = cfg.runs.start(pid, sid, "bench")
    try:
        time.sleep(1.0)
        count, t0 = 0, None
        with client.stream("GET", "/live/stream") as r:
            for line in r.iter_lines():
                if not line.startswith("data:"):
                    continue
                if t0 is None:
                    t0 = time.perf_counter()
                    continue
                count += 1
                if time.perf_counter() - t0 >= 5.0:
                    break
        rate = count / (time.perf_counter() - t0)
    finally:
        cfg.runs.control("stop", "bench")
        cfg.runs.shutdown(30)
    print("live view on the emulator (a session at 100 Hz in its worker):")
    print("  baseline, the terminal progress line:  4.0 updates/s")
    print(f"  the page's event stream:              {rate:4.1f} updates/s  (target >= 10)")
    assert run.ended
    client.close()
    cfg.db.close()


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        bench_import(tmp)
        bench_history(tmp)
        bench_live(tmp)


if __name__ == "__main__":
    main()
