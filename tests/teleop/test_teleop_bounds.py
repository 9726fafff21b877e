"""Landmark clips with unbounded times or cells: a frame at t = 1e308 (a replay that would never
end), a 400-digit integer, a CSV cell over the csv module's 128 KiB. Each is one ``FILE:LINE`` line
and exit 1, before any bus is opened."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from skeleton import forward, trajectories

from controller.cli import main
from controller.teleop.frames import Clip, Frame, load_clip
from controller.teleop.layout import Side
from controller.teleop.stream import ReplayFeed

PTS = forward(trajectories(np.arange(0, 0.1, 0.02), 0))
HEADER = "t," + ",".join(f"lm{i}.{a}" for i in range(21) for a in "xyz")


def _row(t: str) -> str:
    return t + "," + ",".join(f"{v:.4f}" for v in PTS[0].reshape(-1))


def _jsonl(tmp_path: Path, times: list[str]) -> Path:
    """Frames with the times written as they are (so a 400-digit integer stays one)."""
    landmarks = json.dumps(PTS[0].round(3).tolist())
    path = tmp_path / "clip.jsonl"
    path.write_text("".join(f'{{"t": {t}, "landmarks": {landmarks}, "handedness": "Right"}}\n' for t in times))
    return path


CLIPS = {
    "t-1e308": (lambda p: _jsonl(p, ["0.0", "0.04", "1e308"]), 3, "time"),
    "t-two-days": (lambda p: _jsonl(p, ["0.0", "172800.0"]), 2, "a day"),
    "t-first-1e300": (lambda p: _jsonl(p, ["1e300"]), 1, "time"),
    "t-400-digits": (lambda p: _jsonl(p, ["0.0", "1" + "0" * 400]), 2, "finite"),
    "csv-t-1e308": (lambda p: _write(p, [HEADER, _row("0"), _row("1e308")]), 3, "time"),
    "csv-cell-200k": (lambda p: _write(p, [HEADER, _row("0"), '0.1,"' + "9" * 200_000 + '"' + ",1" * 62]), 3,
                      "KiB"),
    "csv-quote-runs-on": (lambda p: _write(p, [HEADER, _row("0"), '"' + "x" * 60_000] + ["x" * 60_000] * 3), 3,
                          "CSV"),
}


def _write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "clip.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.timeout(60)
@pytest.mark.parametrize("name", sorted(CLIPS))
@pytest.mark.parametrize("command", ["capture", "teleop"])
def test_an_unbounded_clip_is_one_line_and_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                   name: str, command: str) -> None:
    make, line, word = CLIPS[name]
    path = make(tmp_path)
    argv = [command, str(path)] + (["--out", str(tmp_path / "rec.csv")] if command == "capture" else [])
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err[-500:]
    assert err.startswith(f"{path}:{line}: ") and word in err and len(err) < 400, err[:500]
    assert not (tmp_path / "rec.csv").exists()


def test_a_days_clip_still_loads() -> None:
    frames = [Frame(0.0, PTS[0].tolist(), Side.RIGHT, 1.0, 1), Frame(86400.0, PTS[1].tolist(), Side.RIGHT, 1.0, 2)]
    clip = Clip.from_frames(frames, "<test>")
    assert ReplayFeed(clip).clip is clip


def test_a_replay_that_would_never_end_is_refused_even_from_code(tmp_path: Path) -> None:
    """A Clip built in code (not read from a file) with its last frame at t = 1e308."""
    frames = [Frame(0.0, PTS[0].tolist(), Side.RIGHT, 1.0, 1), Frame(1e308, PTS[1].tolist(), Side.RIGHT, 1.0, 2)]
    with pytest.raises(ValueError, match="a day"):
        ReplayFeed(Clip.from_frames(frames, "<test>"))
    with pytest.raises(ValueError, match="speed"):
        ReplayFeed(Clip.from_frames(frames[:1], "<test>"), speed=0.0)


def test_epoch_times_of_a_real_capture_are_fine(tmp_path: Path) -> None:
    path = _jsonl(tmp_path, ["1718000000.0", "1718000000.033", "1718000000.066"])
    clip = load_clip(path)
    assert len(clip) == 3 and abs(float(clip.t[-1] - clip.t[0]) - 0.066) < 1e-6
