"""Fitting a busy recording (many corners): the sparse joint refinement agrees with the dense one,
the bound that skips monotone families is a true bound, and a sawtooth of many cycles is fitted
within tolerance, one segment per ramp or so, in time that grows with the corners."""
from __future__ import annotations

import math

import numpy as np
import pytest
from floats import assert_close

from controller.fit import segments as fitting
from controller.fit.segments import FAMILIES, MONOTONE, channel_theta_of_u, fit_channel, monotone_miss
from controller.model.hand import load_hand
from controller.names import CHANNEL_INDEX

pytest.importorskip("scipy", reason="fitting needs the [fit] extra (scipy)")


@pytest.fixture(scope="module")
def theta_of_u(root):
    hand = load_hand(root / "configs" / "hand.yaml")
    return channel_theta_of_u(hand.kinematics, CHANNEL_INDEX["index.mcp"], np.asarray(hand.u0))


def test_the_sparse_jacobian_has_the_dense_entries() -> None:
    names = ["linear", "power", "hold", "cosine", "exp", "log", "cosine", "linear"]
    layout = fitting._Layout([FAMILIES[n] for n in names], 0.0, 8.0)
    rng = np.random.default_rng(4)
    b_at, q_at, t_at = layout.index()
    x = np.empty(t_at[-1] + 1)
    x[0] = 0.4
    for i, name in enumerate(names):
        if b_at[i] is not None:
            x[b_at[i]] = rng.uniform(0.2, 0.9)
        if q_at[i] is not None:
            lo, hi = FAMILIES[name].log_q_bounds
            x[q_at[i]] = rng.uniform(lo, min(hi, lo + 2.0))
    x[t_at] = np.arange(1, len(names)) + rng.uniform(-0.3, 0.3, len(names) - 1)
    t = np.sort(rng.uniform(0.0, 8.0, 700))
    u_dense, dense = layout.model(x, t, jacobian=True)
    u_sparse, sparse = layout.model_sparse(x, t)
    assert_close(u_sparse, u_dense, 1e-15, "u")
    assert_close(layout.model(x, t)[0], u_dense, 1e-15, "u without the Jacobian")
    assert_close(sparse.toarray(), dense, 1e-12, "∂u/∂x")
    assert sparse.has_canonical_format            # each row's columns in order, none twice


@pytest.mark.parametrize("seed", range(20))
def test_no_monotone_curve_beats_the_monotone_bound(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40))
    theta = np.cumsum(rng.normal(0, 3, n))
    bound = monotone_miss(theta)
    # the best monotone fits by isotonic regression (L1 is at most what L2's solution gives, so check
    # many monotone candidates: every running max/min of a shifted copy, and the L2 solutions)
    candidates = [np.maximum.accumulate(theta), np.minimum.accumulate(theta),
                  np.maximum.accumulate(theta[::-1])[::-1], np.minimum.accumulate(theta[::-1])[::-1]]
    for c in list(candidates):
        for k in np.linspace(-3, 3, 13):
            candidates.append(c + k)
    for c in candidates:
        assert np.mean(np.abs(theta - c)) >= bound - 1e-12


def test_the_monotone_families_are_monotone_over_their_parameter_range() -> None:
    s = np.linspace(0.0, 1.0, 2001)
    for name in MONOTONE:
        fam = FAMILIES[name]
        qs = [0.0] if fam.q_bounds is None else np.exp(np.linspace(*fam.log_q_bounds, 25))
        for q in qs:
            w = fam.w(s, float(q))
            steps = np.diff(w)
            assert np.all(steps >= -1e-12) or np.all(steps <= 1e-12), (name, q)
    assert "cosine" not in MONOTONE


def test_a_periodic_family_is_monotone_up_to_its_monotone_cycles() -> None:
    s = np.linspace(0.0, 1.0, 2001)
    for name, cycles in fitting.MONOTONE_CYCLES.items():
        fam = FAMILIES[name]
        assert fam.q_bounds is not None and fam.grid, name
        for q in np.linspace(fam.q_bounds[0], cycles, 25):
            steps = np.diff(fam.w(s, float(q)))
            assert np.all(steps >= -1e-12) or np.all(steps <= 1e-12), (name, q)
        steps = np.diff(fam.w(s, 1.05 * cycles))       # just past it, it turns
        assert not (np.all(steps >= -1e-12) or np.all(steps <= 1e-12)), name


