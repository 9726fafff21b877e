"""Grasp safety on the MuJoCo plant: a fist closing on a cylinder loads the tendons past the safety
threshold, play's load back-off releases (and says so in its stats), and no goal leaves the calibrated
limits; a rehab session on a finger blocked by an object reverses on load."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from controller.cli import main
from controller.play.config import load_play_setup
from controller.rehab.events import EventKind, Reversal
from controller.rehab.log import read_log
from controller.rehab.runner import SessionOptions, run_session

pytest.importorskip("mujoco", reason="the [sim] extra (mujoco) is not installed")

from firmware_sim import Emulator

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "configs" / "hand.yaml"
FIST = ROOT / "gestures" / "ten.yaml"
# across the palm, just in front of the open fingers (palm face at y = -0.01, finger bases at z ~ 0.09)
CYLINDER = "cylinder:radius=0.02,height=0.1,pos=0,-0.035,0.115"


def _play(tmp_path: Path, objects: list[str]) -> tuple[int, dict, list[str], list[list[str]], list[float]]:
    stats, record = tmp_path / "stats.json", tmp_path / "rec.csv"
    with Emulator(protocol="dynamixel", hand=HAND, plant="mujoco", objects=objects) as emu:
        code = main(["play", str(FIST), "--port", emu.port, "--stats", str(stats), "--record", str(record)])
        peak = [emu.servo(i)["load_fraction"] for i in range(1, 16)]
    with record.open() as fh:
        rows = list(csv.reader(fh))
    return code, json.loads(stats.read_text()), rows[0], rows[1:], peak


def _goals_within_limits(header: list[str], rows: list[list[str]]) -> None:
    m = load_play_setup(HAND).mapping
    for sid in m.ids:
        col = header.index(f"servo{sid}.goal")
        goals = [int(r[col]) for r in rows]
        k = m.index_of(sid)
        assert m.min_ticks[k] <= min(goals) and max(goals) <= m.max_ticks[k], sid


def _events(tmp_path: Path) -> list[dict[str, str]]:
    with (tmp_path / "rec.events.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_a_fist_without_an_object_closes_freely(tmp_path, capsys):
    code, stats, header, rows, _ = _play(tmp_path, [])
    assert code == 0 and stats["stop_reason"] == "finished"
    assert stats["backoff_events"] == 0 and stats["worst_load"] < 0.6
    _goals_within_limits(header, rows)
    assert "load back-off" not in capsys.readouterr().err and _events(tmp_path) == []


def test_a_fist_on_a_cylinder_backs_off_on_load_within_the_limits(tmp_path, capsys):
    code, stats, header, rows, _ = _play(tmp_path, [CYLINDER])
    assert code == 0 and stats["stop_reason"] == "finished"
    threshold = load_play_setup(HAND).safety.load_threshold
    assert stats["worst_load"] > threshold            # the fingers stalled on the cylinder
    assert stats["backoff_events"] >= 1               # ... and play backed off (its stats say so)
    # released: while the gesture holds its fist, the commanded long-finger angles sit well below it
    t = [float(r[0]) for r in rows]
    hold = [i for i, x in enumerate(t) if 1.6 <= x <= 2.4]
    released = []
    for ch in ("index.pip", "middle.pip", "ring.pip", "little.pip"):
        col = header.index(f"{ch}.deg")
        released.append(min(float(rows[i][col]) for i in hold))
    assert min(released) < 60.0, released              # the gesture asks ~91°
    _goals_within_limits(header, rows)
    # said, not only counted: one note line (which servos, how often, peak load), in the stats' notes too
    said = [ln for ln in capsys.readouterr().err.splitlines() if "load back-off released" in ln]
    assert len(said) == 1 and said[0].startswith("handctl: note: load back-off released servo "), said
    assert f"threshold {threshold:g}" in said[0] and "peak load" in said[0]
    assert any("load back-off released" in n for n in stats["notes"])
    # ... and recorded: FILE.events.csv has a start per back-off, at a tick time of the record
    events = _events(tmp_path)
    starts = [e for e in events if e["event"] == "backoff_start"]
    assert len(starts) == stats["backoff_events"] and all(float(e["load"]) > threshold for e in starts)
    ticks = {r[0] for r in rows}
    assert all(e["t"] in ticks for e in events)
    for e in starts:
        assert f"servo {e['servo']} ×" in said[0]


BLOCKED_SCRIPT = """
name: blocked
speed: 300
hold: 0.2
rest: 0.1
blocks:
  - name: index
    exercise: cycle
    to: {"*": 0, index.mcp: 70, index.pip: 60}
    reps: 1
"""
PROFILE = """
patient: test
rom: {"*": [0, 80], "*.pip": [0, 60], "*.dip": [0, 50]}
max_speed: 300
load_reversal: {threshold: 50%, hold: 0.2, reduce_to: 80%, stop_after: 5}
"""
# a post in front of the index finger only (index base at x = +0.033 on the right hand)
POST = "box:size=0.02,0.01,0.05,pos=0.033,-0.03,0.12"


def _session(tmp_path: Path, objects: list[str]):
    tmp_path.mkdir()
    (tmp_path / "s.yaml").write_text(BLOCKED_SCRIPT)
    (tmp_path / "p.yaml").write_text(PROFILE)
    logs = tmp_path / "logs"
    with Emulator(protocol="dynamixel", hand=HAND, plant="mujoco", objects=objects) as emu:
        code = run_session(SessionOptions(script=str(tmp_path / "s.yaml"), profile=str(tmp_path / "p.yaml"),
                                          port=emu.port, hand=str(HAND), log_dir=str(logs), keys=False))
    (log_path,) = logs.glob("*.jsonl")
    return code, read_log(log_path)


def test_a_rehab_session_on_a_blocked_finger_reverses_on_load(tmp_path):
    # the same session on the free hand: the dynamic loads of a 300°/s move stay below the threshold
    code, free = _session(tmp_path / "free", [])
    assert code == 0 and free.of(EventKind.REVERSAL, Reversal) == [] and free.end["reason"] == "completed"
    code, log = _session(tmp_path / "blocked", [POST])
    assert code == 0
    rev = log.of(EventKind.REVERSAL, Reversal)
    assert rev, "no reversal"
    assert rev[0]["joint"].startswith("index.") and rev[0]["load"] > rev[0]["threshold"] == 0.5
    assert rev[0]["angle_deg"] < 45.0                 # stopped by the post, short of the planned 60-70°
    assert log.end["reason"] == "completed"
