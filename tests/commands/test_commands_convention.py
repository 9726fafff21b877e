"""One convention on the command line (docs/cli.md): every command that writes a file refuses to
overwrite it without ``--force``; ``--dry-run`` prints what it would do; a bad flag prints its own
subcommand's usage; every CSV handctl writes opens in numpy and pandas without options."""
from __future__ import annotations

import csv
import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

from controller.cli import main

ROOT = Path(__file__).resolve().parents[2]
ONE = str(ROOT / "gestures" / "one.yaml")
HOPEJR = str(ROOT / "configs" / "hopejr-right.yaml")

# (id, argv with {out}, the file it writes); each writes on the first run
WRITERS = [
    ("render-csv", ["render", ONE, "--out", "{out}"], "out.csv"),
    ("render-npz", ["render", ONE, "--out", "{out}"], "out.npz"),
    ("plot", ["plot", ONE, "--rate", "20", "--out", "{out}"], "out.png"),
    ("plot-recording", ["plot", "{recording}", "--out", "{out}"], "out.png"),
    ("export-mjcf", ["export", "mjcf", "--out", "{out}"], "out.xml"),
    ("export-lerobot", ["export", "lerobot", "--hand", HOPEJR, "--out", "{out}"], "out.json"),
    ("sequence-render", ["sequence", "one two", "--render", "{out}"], "out.csv"),
    ("sequence-out", ["sequence", "one two", "--out", "{out}"], "out.yaml"),
    ("pose-goals-json", ["pose", "index.mcp=40", "--dry-run", "--goals-json", "{out}"], "out.json"),
    ("mirror", ["mirror", str(ROOT / "configs" / "hand.yaml"), "--out", "{out}"], "out.yaml"),
    ("play-record", ["play", ONE, "--dry-run", "--record", "{out}"], "out.csv"),
    ("fit", ["fit", "{recording}", "--out", "{out}"], "out.yaml"),
    ("calibrate", ["calibrate", "--ids", "4", "--yes", "--out", "{out}"], "out.calibration.yaml"),
]
if importlib.util.find_spec("imageio") is not None and importlib.util.find_spec("mujoco") is not None:
    WRITERS.append(("render-video", ["render", ONE, "--rate", "4", "--video", "{out}"], "out.gif"))


def _argv(template: list[str], out: Path, recording: Path) -> list[str]:
    return [a.format(out=out, recording=recording) for a in template]


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    path = tmp_path / "recording.csv"
    assert main(["render", ONE, "--rate", "50", "--out", str(path)]) == 0
    return path


@pytest.mark.parametrize(("argv", "name"), [pytest.param(a, n, id=i) for i, a, n in WRITERS])
def test_every_writing_command_refuses_to_overwrite_without_force(tmp_path, capsys, recording, argv, name):
    out = tmp_path / name
    assert main(_argv(argv, out, recording)) == 0
    assert out.exists()
    out.write_bytes(b"the user's file\n")
    capsys.readouterr()
    assert main(_argv(argv, out, recording)) == 1
    err = capsys.readouterr().err
    assert "exists; refusing to overwrite it (add --force" in err, err
    assert out.read_bytes() == b"the user's file\n"
    for side in tmp_path.iterdir():     # a sidecar (events file, calibration) is held to the same rule
        if side != out and side.name.startswith("out.") and side.suffix != out.suffix:
            side.unlink()
    assert main([*_argv(argv, out, recording), "--force"]) == 0
    assert out.read_bytes() != b"the user's file\n"


def test_pose_dry_run_without_goals_json_says_what_it_would_do(capsys):
    assert main(["pose", "index.mcp=40", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "dry run" in out and "index.mcp" in out and "40.00" in out and "servo" in out, out


def test_pose_dry_run_to_standard_output_json_stays_json(capsys):
    import json

    assert main(["pose", "index.mcp=40", "--dry-run", "--goals-json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["joints"]["index.mcp"] == pytest.approx(40.0, abs=1e-9)


@pytest.mark.parametrize(("argv", "usage"), [
    (["render", ONE, "--bogus"], "usage: handctl render"),
    (["export", "mjcf", "--out", "x.xml", "--bogus"], "usage: handctl export"),
    (["import", "orca", "dir", "--out", "x.yaml", "--bogus"], "usage: handctl import orca"),
    (["clinic", "history", "--patient", "p", "--bogus"], "usage: handctl clinic history"),
])
def test_a_bad_flag_prints_its_subcommands_usage(capsys, argv, usage):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(usage), err
    assert "unrecognized arguments: --bogus" in err


def test_calibrates_old_force_limits_point_at_tension(capsys):
    # --force N,N once set calibrate's tension limits; it now only lets the file be replaced
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--force", "8,12,18", "--yes"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: 8,12,18 (tension limits are --tension 8,12,18;" in err, err


def _csv_writers(tmp_path: Path) -> list[Path]:
    """Every CSV the commands write (capture's: tests/teleop/test_teleop_capture.py)."""
    render, seq, rec = tmp_path / "render.csv", tmp_path / "seq.csv", tmp_path / "rec.csv"
    assert main(["render", ONE, "--out", str(render)]) == 0
    assert main(["sequence", "one two", "--render", str(seq)]) == 0
    assert main(["play", ONE, "--dry-run", "--record", str(rec)]) == 0
    return [render, seq, rec, tmp_path / "rec.events.csv"]


def test_every_csv_opens_in_numpy_without_options(tmp_path):
    for path in _csv_writers(tmp_path):
        with path.open(newline="") as fh:
            header = next(csv.reader(fh))
        assert not header[0].startswith("#"), path
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Empty input file", UserWarning)    # an events file with no events
            table = np.genfromtxt(path, names=True, delimiter=",")
        assert table.dtype.names is not None and len(table.dtype.names) == len(header), path
        assert not np.isnan(table[table.dtype.names[0]]).any(), path


def test_every_csv_opens_in_pandas_without_options(tmp_path):
    pandas = pytest.importorskip("pandas", reason="pandas is not installed")
    for path in _csv_writers(tmp_path):
        frame = pandas.read_csv(path)
        assert not str(frame.columns[0]).startswith("#"), path
