"""Model and library on one scale: overlap checks and quantile matching of horizons."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gesture_motion.parameter_distribution import ParameterDistribution, parameter_quantiles
from motion_planner.scale_matching import (
    QuantileMatcher,
    ScaleMatchingError,
    check_scale,
    compare_distributions,
    read_model_distribution,
    scale_warnings,
)
from motion_planner.segment_library import SegmentLibrary, Take

RNG = np.random.default_rng(3)
LIBRARY_VALUES = np.column_stack([RNG.uniform(0.3, 1.5, 2000), RNG.normal(-1.3, 0.8, 2000),
                                  RNG.normal(-2.0, 0.7, 2000), RNG.normal(1.0, 1.0, 2000), RNG.normal(0, 1.5, 2000)])
# a model one log unit faster, and half as spread, as a user's corpus model against the default library
MODEL_VALUES = LIBRARY_VALUES * np.array([1, 0.5, 0.5, 0.5, 0.5]) + np.array([0, 0.35, -1.0, 0.5, 0])


def distribution(values: np.ndarray) -> ParameterDistribution:
    return ParameterDistribution.from_dict(parameter_quantiles(values))


def test_matching_maps_the_models_quantiles_onto_the_librarys() -> None:
    model, library = distribution(MODEL_VALUES), distribution(LIBRARY_VALUES)
    matcher = QuantileMatcher().fit(model, library)
    mapped = matcher.transform(MODEL_VALUES)
    np.testing.assert_allclose(np.median(mapped, axis=0), np.median(LIBRARY_VALUES, axis=0), atol=0.05)
    for level in (0.1, 0.9):
        np.testing.assert_allclose(np.quantile(mapped, level, axis=0), np.quantile(LIBRARY_VALUES, level, axis=0),
                                   atol=0.1)
    # monotone: the order of horizons is kept
    v = np.linspace(-3, 3, 50)
    column = matcher.transform(np.column_stack([np.full(50, 0.7), v, v, v, v]))[:, 1]
    assert np.all(np.diff(column) > 0)


def test_beyond_the_outermost_quantiles_the_distance_is_kept() -> None:
    matcher = QuantileMatcher().fit(distribution(MODEL_VALUES), distribution(LIBRARY_VALUES))
    top = matcher.source_quantiles_[-1]
    far = matcher.transform(top + 1.0)
    np.testing.assert_allclose(far, matcher.target_quantiles_[-1] + 1.0)
    np.testing.assert_allclose(matcher.slope(top + 1.0), 1.0)


def test_stddevs_scale_with_the_local_slope() -> None:
    model, library = distribution(MODEL_VALUES), distribution(LIBRARY_VALUES)
    matcher = QuantileMatcher().fit(model, library)
    means = model.at(0.5)[None, :]
    _, stddevs = matcher.match_horizon(means, np.full((1, 5), 0.1))
    # the model is half as spread as the library: its horizons' uncertainty doubles, roughly
    assert 0.15 < stddevs[0, 1] < 0.3


def test_identical_distributions_overlap_fully_disjoint_ones_warn() -> None:
    same = compare_distributions(distribution(LIBRARY_VALUES), distribution(LIBRARY_VALUES))
    assert all(o.overlap == pytest.approx(1.0) and abs(o.median_level - 0.5) < 0.02 for o in same)
    assert scale_warnings(same) == []
    shifted = compare_distributions(distribution(LIBRARY_VALUES + np.array([0, 5.0, 0, 0, 0])),
                                    distribution(LIBRARY_VALUES))
    messages = scale_warnings(shifted)
    assert len(messages) == 1 and messages[0].startswith("log_velocity") and "0% overlap" in messages[0]


def small_library() -> SegmentLibrary:
    n = 12
    take = Take("t", 1 / 30, ("pelvis",), np.tile([0.0, 0.0, 0.0, 1.0], (n * 4, 1, 1)), np.zeros((n * 4, 6)),
                np.arange(0, n * 4 + 1, 4), LIBRARY_VALUES[:n])
    return SegmentLibrary.from_takes([take])


def model_file(path: Path, settings: dict) -> Path:
    metadata = {"format_version": 1, "settings": settings}
    with open(path, "wb") as handle:
        np.savez(handle, __metadata__=np.array(json.dumps(metadata)))
    return path


def test_check_scale_reads_the_model_file_and_builds_the_matcher(tmp_path: Path) -> None:
    summary = {"training": parameter_quantiles(MODEL_VALUES), "predicted": parameter_quantiles(MODEL_VALUES + 5.0)}
    path = model_file(tmp_path / "model.npz", {"parameter_quantiles": summary})
    assert read_model_distribution(path).at(0.5)[1] == pytest.approx(np.median(MODEL_VALUES[:, 1] + 5.0), abs=1e-5)
    check = check_scale(small_library(), path, "quantile")
    assert check.matcher is not None and check.warnings  # 5 log units apart: no overlap
    off = check_scale(small_library(), path, "off")
    assert off.matcher is None and off.warnings and any("quantile" in line for line in off.info)


def test_check_scale_errors_name_what_is_missing(tmp_path: Path) -> None:
    with pytest.raises(ScaleMatchingError, match="needs model_path"):
        check_scale(small_library(), "", "quantile")
    old = model_file(tmp_path / "old.npz", {"reading": "magnitude"})
    with pytest.raises(ScaleMatchingError, match="stores no parameter distribution"):
        check_scale(small_library(), old, "quantile")
    assert check_scale(small_library(), old, "off").warnings  # a warning only
    with pytest.raises(ScaleMatchingError, match="no such file"):
        read_model_distribution(tmp_path / "missing.npz")
    with pytest.raises(ScaleMatchingError, match="expected one of"):
        check_scale(small_library(), old, "sideways")


def test_the_planner_session_matches_horizons_when_asked(tmp_path: Path) -> None:
    from motion_planner.default_library import build_synthetic_library
    from motion_planner.joint_map import load_joint_map
    from motion_planner.node_parameters import PARAMETERS, stream_session

    library = build_synthetic_library(seed=2, minutes=1.0)
    faster = library.parameters + np.array([0.0, 1.0, 0.0, 0.0, 0.0])  # a model one log unit faster
    summary = {"training": parameter_quantiles(faster), "predicted": parameter_quantiles(
        faster, weights=library.duration_s)}
    path = model_file(tmp_path / "model.npz", {"parameter_quantiles": summary})
    warnings: list[tuple[str, str]] = []
    p = dict(PARAMETERS.defaults(), model_path=str(path), horizon_scale_matching="quantile")
    session = stream_session(p, library, load_joint_map("character"), False,
                             lambda kind, text, now: warnings.append((kind, text)))
    assert warnings and warnings[0][0] == "model_library_scale" and "quantile-matched" in warnings[0][1]
    median = ParameterDistribution.from_dict(summary["predicted"]).at(0.5)
    session.on_horizon(np.tile(median, (10, 1)), np.full((10, 5), 0.1), 0.0, 0.1, 0.0)
    assert session.latest_horizon is not None
    matched = session.latest_horizon[0]
    np.testing.assert_allclose(matched[:, 1], median[1] - 1.0, atol=0.05)  # back on the library's scale
    p_off = dict(p, horizon_scale_matching="off")
    off = stream_session(p_off, library, load_joint_map("character"), False, lambda *a: None)
    off.on_horizon(np.tile(median, (10, 1)), np.full((10, 5), 0.1), 0.0, 0.1, 0.0)
    assert off.latest_horizon is not None
    np.testing.assert_allclose(off.latest_horizon[0][:, 1], median[1])
