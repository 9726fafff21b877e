"""Tables of named float columns as files: CSV, ``.npz`` (numpy) or ``.parquet`` (the [parquet] extra),
chosen by the file's suffix.

The binary formats hold the same columns as the CSV, by the CSV's header names, as float64 values
exactly as computed (the CSV rounds them to its decimals): ``numpy.load(path)["t"]`` and
``pandas.read_parquet(path)`` read them directly. ``.npz`` is written uncompressed (``numpy.savez``:
a zip of one ``.npy`` per column); reading one checks the sizes its zip directory declares before
anything is inflated, so a small file cannot unpack into gigabytes.
"""
from __future__ import annotations

import enum
import os
import zipfile
from collections.abc import Mapping
from typing import IO, Any

import numpy as np

from controller.errors import UserError
from controller.extras import missing_extra
from controller.formats.safe_read import open_regular


class TableFormat(enum.Enum):
    CSV = ".csv"
    NPZ = ".npz"
    PARQUET = ".parquet"

    @property
    def binary(self) -> bool:
        return self is not TableFormat.CSV


SUFFIXES = ", ".join(f.value for f in TableFormat)


def table_format(path: str | os.PathLike[str], flag: str = "--out") -> TableFormat:
    """The format a file name asks for by its suffix; one-line UserError for any other suffix."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    for fmt in TableFormat:
        if suffix == fmt.value:
            return fmt
    shown = f"suffix {suffix!r}" if suffix else "no suffix"
    raise UserError(f"{flag} {os.fspath(path)}: {shown}; expected a file name ending in {SUFFIXES}")


def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise missing_extra("writing and reading .parquet files", "pyarrow", "parquet") from None
    return pa, pq


def write_table(out: IO[bytes], fmt: TableFormat, columns: Mapping[str, np.ndarray]) -> None:
    """Write the columns (1-D, equal lengths) to a binary stream in ``fmt`` (.npz or .parquet)."""
    arrays = {name: np.ascontiguousarray(values, dtype=float) for name, values in columns.items()}
    if fmt is TableFormat.NPZ:
        np.savez(out, allow_pickle=False, **arrays)
    elif fmt is TableFormat.PARQUET:
        pa, pq = _pyarrow()
        pq.write_table(pa.table(arrays), out)
    else:
        raise ValueError(f"write_table writes the binary formats, not {fmt.value}")


def read_table(path: str | os.PathLike[str], fmt: TableFormat, max_bytes: int) -> dict[str, np.ndarray]:
    """The float columns of a .npz or .parquet file, by name, in the file's order; one-line UserError
    (naming the file) for anything that is not such a table of at most ``max_bytes`` of values."""
    source = os.fspath(path)
    with open_regular(source, max_bytes, "table") as fh:
        if fmt is TableFormat.NPZ:
            columns = _read_npz(fh, source, max_bytes)
        elif fmt is TableFormat.PARQUET:
            columns = _read_parquet(fh, source, max_bytes)
        else:
            raise ValueError(f"read_table reads the binary formats, not {fmt.value}")
    lengths = {v.shape[0] for v in columns.values()}
    if len(lengths) > 1:
        raise UserError(f"columns of different lengths ({', '.join(map(str, sorted(lengths)))} rows)", source)
    return columns


def _read_npz(fh: IO[bytes], source: str, max_bytes: int) -> dict[str, np.ndarray]:
    try:
        with zipfile.ZipFile(fh) as zf:
            infos = zf.infolist()
            declared = sum(i.file_size for i in infos)
            if declared > max_bytes:
                raise UserError(f"the .npz unpacks to {declared} bytes, over the {max_bytes >> 20} MiB limit", source)
            out: dict[str, np.ndarray] = {}
            for info in infos:
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                with zf.open(info) as member:
                    values = np.lib.format.read_array(member, allow_pickle=False)
                out[name] = _column(values, name, source)
            return out
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as err:
        raise UserError(f"not a readable .npz file ({err})", source) from None


def _read_parquet(fh: IO[bytes], source: str, max_bytes: int) -> dict[str, np.ndarray]:
    _pa, pq = _pyarrow()
    try:
        pf = pq.ParquetFile(fh)
        declared = pf.metadata.num_rows * pf.metadata.num_columns * 8
        if declared > max_bytes:
            raise UserError(f"the .parquet holds {declared} bytes of values, over the {max_bytes >> 20} MiB limit",
                            source)
        table = pf.read()
    except UserError:
        raise
    except Exception as err:        # pyarrow raises its own ArrowException family for a bad file
        raise UserError(f"not a readable .parquet file ({type(err).__name__}: {err})", source) from None
    return {name: _column(table.column(name).to_numpy(), name, source) for name in table.column_names}


def _column(values: np.ndarray, name: str, source: str) -> np.ndarray:
    if values.ndim != 1 or values.dtype.kind not in "fiu":
        raise UserError(f"column {name!r} is not a column of numbers (dtype {values.dtype}, shape {values.shape})",
                        source)
    return values.astype(float, copy=False)
