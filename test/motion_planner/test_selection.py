"""Segment distance, successor matrix, prefix-sum parameter cost, and selection (sections 7.2, 7.3, 8.1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesture_motion.bvh import read_bvh
from gesture_motion.motion_parameters import motion_parameters_of, parameters_on_grid
from gesture_motion.skeleton import load_skeleton_map
from motion_planner.segment_distance import SegmentDistance, log_rescale
from motion_planner.segment_library import SegmentLibrary
from motion_planner.selection import Horizon, HorizonError, SegmentSelector, parameter_cost


def test_distance_is_zero_on_the_diagonal_symmetric_and_positive(make_library) -> None:  # type: ignore[no-untyped-def]
    dist = SegmentDistance(make_library(1))
    n = dist.library.n_segments
    d = np.stack([dist.distance_row(i) for i in range(n)])
    assert np.allclose(np.diag(d), 0.0)
    assert np.allclose(d, d.T, atol=1e-5)
    assert np.all(d[~np.eye(n, dtype=bool)] > 0)
    assert dist.distance(2, 5) == pytest.approx(d[2, 5], abs=1e-5)  # pose products in float32


def test_successor_rows_match_the_definition_and_natural_successors_are_free(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(2)
    dist = SegmentDistance(lib)
    full = dist.successor_matrix()
    for i in range(lib.n_segments):
        row = dist.successor_row(i)
        assert np.allclose(row, full[i], atol=1e-4)
        for j in (0, 3, lib.n_segments - 1):
            prec, foll = lib.preceding[j], lib.following[i]
            expected = (dist.distance(i, prec) if prec >= 0 else dist.median_distance) + (
                dist.distance(foll, j) if foll >= 0 else dist.median_distance)
            assert row[j] == pytest.approx(expected, abs=1e-5)
        if lib.following[i] >= 0:
            assert row[lib.following[i]] == pytest.approx(0.0, abs=1e-9)


def test_log_rescale_keeps_direction_and_compresses_length() -> None:
    v = np.array([[3.0, 4.0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]])
    out = log_rescale(v, 1.0)
    assert np.linalg.norm(out[0]) == pytest.approx(np.log1p(5.0))
    assert np.allclose(out[0] / np.linalg.norm(out[0]), v[0] / 5.0)
    assert np.all(out[1] == 0)


def test_parameter_cost_averages_the_prediction_over_the_segment_span() -> None:
    rng = np.random.default_rng(0)
    means = rng.normal(size=(9, 5))
    params = rng.normal(size=(4, 5))
    # integer spans: exactly (P_{t'+l} - P_{t'}) / l of section 7.2
    cost = parameter_cost(params, np.array([1, 2, 3, 4.0]), means, 2.0)
    for s, length in enumerate([1, 2, 3, 4]):
        avg = means[2 : 2 + length].mean(axis=0)
        assert cost[s] == pytest.approx(np.mean((params[s] - avg) ** 2))
    # fractional start and length: the exact average of the piecewise-constant prediction
    fine = np.repeat(means, 1000, axis=0)  # 1000 samples per step
    cost = parameter_cost(params[:1], np.array([2.35]), means, 1.4)
    avg = fine[1400:3750].mean(axis=0)
    assert cost[0] == pytest.approx(np.mean((params[0] - avg) ** 2), rel=1e-3)
    # past the end of the horizon the last step is held
    cost = parameter_cost(params[:1], np.array([4.0]), means, 7.0)
    avg = (means[7] + means[8] + 2 * means[8]) / 4
    assert cost[0] == pytest.approx(np.mean((params[0] - avg) ** 2))


def test_parameter_cost_before_the_horizon_and_in_float32() -> None:
    rng = np.random.default_rng(1)
    means = rng.normal(size=(9, 5))
    params = rng.normal(size=(50, 5))
    lengths = rng.uniform(0.2, 12.0, size=50)
    scale = rng.uniform(0.5, 2.0, size=5)
    # starting 1.5 steps before the first step: y_0 is held there
    cost = parameter_cost(params[:1], np.array([2.0]), means, -1.5)
    avg = (1.5 * means[0] + 0.5 * means[0]) / 2.0
    assert cost[0] == pytest.approx(np.mean((params[0] - avg) ** 2))
    # the selector's path: float32 Y / sigma, kept transposed, and the horizon scaled alike
    reference = parameter_cost(params, lengths, means, 0.7, scale)
    scaled_t = np.ascontiguousarray((params / scale).T, dtype=np.float32)
    fast = parameter_cost(scaled_t.T, lengths.astype(np.float32), means / scale, 0.7)
    assert fast.dtype == np.float32
    assert np.allclose(fast, reference, rtol=1e-4, atol=1e-5)


def test_greedy_selection_finds_the_segment_that_matches_the_horizon(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(3)
    selector = SegmentSelector(lib, smoothness_weight=0.0)
    period = 1 / 3
    for j in (0, 7, lib.n_segments - 1):
        horizon = Horizon(np.tile(lib.parameters[j], (9, 1)), np.zeros((9, 5)), 10.0, period)
        assert selector.select(None, horizon, 10.0).index == j
    # the smoothness term prefers the natural successor when the parameters do not discriminate
    flat = Horizon(np.tile(lib.parameters.mean(axis=0), (9, 1)), np.zeros((9, 5)), 0.0, period)
    smooth = SegmentSelector(lib, smoothness_weight=1.0, parameter_weight=0.0)
    assert smooth.select(4, flat, 0.0).index == lib.following[4]


def test_stochastic_selection_is_seeded_and_follows_the_horizon_uncertainty(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(4)
    means = np.tile(lib.parameters[5], (9, 1))

    def picks(stddev: float, seed: int) -> list[int]:
        sel = SegmentSelector(lib, stochastic=True, k_best=6, temperature=1.0, seed=seed, smoothness_weight=0.0)
        horizon = Horizon(means, np.full((9, 5), stddev) * lib.parameters.std(axis=0), 0.0, 1 / 3)
        return [sel.select(None, horizon, 0.0).index for _ in range(200)]

    assert picks(0.0, 1) == [5] * 200  # a certain horizon: the greedy choice
    assert picks(2.0, 1) == picks(2.0, 1)  # same seed, same choices
    uncertain = picks(2.0, 2)
    assert len(set(uncertain)) > 2 and uncertain.count(5) > 200 / 6  # spread, best still the most likely
    sel = SegmentSelector(lib, stochastic=True, k_best=6, seed=0)
    result = sel.select(3, Horizon(means, np.ones((9, 5)), 0.0, 1 / 3), 0.0)
    assert len(result.candidates) == 6 and result.probabilities.sum() == pytest.approx(1.0)
    assert result.index in result.candidates


def test_bad_horizons_are_rejected_with_the_reason() -> None:
    with pytest.raises(HorizonError, match="means"):
        Horizon(np.zeros((4, 3)), np.zeros((4, 3)), 0.0, 1 / 3)
    with pytest.raises(HorizonError, match="nan"):
        Horizon(np.full((4, 5), np.nan), np.zeros((4, 5)), 0.0, 1 / 3)
    with pytest.raises(HorizonError, match="step_period"):
        Horizon(np.zeros((4, 5)), np.zeros((4, 5)), 0.0, 0.0)
    with pytest.raises(HorizonError, match="stddevs"):
        Horizon(np.zeros((4, 5)), -np.ones((4, 5)), 0.0, 0.3)


def _synthesize(library: SegmentLibrary, truth: np.ndarray, period: float, choose) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Run the planner's timeline offline: the next segment starts where the current one ends, chosen
    with a 9-step horizon of ``truth`` starting at the current step; returns the chosen parameters per step."""
    t, current, starts, chosen = 0.0, None, [], []
    while t < len(truth) * period:
        k = int(t / period)
        horizon = Horizon(truth[k : k + 9], np.zeros_like(truth[k : k + 9]), k * period, period)
        current = choose(current, horizon, t)
        starts.append(t)
        chosen.append(current)
        t += float(library.duration_s[current])
    centres = (np.arange(len(truth)) + 0.5) * period
    which = np.searchsorted(np.array(starts), centres, side="right") - 1
    return library.parameters[np.array(chosen)[which]]


