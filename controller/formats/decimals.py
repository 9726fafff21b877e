"""Tables of floats as fixed-point text, ``"%.Nf"`` byte for byte, vectorized with numpy.

``"%.6f" % x`` rounds the exact binary value of ``x`` to 6 decimals (half to even on an exact tie,
which only a value with few binary digits can be), writes a ``-`` for every value whose sign bit is
set (``-0.0`` and ``-1e-9`` give ``-0.000000``), and no ``+``. Formatting row by row in Python costs
about 0.1 µs a cell; here whole columns go at once:

1. ``y = x·10^N`` and ``n = rint(y)``. The product is within half an ulp of the exact ``x·10^N``, so
   ``n`` is the correctly rounded integer unless ``y`` lies within a few ulps of a half-integer: such
   cells (in practice only exact ties) get their digits from ``"%.Nf"`` itself.
2. ``n`` splits into its integer part and N fraction digits; the digits come from small tables of
   3- and 4-digit strings, written into a structured array laid out like the rows of text, one
   field per piece. Integer parts are right-aligned in a slot as wide as the block needs, padded
   with NUL bytes, which one ``bytes.translate`` then deletes.

Blocks with a value that is not finite or too large for the integer arithmetic (|x·10^N| ≥ 2^52)
are formatted by ``"%.Nf"`` row by row, so every input gives the text ``"%.Nf"`` gives.
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache, lru_cache
from types import MappingProxyType
from typing import Any

import numpy as np

BLOCK_ROWS = 4096             # rows at a time: the temporaries stay small (no page faults)
_LIMIT = float(2 ** 52)       # |x·10^N| below this: n and its digits are exact in int64 / float64
_WHOLE_DIGITS_LIMIT = 1e8     # integer parts of 8 digits at most (the "high" and "low" four-digit fields)
_TIE_BAND = 2.0 ** -49        # relative distance to a half-integer below which "%.Nf" decides


def _digit_table(width: int, pad: bytes) -> np.ndarray:
    """'S<width>' strings of 0 .. 10^width − 1, zero-padded (pad b"0") or right-aligned in NULs."""
    texts = [str(k).rjust(width, pad.decode()).encode() for k in range(10 ** width)]
    return np.array(texts, dtype=f"S{width}")


@cache
def _tables() -> dict[tuple[int, str], np.ndarray]:
    out = {}
    for width in (1, 2, 3, 4):
        out[(width, "zero")] = _digit_table(width, b"0")
        out[(width, "nul")] = _digit_table(width, b"\0")
    empty = _digit_table(4, b"\0").copy()
    empty[0] = b""
    out[(4, "high")] = empty                     # the upper 4 digits of an 8-digit part: 0 is nothing
    return out


WHOLE_TABLE_SIZE = 2_000_000    # |x| < 2·10^6 / 10^N (u below 2, degrees below 200): one look-up a cell


@cache
def _whole_table(decimals: int) -> np.ndarray:
    """The text of every n / 10^N for n < WHOLE_TABLE_SIZE ("%.Nf" of it), right-aligned in NULs.

    Built by broadcasting the integer parts' and the fraction digits' characters (no division)."""
    wholes = -(-WHOLE_TABLE_SIZE // 10 ** decimals)
    int_digits = len(str(wholes - 1))
    width = int_digits + 1 + decimals
    pieces = [_digit_table(fw, b"0") for fw in _fraction_widths(decimals)]
    fraction = pieces[0]
    for piece in pieces[1:]:                     # all N-digit strings, in order, from 3- and 4-digit ones
        fraction = _join(fraction, piece)
    ints = np.array([str(k).rjust(int_digits, "\0").encode() for k in range(wholes)], dtype=f"S{int_digits}")
    chars = np.empty((wholes, 10 ** decimals, width), dtype=np.uint8)
    chars[:, :, :int_digits] = ints.view(np.uint8).reshape(wholes, 1, int_digits)
    chars[:, :, int_digits] = ord(".")
    chars[:, :, int_digits + 1:] = fraction.view(np.uint8).reshape(1, -1, decimals)
    return chars.reshape(-1, width).view(f"S{width}").reshape(-1)[:WHOLE_TABLE_SIZE]


def _join(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Every string of ``first`` followed by every string of ``second``, in order, as bytes."""
    a, b = first.dtype.itemsize, second.dtype.itemsize
    out = np.empty((first.shape[0], second.shape[0], a + b), dtype=np.uint8)
    out[:, :, :a] = first.view(np.uint8).reshape(-1, 1, a)
    out[:, :, a:] = second.view(np.uint8).reshape(1, -1, b)
    return out.reshape(-1, a + b).view(f"S{a + b}").reshape(-1)


