"""Issue 12 defect 10 (fit): a long recording is streamed and decimated, every row still checked.

Before, the whole CSV was split into Python lists (10^6 rows: over 1 GB; 10^7: MemoryError) and
every sample went into the fit (super-linear in samples)."""
from __future__ import annotations

import numpy as np
import pytest

from controller.cli import main
from controller.errors import UserError
from controller.fit import recording as recmod
from controller.fit.recording import MAX_FIT_SAMPLES, load_recording, parse_recording

HEADER = "t,index.mcp.deg,index.pip.deg\n"


def rows(n: int, start: int = 0) -> str:
    k = np.arange(start, start + n)
    return "".join(f"{i * 1e-4:.4f},{30 + 20 * np.sin(i * 1e-4):.3f},{10.0:.1f}\n" for i in k.tolist())


def test_a_long_recording_is_decimated_to_the_cap_keeping_first_and_last(tmp_path) -> None:
    n = 3 * MAX_FIT_SAMPLES + 7
    path = tmp_path / "long.csv"
    path.write_text(HEADER + rows(n))
    rec = load_recording(path)
    assert rec.rows == n and rec.stride == 4
    assert len(rec.t) <= MAX_FIT_SAMPLES + 1
    assert rec.t[0] == 0.0 and rec.t[-1] == pytest.approx((n - 1) * 1e-4)
    assert rec.lines[0] == 2 and rec.lines[-1] == n + 1 and np.all(np.diff(rec.lines) > 0)
    assert np.all(np.diff(rec.t) > 0)


def test_a_short_recording_is_kept_whole() -> None:
    rec = parse_recording(HEADER + rows(50), "short.csv")
    assert rec.rows == 50 and rec.stride == 1 and len(rec.t) == 50


@pytest.mark.parametrize("bad, message", [
    ("0.5,nan,1\n", "is NaN"), ("0.5,1\n", "row has 2 cells"), ("0.0001,1,1\n", "goes back from"),
    ("0.5,1,abc\n", "'abc' is not a number"), ("0.5,400,1\n", "not a joint angle"),
])
def test_every_row_of_a_long_recording_is_still_checked(tmp_path, bad, message) -> None:
    n = 2 * recmod.CHUNK_LINES + 11
    path = tmp_path / "bad.csv"
    path.write_text(HEADER + rows(n).replace("\n", "\n" + bad.replace("0.5", f"{(n + 5) * 1e-4:.4f}"), 0)
                    + bad.replace("0.5", f"{(n + 5) * 1e-4:.4f}") if "goes back" not in message
                    else HEADER + rows(n) + bad)
    with pytest.raises(UserError) as err:
        load_recording(path)
    assert str(err.value).startswith(f"{path}:{n + 2}: ") and message in str(err.value), str(err.value)


def test_comments_blank_lines_and_quotes_inside_a_long_recording(tmp_path) -> None:
    n = recmod.CHUNK_LINES + 100
    body = rows(n).splitlines(keepends=True)
    body.insert(500, "# a note from the glove\n")
    body.insert(900, "\n")
    body[1200] = '"' + body[1200].replace(",", '","').rstrip("\n") + '"\n'
    path = tmp_path / "mixed.csv"
    path.write_text(HEADER + "".join(body))
    rec = load_recording(path)
    assert rec.rows == n and np.all(np.diff(rec.t) > 0)
    assert int(rec.lines[-1]) == n + 3


def test_fit_says_it_decimated(tmp_path, capsys, monkeypatch) -> None:
    pytest.importorskip("scipy")
    monkeypatch.setattr(recmod, "MAX_FIT_SAMPLES", 300)
    path = tmp_path / "long.csv"
    path.write_text(HEADER + rows(3000))
    assert main(["fit", str(path), "--out", str(tmp_path / "g.yaml")]) == 0
    out = capsys.readouterr().out
    assert "decimated 3000 rows to 301 samples (every 10th row and the last; every row was checked)" in out
