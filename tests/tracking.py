"""How closely an emulated hand followed a gesture: the emulator's joint trace against the render,
aligned in time, as paper eq. (9) (shared by the play, ORCA and HopeJr emulator tests)."""
from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from controller.model.hand import HandModel
from controller.model.pose import Pose
from controller.motion.load import load_motion
from controller.motion.render import render


def trace_angles(path: Path, channels: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """An emulator ``--trace`` CSV as (t, joint angles in ``channels`` order); empty cells are NaN."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array([[float(x) if x else np.nan for x in r] for r in rows[1:]])
    return data[:, 0], data[:, [header.index(f"{c}.deg") for c in channels]]


def eq9(measured: np.ndarray, reference: np.ndarray, floor: float = 5.0) -> float:
    """Paper eq. (9) over the samples where |measured| > ``floor`` degrees."""
    keep = np.abs(measured) > floor
    return float(np.mean(np.abs(measured[keep] - reference[keep]) / np.abs(measured[keep])))


def aligned_error(trace: Path, gesture: Path, hand: HandModel, speed: float) -> tuple[float, list[int]]:
    """Eq. (9) of the moving joints (over 10° of travel in the render) at the time offset where the
    trace best matches the render played at ``speed``; and those joints' indices."""
    t, theta = trace_angles(trace, hand.channels)
    motion = load_motion(gesture, hand)
    ref = render(motion, Pose(hand, motion.given), rate=1000.0)
    moving = [j for j in range(len(hand.channels)) if np.ptp(ref.theta[:, j]) > 10.0]
    span = motion.duration / speed
    best = None
    for tau in np.arange(t[0], t[-1] - span, 0.005):
        sel = (t >= tau) & (t <= tau + span)
        tr = (t[sel] - tau) * speed
        err = sum(np.abs(theta[sel, j] - np.interp(tr, ref.t, ref.theta[:, j])).mean() for j in moving)
        if best is None or err < best[0]:
            best = (err, sel, tr)
    assert best is not None, "the trace is shorter than the motion"
    _, sel, tr = best
    measured = np.concatenate([theta[sel, j] for j in moving])
    reference = np.concatenate([np.interp(tr, ref.t, ref.theta[:, j]) for j in moving])
    return eq9(measured, reference), moving
