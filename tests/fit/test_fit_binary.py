"""`handctl fit` on .npz and .parquet recordings: the CSV reader's columns and checks by row, decimation,
and a render written as .npz fitted like the same render as CSV."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.cli import main
from controller.errors import UserError
from controller.fit.binary import is_binary_recording, load_binary_recording
from controller.fit.recording import MAX_FIT_SAMPLES

pytest.importorskip("scipy", reason="fitting needs the [fit] extra (scipy)")


def save(path: Path, **columns: np.ndarray) -> Path:
    np.savez(path, **columns)
    return path


def ramp(n: int = 50) -> dict[str, np.ndarray]:
    t = np.arange(n) * 0.01
    return {"t": t, "index.mcp.deg": np.linspace(0, 60, n), "index.mcp.u": np.linspace(0.3, 0.8, n),
            "servo4.goal": np.full(n, 2048.0)}


def test_the_suffix_says_which_reader() -> None:
    assert is_binary_recording("a.npz") and is_binary_recording("A.PARQUET")
    assert not is_binary_recording("a.csv") and not is_binary_recording("a.txt")


def test_a_npz_recording_reads_times_angles_and_ignored_columns(tmp_path: Path) -> None:
    rec = load_binary_recording(save(tmp_path / "r.npz", **ramp()))
    assert rec.channels == ["index.mcp"] and "index.pip" in rec.missing
    assert rec.ignored_columns == ["index.mcp.u", "servo4.goal"]
    assert rec.t.shape == (50,) and rec.stride == 1 and list(rec.lines[:3]) == [1, 2, 3]


BAD = [
    (lambda c: c.pop("t"), "no `t` column"),
    (lambda c: c.update({"index.mpc.deg": c["t"]}), "unknown column 'index.mpc.deg'"),
    (lambda c: c["index.mcp.deg"].__setitem__(7, np.nan), "row 8: column index.mcp.deg is NaN"),
    (lambda c: c["t"].__setitem__(9, np.inf), "row 10: column t is infinite"),
    (lambda c: c["t"].__setitem__(12, c["t"][11]), "row 13: time 0.11 s repeats"),
    (lambda c: c["t"].__setitem__(12, 0.0), "row 13: time 0 s goes back"),
    (lambda c: c["index.mcp.deg"].__setitem__(3, 400.0), r"row 4: column index.mcp.deg: 400 is not a joint angle"),
]


@pytest.mark.parametrize("spoil,message", BAD)
def test_every_problem_is_one_line_naming_the_file_and_row(tmp_path: Path, spoil, message: str) -> None:
    columns = ramp()
    spoil(columns)
    path = save(tmp_path / "bad.npz", **columns)
    with pytest.raises(UserError, match=message) as err:
        load_binary_recording(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_too_few_rows_and_a_file_that_is_no_npz(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="3 sample row"):
        load_binary_recording(save(tmp_path / "short.npz", **{k: v[:3] for k, v in ramp().items()}))
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(UserError, match="not a readable .npz"):
        load_binary_recording(junk)


def test_a_long_recording_is_decimated_keeping_the_last_row(tmp_path: Path) -> None:
    n = 3 * MAX_FIT_SAMPLES + 2
    t = np.arange(n) * 1e-3
    rec = load_binary_recording(save(tmp_path / "long.npz", t=t, **{"index.pip.deg": np.sin(t) * 30}))
    assert rec.rows == n and rec.stride == 4 and rec.t[-1] == t[-1]
    assert rec.t.shape[0] == len(range(0, n, 4)) + 1


def fit(capsys, recording: Path, out: Path) -> tuple[int, str]:
    code = main(["fit", str(recording), "--out", str(out), "--force"])
    return code, capsys.readouterr().out


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_a_render_fits_the_same_as_binary_and_as_csv(tmp_path: Path, capsys, root: Path, suffix: str) -> None:
    if suffix == ".parquet":
        pytest.importorskip("pyarrow", reason="the [parquet] extra (pyarrow) is not installed")
    gesture = str(root / "gestures" / "three.yaml")
    for s in (".csv", suffix):
        assert main(["render", gesture, "--rate", "100", "--out", str(tmp_path / f"r{s}")]) == 0
    capsys.readouterr()
    code_csv, out_csv = fit(capsys, tmp_path / "r.csv", tmp_path / "a.yaml")
    code_bin, out_bin = fit(capsys, tmp_path / f"r{suffix}", tmp_path / "b.yaml")
    assert code_csv == code_bin == 0
    segments = lambda out: [line.split()[:2] for line in out.splitlines()[2:] if line.split()[1:2] != []]  # noqa: E731
    assert segments(out_bin) == segments(out_csv)          # channel and segment count, row by row