@dataclass(frozen=True)
class Column:
    """A group of columns formatted alike: (rows, k) values with ``decimals`` fraction digits."""

    values: np.ndarray
    decimals: int


@dataclass
class _Cells:
    """One group's cells of one block: their signs and ``n``, |value|·10^N correctly rounded."""

    negative: np.ndarray        # (rows, k) bool
    n: np.ndarray               # (rows, k) float, an exact integer
    decimals: int
    top: float                  # the largest n

    @property
    def whole_table(self) -> bool:
        """Whether every cell's text is one look-up in ``_whole_table``."""
        return self.decimals <= 6 and self.top < WHOLE_TABLE_SIZE

    @property
    def int_width(self) -> int:
        top = self.top // 10.0 ** self.decimals
        return 1 if top < 10 else (4 if top < 10_000 else 8)

    @property
    def signed(self) -> bool:
        return bool(self.negative.any())


def _cells(x: np.ndarray, decimals: int) -> _Cells | None:
    """``n`` and the sign of ``"%.Nf" % v`` for every v of ``x``; None if a value needs the slow path."""
    scale = 10.0 ** decimals
    a = np.abs(x)
    with np.errstate(over="ignore", invalid="ignore"):
        a *= scale
        top = float(a.max()) if a.size else 0.0
    if not top < _LIMIT:                         # NaN and infinity fail this too
        return None
    if top + 1.0 >= _WHOLE_DIGITS_LIMIT * scale:  # 10^8 and above: more digits than the fields hold
        return None
    n = np.rint(a)
    d = a - n
    np.abs(d, out=d)
    np.subtract(0.5, d, out=d)
    a *= _TIE_BAND
    near_half = d <= a
    if near_half.any():                          # let "%.Nf" decide these (exact ties, in practice)
        rows, cols = np.nonzero(near_half)
        for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
            text = "%.*f" % (decimals, abs(float(x[r, c])))  # noqa: UP031  (the contract itself)
            n[r, c] = float(text.replace(".", ""))
    return _Cells(np.signbit(x), n, decimals, float(np.rint(top)) + 1.0)


def _fraction_widths(decimals: int) -> list[int]:
    """Fraction digits in table-sized pieces, most significant first (6 → [3, 3], 4 → [4])."""
    widths = []
    left = decimals
    while left > 0:
        w = 4 if left % 3 and left >= 4 else min(3, left)
        widths.append(w)
        left -= w
    return widths


def _cell_dtype(cells: _Cells) -> np.dtype:
    fields: list[tuple[str, str]] = []
    if cells.signed:
        fields.append(("sign", "S1"))
    if cells.whole_table:
        fields.append(("text", _whole_table(cells.decimals).dtype.str))
    else:
        if cells.int_width == 8:
            fields += [("high", "S4"), ("low", "S4")]
        else:
            fields.append(("int", f"S{cells.int_width}"))
        if cells.decimals:
            fields.append(("dot", "S1"))
            fields += [(f"f{i}", f"S{w}") for i, w in enumerate(_fraction_widths(cells.decimals))]
    fields.append(("sep", "S1"))
    return np.dtype(fields)