def _cross_corr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """CrossCorr of section 6.1 per parameter (normalised cross-correlation at lag 0)."""
    a = (a - a.mean(axis=0)) / a.std(axis=0)
    b = (b - b.mean(axis=0)) / np.where(b.std(axis=0) > 0, b.std(axis=0), 1.0)
    return np.asarray((a * b).mean(axis=0))


def test_selection_from_ground_truth_parameters_tracks_a_held_out_take(genea_library: SegmentLibrary,
                                                                       genea_paths: list[Path]) -> None:
    """Library from GENEA sample 1; ground truth (T, V, D, A, C) of sample 2 on the 3-steps/s grid."""
    motion = read_bvh(genea_paths[1])
    segments, params = motion_parameters_of(motion, load_skeleton_map("genea2023"))
    _, truth = parameters_on_grid(segments, params, steps_per_second=3.0)
    period = 1 / 3
    selector = SegmentSelector(genea_library)  # default weights: smoothness and parameters both 1
    planned = _cross_corr(truth, _synthesize(genea_library, truth, period,
                                             lambda c, h, t: selector.select(c, h, t).index))
    rng = np.random.default_rng(0)
    controls = np.stack([
        _cross_corr(truth, _synthesize(genea_library, truth, period,
                                       lambda c, h, t: int(rng.integers(genea_library.n_segments))))
        for _ in range(10)
    ])
    control = controls.mean(axis=0)
    print("CrossCorr (T, V, D, A, C) planner:", np.round(planned, 2), "random control:", np.round(control, 2))
    # measured: planner 0.53 0.65 0.62 0.68 0.73 vs random about 0 (35-segment library, 94 steps)
    assert np.all(planned >= 0.4)
    assert np.all(planned - control >= 0.3)


def test_precomputed_and_on_demand_successor_costs_agree(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(6)
    horizon = Horizon(lib.parameters[:9], np.ones((9, 5)), 0.0, 1 / 3)
    small = SegmentSelector(lib)  # precomputes S
    large = SegmentSelector(lib, precompute_max_segments=0)  # rows on demand, as for 10,000 segments
    assert small.successor_matrix_ is not None and large.successor_matrix_ is None
    for current in (0, 5, lib.n_segments - 1):
        assert np.allclose(small.costs(current, horizon, 0.4)[0], large.costs(current, horizon, 0.4)[0], atol=1e-5)
        assert small.select(current, horizon, 0.4).index == large.select(current, horizon, 0.4).index
