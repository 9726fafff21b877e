"""Issue 12 defect 8: every output is written safely.

No write goes through a link at the destination (a dangling one included) or through a planted
``FILE.tmp``; outputs that are the user's work are refused when they exist (``--force`` replaces
them); render/plot outputs are replaced and the command says so; an existing file keeps its mode.
"""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

from controller.cli import main
from controller.errors import UserError
from controller.formats import safe_write
from controller.formats.safe_write import AtomicFile, Overwrite
from controller.rehab.log import FORMAT, VERSION, SessionLog
from controller.transmission.calibration_file import Calibration, ServoCalibration, save_calibration

ROOT = Path(__file__).resolve().parents[2]
GESTURE = str(ROOT / "gestures" / "one.yaml")
SECRET = "precious\n"


def victim(tmp_path: Path) -> Path:
    """A file outside the output folder that a planted link points at."""
    path = tmp_path / "victim.txt"
    path.write_text(SECRET)
    return path


def planted_link(folder: Path, name: str, target: Path) -> Path:
    link = folder / name
    link.symlink_to(target)
    return link


def assert_untouched(path: Path) -> None:
    assert path.read_text() == SECRET


def no_temp_files(folder: Path) -> None:
    assert [p.name for p in folder.iterdir() if p.name.endswith(".tmp")] == []


# -- the module --------------------------------------------------------------------------------------
def test_a_link_at_the_destination_is_refused_and_not_followed(tmp_path) -> None:
    target = victim(tmp_path)
    link = planted_link(tmp_path, "out.csv", target)
    with pytest.raises(UserError, match="symbolic link"):
        safe_write.write_text(link, "new\n", Overwrite.REPLACE)
    assert_untouched(target)
    assert link.is_symlink()


def test_a_dangling_link_is_refused(tmp_path) -> None:
    link = planted_link(tmp_path, "out.csv", tmp_path / "nowhere" / "x")
    for open_it in (lambda: safe_write.write_text(link, "x", Overwrite.REPLACE),
                    lambda: safe_write.create_exclusive(link),
                    lambda: safe_write.open_append(link)):
        with pytest.raises(UserError, match="symbolic link"):
            open_it()
    assert not (tmp_path / "nowhere").exists()


def test_a_planted_tmp_file_is_not_written_through(tmp_path) -> None:
    target = victim(tmp_path)
    planted_link(tmp_path, "out.json.tmp", target)
    safe_write.write_text(tmp_path / "out.json", "{}\n", Overwrite.REPLACE)
    assert_untouched(target)
    assert (tmp_path / "out.json").read_text() == "{}\n"


def test_refuse_policy_needs_force_and_keeps_the_mode(tmp_path) -> None:
    path = tmp_path / "work.yaml"
    path.write_text("old\n")
    path.chmod(0o644)
    with pytest.raises(UserError, match=r"exists; refusing to overwrite it \(add --force"):
        safe_write.write_text(path, "new\n", Overwrite.REFUSE, flag="--out")
    assert path.read_text() == "old\n"
    assert safe_write.write_text(path, "new\n", Overwrite.REFUSE, force=True) is True
    assert path.read_text() == "new\n"
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    no_temp_files(tmp_path)


def test_a_new_file_gets_the_umask_mode_not_0600(tmp_path) -> None:
    old = os.umask(0o022)
    try:
        safe_write.write_text(tmp_path / "new.txt", "x", Overwrite.REFUSE)
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o644