def _fill(view: np.ndarray, cells: _Cells) -> None:
    """Write ``cells`` into the structured ``view`` (rows, k) of the block's row layout."""
    if cells.signed:
        np.multiply(cells.negative, ord("-"), out=view["sign"].view(np.uint8), casting="unsafe")
    if cells.whole_table:
        view["text"] = _whole_table(cells.decimals)[cells.n.astype(np.intp)]
        return
    tables = _tables()
    scale = 10.0 ** cells.decimals
    whole = np.floor(cells.n / scale)            # exact: n < 2^52, and n / scale is correctly rounded
    rest = cells.n - whole * scale
    if cells.int_width == 8:
        high = np.floor(whole / 10_000.0)
        low = (whole - high * 10_000.0).astype(np.intp)
        high_i = high.astype(np.intp)
        view["high"] = tables[(4, "high")][high_i]
        view["low"] = np.where(high_i > 0, tables[(4, "zero")][low], tables[(4, "nul")][low])
    else:
        view["int"] = tables[(cells.int_width, "nul")][whole.astype(np.intp)]
    if cells.decimals:
        widths = _fraction_widths(cells.decimals)
        for i, fw in enumerate(widths):
            below = 10.0 ** sum(widths[i + 1:])
            digits = np.floor(rest / below) if below > 1.0 else rest
            if below > 1.0:
                rest = rest - digits * below
            view[f"f{i}"] = tables[(fw, "zero")][digits.astype(np.intp)]


def _slow_rows(groups: Sequence[Column], order: Sequence[tuple[int, int]], start: int, stop: int) -> str:
    """The block's rows through ``"%.Nf"``, cell by cell (non-finite or very large values)."""
    formats = [f"%.{groups[g].decimals}f" for g, _ in order]
    lines = []
    for r in range(start, stop):
        lines.append(",".join(f % groups[g].values[r, c] for f, (g, c) in zip(formats, order, strict=True)))
    return "\n".join(lines) + "\n"


def format_rows(groups: Sequence[Column], order: Sequence[tuple[int, int]]) -> str:
    """Rows of text, one per row of the groups' values: the cells ``",".join(fmt % v)`` in ``order``
    (pairs (group, column)), ``fmt`` being ``"%.Nf"`` with each group's N; every row ends in a newline.

    The order must repeat a pattern: a run of single cells, then an interleaved run (the render's
    ``t``, then ``u``, ``deg`` per channel) — any order is accepted and laid out as given."""
    return b"".join(iter_format_rows(groups, order)).decode("ascii")


def iter_format_rows(groups: Sequence[Column], order: Sequence[tuple[int, int]],
                     block_rows: int = BLOCK_ROWS) -> Iterator[bytes | bytearray]:
    """``format_rows`` a block of rows at a time: the ASCII text of each block, in order."""
    if not order:
        return
    rows = groups[0].values.shape[0]
    for g in groups:
        if g.values.ndim != 2 or g.values.shape[0] != rows:
            raise ValueError("every group needs a (rows, k) array with the same number of rows")
    scratch = bytearray()        # the block's bytes, reused from block to block (no fresh pages)
    for start in range(0, rows, block_rows):
        stop = min(rows, start + block_rows)
        cells = [_cells(np.asarray(g.values[start:stop], dtype=float), g.decimals) for g in groups]
        if any(c is None for c in cells):
            yield _slow_rows(groups, order, start, stop).encode("ascii")
            continue
        yield _fast_block([c for c in cells if c is not None], order, stop - start, scratch)


@dataclass(frozen=True)
class _Layout:
    """A block's row layout for one combination of cell layouts: the structured dtype, a template
    row (dots and separators in place, NUL elsewhere), and per group its runs of cells."""

    dtype: np.dtype
    template: np.ndarray
    runs: tuple[tuple[tuple[int, tuple[int, ...], tuple[int, ...]], ...], ...]   # per group: (k0, step, cols)


