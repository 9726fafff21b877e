"""Every shipped motion renders as the golden capture did, within tolerances derived from the arithmetic.

The golden numbers (``tests/data/render-golden.npz``, written by ``tools/render_golden.py --write``) were
captured before hand configs described their own joints (issue 14); a change to the model, kinematics,
constraints or motion code that moves the render beyond rounding fails here.

The tolerances are ``tests/floats.py``'s (why those: its docstring): numpy's SIMD kernels round differently
from one CPU to another, so the golden file holds numbers, not hashes; bit-identity is a same-machine tool
(``tools/render_golden.py --bits``/``--compare-bits``). ``active`` flags may differ only at a tie.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from floats import T_TOL_S, THETA_TOL_DEG, U_TOL, assert_active_agree, tied_rows

from controller.model.hand import load_hand

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import render_golden as rg  # noqa: E402

TOLERANCES = {"t": T_TOL_S, "u_desired": U_TOL, "theta_desired": THETA_TOL_DEG, "theta": THETA_TOL_DEG, "u": U_TOL}

with np.load(rg.GOLDEN) as _golden:
    GOLDEN = {name: _golden[name] for name in _golden.files}
CASES = sorted({tuple(name.split("|")[:2]) for name in GOLDEN})


def golden(hand: str, motion: str, name: str) -> np.ndarray:
    return GOLDEN[rg.key(hand, motion, name)]


def worst_sample(motion: str, name: str, t: np.ndarray, want: np.ndarray, got: np.ndarray,
                 channels: tuple[str, ...]) -> str:
    """The sample that differs most: motion, channel, time and both values, for the failure message."""
    want2, got2 = want.reshape(len(t), -1), got.reshape(len(t), -1)
    diff = np.abs(got2 - want2)
    row, col = np.unravel_index(int(np.argmax(diff)), diff.shape)
    channel = channels[col] if want.ndim == 2 else name
    return (f"{motion}: {name} of {channel} at t = {t[row]:.6g} s: golden {float(want2[row, col])!r}, now {float(got2[row, col])!r} "
            f"(|Δ| = {diff[row, col]:.3g}, allowed {TOLERANCES[name]:g})")


def test_golden_covers_every_shipped_motion_on_both_hands() -> None:
    assert {hand for hand, _ in CASES} == {"configs/hand.yaml", "configs/hand-feetech.yaml"}
    for hand in rg.HANDS:
        motions = {m for h, m in CASES if h == hand}
        assert len(motions) >= 30
        assert any(m.startswith("sequences/") for m in motions)
    assert set(CASES) == set(rg.cases()), "a shipped motion is missing from the golden file: tools/render_golden.py --write"


@pytest.mark.parametrize(("hand", "motion"), CASES, ids=[f"{Path(h).stem}:{m}" for h, m in CASES])
def test_render_matches_golden_within_tolerance(hand: str, motion: str) -> None:
    render = rg.render_case(hand, motion)
    rows = rg.golden_rows(len(render["t"]))
    now = {name: render[name][rows] for name in (*rg.FLOAT_ARRAYS, "active")}
    channels = tuple(load_hand(ROOT / hand).channels)
    assert list(render["names"]) == list(golden(hand, motion, "names"))
    for name in rg.FLOAT_ARRAYS:
        want = golden(hand, motion, name)
        assert now[name].shape == want.shape, f"{motion}: {name} has shape {now[name].shape}, golden {want.shape}"
        if np.any(np.abs(now[name] - want) > TOLERANCES[name]):
            pytest.fail(worst_sample(motion, name, now["t"], want, now[name], channels))
    hand_model = load_hand(ROOT / hand)
    tied = tied_rows(now["theta_desired"], now["theta"], hand_model.theta_min_deg, hand_model.theta_max_deg)
    tied |= tied_rows(golden(hand, motion, "theta_desired"), golden(hand, motion, "theta"),
                      hand_model.theta_min_deg, hand_model.theta_max_deg)
    assert_active_agree(now["active"], golden(hand, motion, "active"), tied, f"{motion}: active")


def test_comparison_catches_a_change_beyond_rounding() -> None:
    """The tolerance is tight enough to see a one-in-a-billion change of one angle."""
    hand, motion = CASES[0]
    want = golden(hand, motion, "theta")
    moved = want.copy()
    moved[len(moved) // 2, 3] += 1e-8
    assert np.any(np.abs(moved - want) > THETA_TOL_DEG)
    message = worst_sample(motion, "theta", golden(hand, motion, "t"), want, moved, tuple(load_hand(ROOT / hand).channels))
    assert "theta of" in message and "|Δ| = 1e-08" in message