def test_an_error_while_writing_leaves_the_old_file_and_no_temp(tmp_path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("old\n")
    with pytest.raises(RuntimeError), AtomicFile(path, Overwrite.REPLACE) as out:
        out.text.write("half")
        raise RuntimeError("boom")
    assert path.read_text() == "old\n"
    no_temp_files(tmp_path)


def test_special_files_are_refused_as_destinations(tmp_path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(UserError, match="not a regular file"):
        safe_write.write_text(fifo, "x", Overwrite.REPLACE)
    with pytest.raises(UserError, match="is a directory"):
        safe_write.write_text(tmp_path, "x", Overwrite.REPLACE)


def test_calibration_keeps_a_0644_mode(tmp_path) -> None:
    path = tmp_path / "hand.calibration.yaml"
    path.write_text("old\n")
    path.chmod(0o644)
    save_calibration(Calibration({1: ServoCalibration(1, 0, 2)}), path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert "zero_ticks: 1" in path.read_text()


def test_calibration_refuses_a_link(tmp_path) -> None:
    target = victim(tmp_path)
    link = planted_link(tmp_path, "hand.calibration.yaml", target)
    with pytest.raises(UserError, match="symbolic link"):
        save_calibration(Calibration({1: ServoCalibration(1, 0, 2)}), link)
    assert_untouched(target)


def test_session_log_refuses_a_dangling_link(tmp_path) -> None:
    link = planted_link(tmp_path, "s.jsonl", tmp_path / "elsewhere.jsonl")
    with pytest.raises(UserError, match="symbolic link"):
        SessionLog(link, fsync=False)
    assert not (tmp_path / "elsewhere.jsonl").exists()


# -- the commands ------------------------------------------------------------------------------------
def test_render_out_refuses_a_link_and_an_existing_file_and_says_force_replaced_it(tmp_path, capsys) -> None:
    target = victim(tmp_path)
    link = planted_link(tmp_path, "link.csv", target)
    assert main(["render", GESTURE, "--out", str(link)]) == 1
    err = capsys.readouterr().err
    assert "symbolic link" in err and len(err.strip().splitlines()) == 1
    assert_untouched(target)
    out = tmp_path / "r.csv"
    out.write_text("old\n")
    out.chmod(0o644)
    assert main(["render", GESTURE, "--out", str(out)]) == 1      # one rule for every command: --force
    assert "exists; refusing to overwrite" in capsys.readouterr().err and out.read_text() == "old\n"
    assert main(["render", GESTURE, "--out", str(out), "--force"]) == 0
    assert "replaced the previous file: --force" in capsys.readouterr().err
    assert out.read_text().startswith("t,") and stat.S_IMODE(out.stat().st_mode) == 0o644
    no_temp_files(tmp_path)


def test_sequence_out_is_refused_when_it_exists_and_render_refuses_a_link(tmp_path, capsys) -> None:
    seq = tmp_path / "s.yaml"
    seq.write_text("my edited sequence\n")
    assert main(["sequence", "one two", "--out", str(seq)]) == 1
    assert "exists; refusing to overwrite" in capsys.readouterr().err
    assert seq.read_text() == "my edited sequence\n"
    assert main(["sequence", "one two", "--out", str(seq), "--force"]) == 0
    assert seq.read_text().count("sequence:") == 1
    target = victim(tmp_path)
    link = planted_link(tmp_path, "r.csv", target)
    assert main(["sequence", "one two", "--render", str(link)]) == 1
    assert_untouched(target)


def test_plot_out_refuses_a_link(tmp_path, capsys) -> None:
    pytest.importorskip("matplotlib")
    target = victim(tmp_path)
    link = planted_link(tmp_path, "fig.png", target)
    assert main(["plot", GESTURE, "--out", str(link)]) == 1
    assert "symbolic link" in capsys.readouterr().err
    assert_untouched(target)
    fig = tmp_path / "real.svg"
    assert main(["plot", GESTURE, "--out", str(fig)]) == 0
    assert fig.read_text().lstrip().startswith("<?xml")


def test_play_record_and_stats_refuse_links_and_existing_files_before_playing(tmp_path, capsys) -> None:
    target = victim(tmp_path)
    record = planted_link(tmp_path, "run.csv", target)
    assert main(["play", GESTURE, "--dry-run", "--record", str(record)]) == 1
    err = capsys.readouterr()
    assert "symbolic link" in err.err and err.out == ""   # refused before any goal
    assert_untouched(target)
    planted_link(tmp_path, "stats.json.tmp", target)       # the old fixed temp name
    stats = tmp_path / "stats.json"
    assert main(["play", GESTURE, "--dry-run", "--stats", str(stats)]) == 0
    assert_untouched(target)
    assert "ticks" in json.loads(stats.read_text())
    assert main(["play", GESTURE, "--dry-run", "--stats", str(stats)]) == 1
    assert "exists; refusing to overwrite" in capsys.readouterr().err
    rec = tmp_path / "rec.csv"
    rec.write_text("an earlier run\n")
    assert main(["play", GESTURE, "--dry-run", "--record", str(rec)]) == 1
    assert rec.read_text() == "an earlier run\n"
    assert main(["play", GESTURE, "--dry-run", "--record", str(rec), "--stats", str(stats), "--force"]) == 0
    assert rec.read_text().startswith("t,")


def test_report_out_refuses_to_overwrite_a_report(tmp_path, capsys) -> None:
    log = tmp_path / "s.jsonl"
    start = {"event": "session_start", "format": FORMAT, "version": VERSION, "script_name": "demo",
             "planned_reps": 0, "blocks": []}
    log.write_text(json.dumps(start) + "\n")
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").write_text("the therapist's notes\n")
    assert main(["report", str(log), "--out", str(out), "--no-plot"]) == 1
    assert "exists; refusing to overwrite" in capsys.readouterr().err
    assert (out / "report.md").read_text() == "the therapist's notes\n"
    assert main(["report", str(log), "--out", str(out), "--no-plot", "--force"]) == 0
    assert "demo" in (out / "report.md").read_text()
    target = victim(tmp_path)
    (out / "report.md").unlink()
    planted_link(out, "report.md", target)
    assert main(["report", str(log), "--out", str(out), "--no-plot", "--force"]) == 1
    assert_untouched(target)


def test_fit_out_is_refused_when_it_exists_and_keeps_its_mode_with_force(tmp_path, capsys) -> None:
    pytest.importorskip("scipy")
    recording = tmp_path / "rec.csv"
    recording.write_text("t,index.mcp.deg,index.pip.deg\n" +
                         "".join(f"{k * 0.01:.2f},{k * 2.0:.1f},{k * 1.0:.1f}\n" for k in range(6)))
    out = tmp_path / "fitted.yaml"
    out.write_text("my gesture\n")
    out.chmod(0o644)
    assert main(["fit", str(recording), "--out", str(out)]) == 1
    assert "exists; refusing to overwrite" in capsys.readouterr().err
    assert out.read_text() == "my gesture\n"
    assert main(["fit", str(recording), "--out", str(out), "--force"]) == 0
    assert out.read_text() != "my gesture\n" and stat.S_IMODE(out.stat().st_mode) == 0o644
    no_temp_files(tmp_path)
