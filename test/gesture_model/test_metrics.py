"""Err, CrossCorr and banded DTW of Levine (2009), section 6.1, on hand-made series."""

from __future__ import annotations

import numpy as np
import pytest

from gesture_model.metrics import (
    cross_correlation,
    dtw_path,
    dtw_warp,
    evaluate_sequences,
    evaluate_series,
    mean_squared_error,
    squared_error,
)


def reference_dtw_cost(g: np.ndarray, s: np.ndarray, band: int) -> float:
    """Full-matrix DTW with the report's boundary rows and D = inf outside the band."""
    n = g.size
    cost = (g[:, None] - s[None, :]) ** 2 / np.maximum((g[:, None] + s[None, :]) ** 2, 1e-12)
    i, j = np.indices((n, n))
    cost[np.abs(i - j) > band] = np.inf
    table = np.full((n, n), np.inf)
    table[0, 0] = cost[0, 0]
    for k in range(1, n):
        table[0, k] = cost[0, k] + table[0, k - 1]
        table[k, 0] = cost[k, 0] + table[k - 1, 0]
    for a in range(1, n):
        for b in range(1, n):
            table[a, b] = cost[a, b] + min(table[a - 1, b - 1], table[a - 1, b], table[a, b - 1])
    return float(table[-1, -1])


def path_cost(g: np.ndarray, s: np.ndarray, path: np.ndarray) -> float:
    return float(squared_error(g[path[:, 0]], s[path[:, 1]]).sum())


def test_err_per_step_matches_the_formula() -> None:
    g = np.array([[1.0, 2.0], [3.0, -1.0]])
    s = np.array([[3.0, 2.0], [1.0, 0.0]])
    expected = np.array([[4.0 / 16.0, 0.0], [4.0 / 16.0, 1.0 / 1.0]])
    np.testing.assert_allclose(squared_error(g, s), expected)
    np.testing.assert_allclose(mean_squared_error(g, s), expected.mean(axis=0))


def test_err_of_two_zeros_is_zero() -> None:
    assert squared_error([0.0, 1.0], [0.0, 1.0]).tolist() == [[0.0], [0.0]]


def test_cross_correlation_is_pearson_per_parameter() -> None:
    rng = np.random.default_rng(0)
    g = rng.normal(size=(50, 5))
    s = 0.5 * g + rng.normal(size=(50, 5))
    expected = [np.corrcoef(g[:, k], s[:, k])[0, 1] for k in range(5)]
    np.testing.assert_allclose(cross_correlation(g, s), expected)
    np.testing.assert_allclose(cross_correlation(g, 3.0 * g + 1.0), np.ones(5))
    np.testing.assert_allclose(cross_correlation(g, -g), -np.ones(5))


def test_constant_synthesis_has_zero_cross_correlation() -> None:
    g = np.arange(10.0)
    assert cross_correlation(g, np.full(10, 4.5)).tolist() == [0.0]


def test_reports_shifted_spike_example() -> None:
    """Section 6.1: a spike one step late scores worse than no spike; DTW aligns it."""
    n, i = 15, 6
    truth = np.zeros(n)
    truth[i] = 1.0
    late = np.zeros(n)
    late[i + 1] = 1.0
    flat = np.zeros(n)
    late_scores, flat_scores = evaluate_series(truth, late), evaluate_series(truth, flat)
    assert late_scores.err[0] > flat_scores.err[0]
    assert late_scores.cross_corr[0] < flat_scores.cross_corr[0]
    assert late_scores.cross_corr_dtw[0] == pytest.approx(1.0)
    assert late_scores.err_dtw[0] == pytest.approx(0.0)
    np.testing.assert_array_equal(dtw_warp(truth, late)[:, 0], truth)


def test_dtw_band_limits_the_shift() -> None:
    n = 20
    truth = np.zeros(n)
    truth[8] = 1.0
    for shift, recovered in [(3, True), (4, False)]:
        synth = np.zeros(n)
        synth[8 + shift] = 1.0
        path = dtw_path(truth, synth, band=3)
        assert np.all(np.abs(path[:, 0] - path[:, 1]) <= 3)
        assert bool(evaluate_series(truth, synth).cross_corr_dtw[0] == pytest.approx(1.0)) is recovered


def test_dtw_path_fixes_both_ends_and_is_monotone() -> None:
    rng = np.random.default_rng(1)
    g, s = rng.normal(size=30) + 3, rng.normal(size=30) + 3
    path = dtw_path(g, s)
    assert path[0].tolist() == [0, 0]
    assert path[-1].tolist() == [29, 29]
    steps = np.diff(path, axis=0)
    assert np.all((steps >= 0) & (steps <= 1)) and np.all(steps.sum(axis=1) >= 1)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("band", [0, 1, 3])
def test_dtw_path_has_the_optimal_cost(seed: int, band: int) -> None:
    rng = np.random.default_rng(seed)
    g, s = rng.gamma(2.0, size=25), rng.gamma(2.0, size=25)
    path = dtw_path(g, s, band=band)
    assert path_cost(g, s, path) == pytest.approx(reference_dtw_cost(g, s, band), rel=1e-12)


def test_identical_series_align_on_the_diagonal() -> None:
    g = np.linspace(1.0, 2.0, 12)
    path = dtw_path(g, g.copy())
    np.testing.assert_array_equal(path, np.column_stack([np.arange(12), np.arange(12)]))


def test_several_utterances_are_warped_separately_and_pooled() -> None:
    rng = np.random.default_rng(2)
    truths = [rng.normal(size=(20, 5)) + 2.0 for _ in range(3)]
    synths = [t + 0.3 * rng.normal(size=t.shape) for t in truths]
    pooled = evaluate_sequences(truths, synths)
    np.testing.assert_allclose(pooled.cross_corr, cross_correlation(np.vstack(truths), np.vstack(synths)))
    warped = np.vstack([dtw_warp(t, s) for t, s in zip(truths, synths, strict=True)])
    np.testing.assert_allclose(pooled.err_dtw, mean_squared_error(np.vstack(truths), warped))
    assert np.all(pooled.err_dtw <= pooled.err + 1e-12)


def test_invalid_inputs_are_named() -> None:
    with pytest.raises(ValueError, match="equal"):
        evaluate_series(np.zeros((4, 5)), np.zeros((5, 5)))
    with pytest.raises(ValueError, match="finite"):
        cross_correlation([0.0, np.nan], [1.0, 2.0])
    with pytest.raises(ValueError, match="same"):
        evaluate_sequences([np.zeros((3, 5))], [])
