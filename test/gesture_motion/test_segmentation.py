"""Gesture-phase segmentation (section 2.2) on constructed z series and on the real samples."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from gesture_motion.bvh import read_bvh
from gesture_motion.segmentation import GesturePhaseSegmenter, motion_energy, motion_energy_of
from gesture_motion.skeleton import detect_skeleton_map

DT = 0.1


def edges(segments) -> list[int]:  # type: ignore[no-untyped-def]
    return [segments[0].start_frame] + [s.end_frame for s in segments]


def blocks(*parts: tuple[float, int]) -> np.ndarray:
    return np.concatenate([np.full(n, value) for value, n in parts])


def test_motion_energy_is_the_weighted_sum_of_squared_speeds() -> None:
    omega = np.array([[[1.0, 2.0, 2.0], [0.0, 3.0, 4.0]], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    z = motion_energy(omega, [2.0, 0.5])
    np.testing.assert_allclose(z, [2 * 9 + 0.5 * 25, 0.5 * 1])
    with pytest.raises(ValueError, match="weights must be"):
        motion_energy(omega, [1.0])


def test_boundaries_at_threshold_crossings() -> None:
    z = blocks((0.1, 5), (10.0, 5), (0.1, 5), (10.0, 5))
    segmenter = GesturePhaseSegmenter(threshold=1.0, z_reference=1.0, smoothing_s=0.0, min_length_s=0.3,
                                      max_length_s=5.0)
    segments = segmenter.segment(z, DT)
    assert edges(segments) == [0, 5, 10, 15, 20]
    assert segments[1].start_s == pytest.approx(0.5) and segments[1].duration_s == pytest.approx(0.5)
    assert segments[1].energy_integral == pytest.approx(10.0 * 5 * DT)


def test_short_weak_blip_is_merged_into_the_following_segment() -> None:
    z = blocks((0.1, 10), (2.0, 1), (0.1, 10))  # 0.1 s just above threshold, integral 0.2
    segmenter = GesturePhaseSegmenter(threshold=1.0, z_reference=1.0, smoothing_s=0.0, min_length_s=0.3,
                                      min_integral=1.0, max_length_s=5.0)
    assert edges(segmenter.segment(z, DT)) == [0, 10, 21]


def test_short_vigorous_stroke_is_kept_by_its_integral() -> None:
    z = blocks((0.1, 10), (50.0, 2), (0.1, 10))  # 0.2 s, integral 10 >= min_integral
    segmenter = GesturePhaseSegmenter(threshold=1.0, z_reference=1.0, smoothing_s=0.0, min_length_s=0.3,
                                      min_integral=1.0, max_length_s=5.0)
    assert edges(segmenter.segment(z, DT)) == [0, 10, 12, 22]


def test_too_short_tail_joins_the_previous_segment() -> None:
    z = blocks((0.1, 10), (10.0, 1))
    segmenter = GesturePhaseSegmenter(z_reference=1.0, smoothing_s=0.0, min_integral=5.0)
    assert edges(segmenter.segment(z, DT)) == [0, 11]


def test_long_segments_are_split_at_their_deepest_dips() -> None:
    # 6 s of hold with dips at frames 20 and 41: max 2.5 s forces two cuts, placed at the dips
    z = np.full(60, 0.5)
    z[20], z[41] = 0.05, 0.1
    segmenter = GesturePhaseSegmenter(z_reference=1.0, smoothing_s=0.0, max_length_s=2.5)
    segments = segmenter.segment(z, DT)
    assert edges(segments) == [0, 20, 41, 60]
    assert all(s.duration_s <= 2.5 + 1e-9 for s in segments)


def test_segments_tile_and_respect_bounds_on_noise() -> None:
    rng = np.random.default_rng(0)
    z = rng.lognormal(0.0, 1.5, size=600)
    segmenter = GesturePhaseSegmenter()
    segments = segmenter.segment(z, 1 / 30)
    assert edges(segments)[0] == 0 and edges(segments)[-1] == 600
    assert all(a.end_frame == b.start_frame for a, b in itertools.pairwise(segments))
    reference = segmenter.reference_for(z)
    for seg in segments[:-1]:
        long_enough = seg.duration_s >= segmenter.min_length_s - 1e-9
        energetic = seg.energy_integral / reference >= segmenter.min_integral
        assert long_enough or energetic
    assert max(s.duration_s for s in segments) <= segmenter.max_length_s + 1e-9


def test_default_threshold_is_scale_free_and_fit_shares_it_across_files() -> None:
    rng = np.random.default_rng(1)
    z = rng.lognormal(0.0, 1.0, size=300)
    own = GesturePhaseSegmenter()  # not fitted: each series sets its own reference
    assert edges(own.segment(z, 1 / 30)) == edges(own.segment(1000.0 * z, 1 / 30))
    # a lively file (0.5 s strokes and holds) and the same rhythm 1000 times calmer
    lively = blocks(*[(20.0 if k % 2 else 0.005, 15) for k in range(20)]) * rng.lognormal(0.0, 0.1, size=300)
    calm = 0.001 * lively
    assert edges(own.segment(calm, 1 / 30)) == edges(own.segment(lively, 1 / 30))
    fitted = GesturePhaseSegmenter(threshold=3.0, smoothing_s=0.0).fit([calm, lively])
    assert fitted.z_reference_ == pytest.approx(np.median(np.concatenate([calm, lively])))
    # with the shared threshold the calm file never crosses it: one hold, cut only by max_length_s
    assert fitted.smooth(calm, 1 / 30).max() < fitted.threshold * fitted.reference_for(calm)
    assert len(fitted.segment(calm, 1 / 30)) == int(np.ceil(10.0 / fitted.max_length_s))  # fewest parts
    assert len(fitted.segment(lively, 1 / 30)) == 20


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"threshold": 0.0}, "threshold"),
        ({"max_length_s": 0.2}, "max_length_s"),
        ({"reference_quantile": 1.0}, "reference_quantile"),
        ({"smoothing_s": -1.0}, "smoothing_s"),
    ],
)
def test_invalid_hyper_parameters(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GesturePhaseSegmenter(**kwargs).segment(np.ones(10), DT)


def test_invalid_z() -> None:
    segmenter = GesturePhaseSegmenter()
    with pytest.raises(ValueError, match="1-D"):
        segmenter.segment(np.ones((3, 2)), DT)
    with pytest.raises(ValueError, match="non-negative"):
        segmenter.segment(np.array([1.0, -1.0]), DT)
    with pytest.raises(ValueError, match="frame_time"):
        segmenter.segment(np.ones(3), 0.0)


@pytest.mark.parametrize(
    ("name", "count_range"),
    [("genea2023_sample1.bvh", (20, 50)), ("genea2023_sample2.bvh", (20, 60)), ("mocapbank_sample.bvh", (8, 30))],
)
def test_defaults_on_the_real_samples_give_gesture_phase_lengths(
    mocap_dir: Path, name: str, count_range: tuple[int, int]
) -> None:
    motion = read_bvh(mocap_dir / name)
    z = motion_energy_of(motion, detect_skeleton_map(motion))
    assert z.shape == (motion.n_frames,) and np.all(z >= 0)
    segmenter = GesturePhaseSegmenter()
    segments = segmenter.segment(z, motion.frame_time)
    durations = np.array([s.duration_s for s in segments])
    assert count_range[0] <= len(segments) <= count_range[1]
    assert durations.sum() == pytest.approx(motion.n_frames * motion.frame_time)
    assert 0.3 <= np.median(durations) <= 1.5  # a gesture phase lasts about 0.3-1.5 s
    assert np.mean((durations >= 0.3 - 1e-3) & (durations <= 1.5 + 1e-3)) >= 0.9
    assert durations.max() <= segmenter.max_length_s + 1e-9


def test_over_long_phase_leaves_no_remainder_below_the_minimum_length() -> None:
    """A 46-frame phase at 30 fps with a 45-frame maximum and its deepest dip on frame 45: cutting there
    would leave a one-frame (0.033 s) phase, whose acceleration and curvature are undefined."""
    frame_time = 1 / 30
    active = np.linspace(20.0, 5.0, 46)
    active[45] = 2.0  # the deepest dip, one frame before the phase ends
    z = np.concatenate([active, np.full(30, 0.1)])
    segmenter = GesturePhaseSegmenter(threshold=1.0, z_reference=1.0, smoothing_s=0.0)
    segments = segmenter.segment(z, frame_time)
    min_frames = round(segmenter.min_length_s / frame_time)
    assert edges(segments)[-1] == len(z)
    assert all(s.n_frames >= min_frames for s in segments), edges(segments)
    assert all(s.n_frames <= 45 for s in segments)  # still split: 46 frames fit two parts >= 9 frames


def test_phase_too_short_to_split_in_two_minimum_phases_stays_whole() -> None:
    # max 0.4 s (4 frames at 10 fps), min 0.3 s (3 frames): a 5-frame phase cannot be cut into two parts >= 3
    z = blocks((10.0, 5), (0.1, 6))
    segmenter = GesturePhaseSegmenter(threshold=1.0, z_reference=1.0, smoothing_s=0.0, min_length_s=0.3,
                                      max_length_s=0.4)
    assert edges(segmenter.segment(z, DT))[:2] == [0, 5]


def test_no_segment_too_short_for_an_acceleration_even_when_vigorous() -> None:
    # a one-frame burst with a huge integral is not a phase of its own: it has a single velocity
    z = blocks((0.1, 10), (500.0, 1), (0.1, 10))
    segmenter = GesturePhaseSegmenter(threshold=1.0, z_reference=1.0, smoothing_s=0.0, min_length_s=0.3,
                                      min_integral=1.0, max_length_s=5.0)
    assert all(s.n_frames >= 2 for s in segmenter.segment(z, DT))