def _fields(dtype: np.dtype) -> MappingProxyType[str, tuple[Any, ...]]:
    """A structured dtype's fields (name → (dtype, offset))."""
    assert dtype.fields is not None
    return dtype.fields


@lru_cache(maxsize=256)
def _layout(kinds: tuple[tuple[np.dtype, int], ...], order: tuple[tuple[int, int], ...]) -> _Layout:
    dtypes = [d for d, _ in kinds]
    dtype = np.dtype([(f"c{k}", dtypes[g]) for k, (g, _) in enumerate(order)])
    template = np.zeros(1, dtype=dtype)
    raw = template.view(np.uint8)
    for k, (g, _) in enumerate(order):
        offset = _fields(dtype)[f"c{k}"][1]
        cell = dtypes[g]
        if "dot" in _fields(cell):
            raw[offset + _fields(cell)["dot"][1]] = ord(".")
        raw[offset + cell.itemsize - 1] = ord(",") if k < len(order) - 1 else ord("\n")
    runs = []
    for g in range(len(kinds)):
        positions = [k for k, (gg, _) in enumerate(order) if gg == g]
        columns = [col for gg, col in order if gg == g]
        group = []
        for first, run in _runs(positions):
            group.append((run[0], tuple(run), tuple(columns[first:first + len(run)])))
        runs.append(tuple(group))
    return _Layout(dtype, template, tuple(runs))


def _fast_block(cells: list[_Cells], order: Sequence[tuple[int, int]], rows: int, scratch: bytearray) -> bytes | bytearray:
    dtypes = [_cell_dtype(c) for c in cells]
    layout = _layout(tuple((d, c.n.shape[1]) for d, c in zip(dtypes, cells, strict=True)), tuple(order))
    size = rows * layout.dtype.itemsize
    if len(scratch) < size:
        scratch.extend(bytes(size - len(scratch)))
    used = memoryview(scratch)[:size]
    block = np.frombuffer(used, dtype=layout.dtype)
    block.view(np.uint8).reshape(rows, -1)[...] = layout.template.view(np.uint8)
    # Cells of one group that sit at a regular stride in the row share one strided view, so a
    # group of 15 interleaved columns is filled with one call per piece instead of 15.
    for g, c in enumerate(cells):
        for _, run, cols in layout.runs[g]:
            sub = c if cols == tuple(range(c.n.shape[1])) else \
                _Cells(c.negative[:, list(cols)], c.n[:, list(cols)], c.decimals, c.top)
            _fill(_strided_view(block, list(run), dtypes[g]), sub)
    del block
    text = (scratch if len(scratch) == size else used.tobytes()).translate(None, b"\0")
    used.release()
    return text


def _runs(positions: list[int]) -> list[tuple[int, list[int]]]:
    """Split positions into runs of a constant stride: [(index of the run's first position, run)]."""
    out: list[tuple[int, list[int]]] = []
    i = 0
    while i < len(positions):
        j = i + 1
        if j < len(positions):
            step = positions[j] - positions[i]
            while j + 1 < len(positions) and positions[j + 1] - positions[j] == step:
                j += 1
        out.append((i, positions[i:j + 1]))
        i = j + 1
    return out


def _strided_view(block: np.ndarray, run: list[int], dtype: np.dtype) -> np.ndarray:
    """(rows, len(run)) view of the block's fields ``c<k>`` for k in ``run`` (a constant stride)."""
    first = block[f"c{run[0]}"]
    if len(run) == 1:
        return first[:, None]
    offset = _fields(block.dtype)[f"c{run[0]}"][1]
    step = _fields(block.dtype)[f"c{run[1]}"][1] - offset
    return np.ndarray((block.shape[0], len(run)), dtype=dtype, buffer=block, offset=offset,
                      strides=(block.dtype.itemsize, step))
