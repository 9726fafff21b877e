"""``--record X.npz`` / ``X.parquet`` (issue 29): the same columns as the CSV, by the same names,
as float64 (an empty present is NaN), written at the end from a spool, never held in memory."""
from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from play_fakes import FakeBus, FakeHand, ListSource, shipped_mapping

from controller.formats.tables import TableFormat
from controller.play.loop import LoopConfig, RealtimeLoop, VirtualClock
from controller.play.recorder import Recorder, events_path, record_format, record_header

ROOT = Path(__file__).resolve().parents[2]


def flex(t: float) -> list[float]:
    return [30.0 * math.sin(math.pi * min(t, 0.5))] * 15


def record(path: Path) -> tuple[Recorder, int]:
    m = shipped_mapping()
    hand = FakeHand()
    rec = Recorder(path, m.ids, hand.kinematics.u_from_theta_tick)
    loop = RealtimeLoop(hand, FakeBus(m), m, LoopConfig(rate_hz=100.0, feedback_every=3), recorder=rec,
                        clock=VirtualClock())
    result = loop.run(ListSource(flex, 0.5))
    return rec, result.stats["ticks"]


def test_record_format_by_suffix() -> None:
    assert record_format("a.NPZ") is TableFormat.NPZ
    assert record_format("a.parquet") is TableFormat.PARQUET
    assert record_format("a.csv") is TableFormat.CSV and record_format("a.log") is TableFormat.CSV
    assert events_path("run.npz") == "run.events.csv" == events_path("run.csv")


def test_npz_record_holds_the_csv_columns_as_floats(tmp_path: Path) -> None:
    rec, ticks = record(tmp_path / "rec.npz")
    _, ticks_csv = record(tmp_path / "rec.csv")
    assert rec.pending == 0
    z = np.load(tmp_path / "rec.npz")
    rows = list(csv.reader((tmp_path / "rec.csv").open()))
    header = rows[0]
    assert list(z.keys()) == header == record_header(shipped_mapping().ids)
    assert len(z["t"]) == ticks == ticks_csv == len(rows) - 1
    for j, name in enumerate(header):
        want = np.array([float(r[j]) if r[j] != "" else math.nan for r in rows[1:]])
        np.testing.assert_allclose(z[name], want, atol=6e-5, equal_nan=True)   # the CSV's 4-6 decimals
    present = z["servo4.present"]
    assert np.isnan(present).any() and (~np.isnan(present)).any()    # feedback every 3rd tick


def test_parquet_record(tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet", reason="the [parquet] extra writes .parquet records")
    _rec, ticks = record(tmp_path / "rec.parquet")
    table = pq.read_table(tmp_path / "rec.parquet")
    assert table.column_names == record_header(shipped_mapping().ids)
    assert table.num_rows == ticks


def test_play_records_npz_from_the_command_line(tmp_path: Path) -> None:
    import subprocess

    out = tmp_path / "run.npz"
    proc = subprocess.run([sys.executable, "-m", "controller", "play", str(ROOT / "gestures" / "three.yaml"),
                           "--dry-run", "--record", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    z = np.load(out)
    assert z["t"].size > 100 and np.all(np.diff(z["t"]) > 0)
    assert (tmp_path / "run.events.csv").exists()
