"""The default library: labelled gesture and rest segments of the character, hands out of the body."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from motion_planner import default_library
from motion_planner.segment_library import PARAMETER_NAMES, REST_KINDS, SegmentLibrary


@pytest.fixture(scope="module")
def library() -> SegmentLibrary:
    return default_library.build_synthetic_library(seed=1, minutes=1.0)


def test_segments_are_labelled_with_many_kinds(library: SegmentLibrary) -> None:
    kinds = library.segment_kinds
    assert kinds is not None and len(kinds) == library.n_segments
    counts = Counter(kinds)
    assert len(set(counts) - set(REST_KINDS)) >= 5, counts
    assert 0 < library.rest_segments().sum() < library.n_segments / 2


def test_rest_segments_are_the_slow_ones(library: SegmentLibrary) -> None:
    v = library.parameters[:, PARAMETER_NAMES.index("log_velocity")]
    rest = library.rest_segments()
    assert np.median(v[rest]) < np.median(v[~rest]) - 1.0


def test_metadata_holds_quantiles_version_and_collision_counts(library: SegmentLibrary, tmp_path: Path) -> None:
    quantiles = library.metadata["parameter_quantiles"]
    assert set(PARAMETER_NAMES) <= set(quantiles) and len(quantiles["levels"]) == len(quantiles["log_velocity"])
    assert np.all(np.diff(quantiles["log_velocity"]) >= 0)
    assert library.metadata["generator_version"] == default_library.GENERATOR_VERSION
    assert library.metadata["segments_rejected_for_collision"] >= 0
    loaded = SegmentLibrary.load(library.save(tmp_path / "lib.npz"))
    assert loaded.segment_kinds == library.segment_kinds


def test_subset_keeps_the_labels_aligned(library: SegmentLibrary) -> None:
    chosen = np.flatnonzero(library.rest_segments())[:3]
    part = library.subset(chosen)
    assert part.segment_kinds == [library.segment_kinds[k] for k in chosen]  # type: ignore[index]
    assert part.rest_segments().all()


def test_an_old_cache_is_rebuilt(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, library: SegmentLibrary) -> None:
    monkeypatch.setenv("GESTURE_ROOT", str(tmp_path))
    path = default_library.default_library_path(seed=1, minutes=1.0)
    assert f"v{default_library.GENERATOR_VERSION}" in path.name
    path.parent.mkdir(parents=True)
    stale = library.subset([0, 1])
    stale.metadata["generator_version"] = "1"
    stale.save(path)
    rebuilt = default_library.load_default_library(seed=1, minutes=1.0)
    assert rebuilt.n_segments == library.n_segments
    assert SegmentLibrary.load(path).metadata["generator_version"] == default_library.GENERATOR_VERSION
