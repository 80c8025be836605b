"""Quantile summaries of the five motion parameters."""

from __future__ import annotations

import numpy as np
import pytest

from gesture_motion.parameter_distribution import (
    PARAMETER_NAMES,
    ParameterDistribution,
    parameter_quantiles,
    weighted_quantiles,
)


def test_weights_pull_quantiles_toward_heavy_values() -> None:
    values = np.array([[0.0], [1.0], [2.0]])
    assert weighted_quantiles(values, [0.5])[0, 0] == pytest.approx(1.0)
    assert weighted_quantiles(values, [0.5], np.array([1.0, 1.0, 20.0]))[0, 0] > 1.8  # most weight sits on 2
    np.testing.assert_allclose(weighted_quantiles(values, [0.25, 0.5, 0.75], np.ones(3)),
                               [[0.25], [1.0], [1.75]])  # equal weights: the values at levels 1/6, 1/2, 5/6


def test_summary_round_trips_and_reads_levels() -> None:
    rng = np.random.default_rng(0)
    parameters = rng.normal(size=(500, 5)) + np.arange(5)
    summary = parameter_quantiles(parameters)
    distribution = ParameterDistribution.from_dict(summary)
    np.testing.assert_allclose(distribution.at(0.5), np.median(parameters, axis=0), atol=1e-5)
    assert set(summary) == {"levels", *PARAMETER_NAMES}


def test_bad_summaries_are_named() -> None:
    good = parameter_quantiles(np.random.default_rng(1).normal(size=(50, 5)))
    with pytest.raises(ValueError, match="missing"):
        ParameterDistribution.from_dict({"levels": good["levels"]}, "lib.npz")
    decreasing = dict(good, log_velocity=good["log_velocity"][::-1])
    with pytest.raises(ValueError, match="log_velocity"):
        ParameterDistribution.from_dict(decreasing)
    with pytest.raises(ValueError, match="levels"):
        ParameterDistribution.from_dict(dict(good, levels=[0.0, 0.5, 1.0, 1, 1, 1, 1]))
    with pytest.raises(ValueError, match=r"\(N >= 1, 5\)"):
        parameter_quantiles(np.zeros((3, 4)))
