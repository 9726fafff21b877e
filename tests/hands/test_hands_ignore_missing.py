"""`--ignore-missing` on every command that loads a gesture for a hand (validate, plot, view, sequence,
session; render and play have their own tests): without it a channel the hand lacks is one error
naming it; with it the tracks are dropped with a warning, as on play and render."""
from __future__ import annotations

from pathlib import Path

import pytest

from controller.cli import main

ROOT = Path(__file__).resolve().parents[2]
SPREAD = ROOT / "gestures" / "abduction" / "spread.yaml"       # abduction only: the default hand lacks it
MISSING = "channel index.abd: the hand handctl-default-dynamixel has no such joint"


def _run(args: list[str], capsys) -> tuple[int, str]:
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def _both(args: list[str], capsys) -> tuple[tuple[int, str], tuple[int, str]]:
    return _run(args, capsys), _run([*args, "--ignore-missing"], capsys)


def test_validate(capsys) -> None:
    (code, out), (code_i, out_i) = _both(["validate", str(SPREAD)], capsys)
    assert code == 1 and MISSING in out
    assert code_i == 0 and "warning: little.abd skipped" in out_i and "ok (gesture)" in out_i


def test_plot(tmp_path: Path, capsys) -> None:
    pytest.importorskip("matplotlib")
    png = tmp_path / "p.png"
    (code, out), (code_i, out_i) = _both(["plot", str(SPREAD), "--out", str(png)], capsys)
    assert code == 1 and MISSING in out
    assert code_i == 0 and png.stat().st_size > 0 and "skipped" in out_i


def test_view_loads_the_gesture_with_the_flag(capsys) -> None:
    (code, out), (_code_i, out_i) = _both(["view", str(SPREAD), "--for", "0.1", "--port", "18731"], capsys)
    assert code == 1 and MISSING in out
    assert MISSING not in out_i and "skipped" in out_i      # past the gesture (then the [view] extra, if absent)


def test_sequence_steps(capsys) -> None:
    (code, out), (code_i, out_i) = _both(["sequence", "spread", "--library", str(SPREAD.parent)], capsys)
    assert code == 1 and MISSING in out
    assert code_i == 0 and "hold       spread" in out_i


def test_session_gesture_blocks(tmp_path: Path, capsys) -> None:
    script = tmp_path / "s.yaml"
    script.write_text(f"name: s\ndescription: d\nblocks:\n  - name: b\n    gesture: {SPREAD}\n    reps: 1\n",
                      encoding="utf-8")
    args = ["session", str(script), "--profile", str(ROOT / "profiles" / "healthy.yaml"), "--check"]
    (code, out), (code_i, out_i) = _both(args, capsys)
    assert code == 1 and MISSING in out
    assert code_i == 0 and "block 1 'b' (gesture)" in out_i


def test_a_sequence_file_played_with_the_flag_skips_in_its_steps_too(tmp_path: Path, capsys) -> None:
    seq = tmp_path / "seq.yaml"
    seq.write_text(f"name: q\nsequence:\n  - {SPREAD}\n", encoding="utf-8")
    (code, out), (code_i, _out_i) = _both(["render", str(seq), "--out", str(tmp_path / "r.csv")], capsys)
    assert code == 1 and MISSING in out
    assert code_i == 0           # the step was loaded inside render's --ignore-missing, not reset by it