def _stretch(hand, theta_of_u, theta: np.ndarray) -> fitting.Samples:
    i = CHANNEL_INDEX["index.mcp"]
    u = np.asarray(hand.kinematics.u_from_theta_rows(np.tile(theta, (len(hand.channels), 1))))[i]
    t = np.linspace(0.0, 0.01 * (len(theta) - 1), len(theta))
    return fitting._Series(t, u, theta, theta_of_u, 0.5).samples(0, len(theta) - 1)


@pytest.mark.parametrize("seed", range(12))
def test_a_periodic_family_skipped_as_monotone_cannot_beat_the_monotone_bound(root, theta_of_u, seed) -> None:
    # On the few samples where the search skips cosine with the monotone families, its best fit of a
    # corner (a V, which a turning cosine follows) still misses by at least the monotone bound.
    hand = load_hand(root / "configs" / "hand.yaml")
    rng = np.random.default_rng(seed)
    checked = 0
    for n in range(4, 10):
        corner = 30.0 + 25.0 * np.abs(np.linspace(-1.0, 1.0, n) - rng.uniform(-0.3, 0.3)) + rng.normal(0, 0.2, n)
        x = _stretch(hand, theta_of_u, corner)
        for name in fitting.MONOTONE_CYCLES:
            if fitting._monotone_here(name, n):
                checked += 1
                assert fitting.fit_segment(FAMILIES[name], x, theta_of_u).deg_mean >= monotone_miss(corner) - 1e-9, (name, n)
    assert checked >= 2


@pytest.mark.parametrize("seed", range(8))
def test_a_fit_that_skips_its_peak_passes_or_fails_as_one_that_computes_it(root, theta_of_u, seed) -> None:
    hand = load_hand(root / "configs" / "hand.yaml")
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 40))
    theta = 35.0 + np.cumsum(rng.normal(0, 1.0, n))
    x = _stretch(hand, theta_of_u, theta)
    for tol in (0.05, 0.3, 1.0, 3.0):
        for name, fam in FAMILIES.items():
            full, lean = fitting.fit_segment(fam, x, theta_of_u), fitting.fit_segment(fam, x, theta_of_u, tol)
            assert fitting.passes(lean, tol) == fitting.passes(full, tol), (name, tol)
            assert (lean.deg_mean, lean.sse_deg, lean.a, lean.b, lean.q) == \
                (full.deg_mean, full.sse_deg, full.a, full.b, full.q)
            assert lean.deg_peak == (full.deg_peak if full.deg_mean <= tol else math.inf)


def sawtooth(cycles: int, samples: int, noise: float = 0.1, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 2.0 * cycles, samples)
    phase = (t / t[-1] * cycles) % 1.0
    tri = np.where(phase < 0.5, 2 * phase, 2 - 2 * phase)
    return t, 10.0 + 50.0 * tri + np.random.default_rng(seed).normal(0, noise, samples)


def test_a_sawtooth_of_many_corners_is_fitted_ramp_by_ramp(root, theta_of_u, monkeypatch) -> None:
    hand = load_hand(root / "configs" / "hand.yaml")
    i = CHANNEL_INDEX["index.mcp"]
    cycles = 15
    t, theta = sawtooth(cycles, 750)
    u = np.asarray(hand.kinematics.u_from_theta_rows(np.tile(theta, (len(hand.channels), 1))))[i]
    fit = fit_channel(t, u, theta, theta_of_u)
    assert 2 * cycles <= len(fit.segments) <= 4 * cycles + 2
    assert fit.mean_deg <= fit.tolerance
    assert fit.eps < 0.03
    # the same channel through the dense refinement: the sparse one is as good
    monkeypatch.setattr(fitting, "DENSE_REFINE_PARAMS", 10 ** 6)
    dense = fit_channel(t, u, theta, theta_of_u)
    assert fit.mean_deg <= dense.mean_deg * 1.05 + 0.01
    assert math.isclose(fit.eps, dense.eps, rel_tol=0.1, abs_tol=1e-3)
