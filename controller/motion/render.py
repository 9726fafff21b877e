"""Offline render of a motion: u, θ (after the dip rule and constraints) on a time grid, and its CSV
(or the same columns as .npz / .parquet).

The CSV (docs/design.md §4) has ``t`` then ``<channel>.u`` and ``<channel>.deg`` for every channel of
the hand, in its order, after constraints (``.u`` is the contraction that the constrained angle corresponds to,
so u and deg always agree). The grid is ``k / rate`` from 0, plus the exact end time if the duration
is not a whole number of periods, so the final posture is always in the file.
"""
from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import IO, TYPE_CHECKING

import numpy as np

from controller.errors import UserError
from controller.formats.decimals import Column, iter_format_rows
from controller.formats.tables import TableFormat, write_table
from controller.names import CHANNELS

if TYPE_CHECKING:
    from controller.model.pose import Pose
    from controller.motion.load import Motion

MAX_RATE_HZ = 100_000.0
MAX_ROWS = 20_000_000       # 20 M rows x 31 columns would be a > 3 GB CSV: surely a mistake
CLIP_TOLERANCE_DEG = 1e-6   # a constraint that moves a joint less than this did not really act
RENDER_BLOCK = 16384        # samples per block of the pose stages (15 rows x 16384 x 8 B ≈ 2 MB per work array)


@dataclass
class Rendered:
    t: np.ndarray               # (N,) s
    u_desired: np.ndarray       # (N, channels) the motion's contractions
    theta_desired: np.ndarray   # (N, channels) degrees after kinematics and the dip rule, before constraints
    theta: np.ndarray           # (N, channels) degrees after constraints
    u: np.ndarray               # (N, channels) contractions of the constrained angles
    active: np.ndarray          # (N, n_constraints) bool
    names: tuple[str, ...]      # constraint names, the columns of `active`
    channels: tuple[str, ...] = CHANNELS   # the hand's channels, the columns of the arrays

    @property
    def acted(self) -> np.ndarray:
        """``active`` limited to the samples where some joint was really moved (> CLIP_TOLERANCE_DEG).

        The constraint engine reports a bound active even for a one-ulp clamp (θ(u = 1) can be θ_max
        plus one ulp); plots and reports should not show those.
        """
        moved = np.any(np.abs(self.theta - self.theta_desired) > CLIP_TOLERANCE_DEG, axis=1)
        return self.active & moved[:, None]


@dataclass(frozen=True)
class Clip:
    """A span during which constraints held a joint away from what the motion asked for."""

    channel: str
    t_from: float
    t_to: float
    max_deg: float
    constraints: tuple[str, ...]


def check_rate(rate: float) -> float:
    if not math.isfinite(rate) or rate <= 0.0:
        raise UserError(f"--rate must be a positive number of Hz, got {rate:g}")
    if rate > MAX_RATE_HZ:
        raise UserError(f"--rate {rate:g} Hz is above the {MAX_RATE_HZ:g} Hz this renderer allows")
    return rate


def time_grid(total: float, rate: float) -> np.ndarray:
    """``k / rate`` for k = 0.. while ≤ total, plus ``total`` itself if it falls between two ticks."""
    check_rate(rate)
    if not math.isfinite(total) or total * rate + 2 > MAX_ROWS:
        raise UserError(f"rendering {total:g} s at {rate:g} Hz would make more than {MAX_ROWS} rows; lower --rate")
    n = math.floor(total * rate + 1e-9)
    if n + 2 > MAX_ROWS:
        raise UserError(f"rendering {total:g} s at {rate:g} Hz would make {n + 1} rows (limit {MAX_ROWS}); "
                        f"lower --rate")
    t = np.arange(n + 1, dtype=float) / rate
    if total - t[-1] > 1e-9 / rate:
        t = np.append(t, total)
    return t


def passes_of(motion: Motion) -> int:
    """How many passes a render covers: ``repeat`` of them (one for a looping motion)."""
    return 1 if motion.loop else max(1, int(motion.repeat))


def motion_time(t: np.ndarray, duration: float, passes: int) -> np.ndarray:
    """Render time → time within one pass (each pass restarts at 0; the very end is the end)."""
    if passes <= 1 or duration <= 0.0:
        return np.minimum(t, duration)
    k = np.floor(t / duration)
    local = t - k * duration
    return np.where(t >= passes * duration, duration, local)


def render(motion: Motion, pose: Pose, rate: float = 100.0, passes: int | None = None) -> Rendered:
    """Sample ``motion`` at ``rate`` Hz through the pose pipeline (vectorized)."""
    passes = passes_of(motion) if passes is None else passes
    duration = float(motion.duration)
    t = time_grid(duration * passes, rate)
    # One row per channel from sampling to u (no transposes between the stages), and the pose
    # stages a block of samples at a time, computing in the same few work arrays for every block, so
    # that they stay in the CPU's cache (each sample is computed alone, so the blocks change no value).
    # Rendered holds (N, channels) views of one buffer: one large allocation, which the OS maps with
    # fewer (and larger) page faults than four, and which a process that renders again gets back
    # from its heap.
    channels = tuple(getattr(pose.hand, "channels", ()) or CHANNELS)
    n = t.shape[0]
    buffer = np.empty((4, len(channels), n))
    u_desired, theta_desired, theta, u = buffer
    motion.sample_rows(motion_time(t, duration, passes), out=u_desired)
    active = np.empty((n, len(pose.names)), dtype=bool)
    width = min(RENDER_BLOCK, n)
    work = np.empty((3, len(channels), width))
    mask = np.empty((len(channels), width), dtype=bool)
    for start in range(0, n, RENDER_BLOCK):
        block = slice(start, start + RENDER_BLOCK)
        m = min(RENDER_BLOCK, n - start)
        pose.rows_into(u_desired[:, block], theta_desired[:, block], theta[:, block], u[:, block], active[block],
                       work[:, :, :m], mask[:, :m])
    return Rendered(t, u_desired.T, theta_desired.T, theta.T, u.T, active, tuple(pose.names), channels)


def csv_header(channels: tuple[str, ...] = CHANNELS) -> list[str]:
    return ["t"] + [f"{c}.{kind}" for c in channels for kind in ("u", "deg")]


def columns(r: Rendered) -> dict[str, np.ndarray]:
    """The CSV's columns by its header names (the binary formats hold these, unrounded)."""
    out = {"t": r.t}
    for j, c in enumerate(r.channels):
        out[f"{c}.u"] = r.u[:, j]
        out[f"{c}.deg"] = r.theta[:, j]
    return out


def csv_blocks(r: Rendered) -> Iterator[bytes | bytearray]:
    """The CSV as ASCII bytes, header first, then a block of rows at a time: ``%.6f`` for t and u,
    ``%.4f`` for degrees, byte for byte (``controller.formats.decimals``)."""
    yield (",".join(csv_header(r.channels)) + "\n").encode("ascii")
    k = len(r.channels)
    order = [(0, 0)] + [cell for j in range(k) for cell in ((1, j), (2, j))]
    yield from iter_format_rows([Column(r.t[:, None], 6), Column(r.u, 6), Column(r.theta, 4)], order)


def write_csv(r: Rendered, out: IO[str]) -> None:
    """Write the render CSV (header + one row per sample) to a text stream."""
    for block in csv_blocks(r):
        out.write(block.decode("ascii"))


def write_output(r: Rendered, out: IO[bytes], fmt: TableFormat) -> None:
    """Write the render to a binary stream as CSV, .npz or .parquet (``controller.formats.tables``)."""
    if fmt is TableFormat.CSV:
        for block in csv_blocks(r):
            out.write(block)
    else:
        write_table(out, fmt, columns(r))


def clips(r: Rendered, tolerance_deg: float = CLIP_TOLERANCE_DEG) -> list[Clip]:
    """Every span where the constraints changed a joint's angle by more than ``tolerance_deg``."""
    diff = np.abs(r.theta - r.theta_desired)
    out: list[Clip] = []
    for j, channel in enumerate(r.channels):
        moved = diff[:, j] > tolerance_deg
        if not moved.any():
            continue
        edges = np.flatnonzero(np.diff(np.concatenate([[0], moved.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=False):
            acted = r.acted
            names = tuple(n for k, n in enumerate(r.names) if acted[a:b, k].any()) if r.names else ()
            out.append(Clip(channel, float(r.t[a]), float(r.t[b - 1]), float(diff[a:b, j].max()), names))
    return out
