"""Grid alignment of prosody and motion (gesture_model.time_grid), against cases computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from gesture_model.time_grid import SyllableTable, common_grid, motion_on_grid, prosody_on_grid
from gesture_motion.motion_parameters import MotionParameters
from gesture_motion.segmentation import Segment

NAN = float("nan")


def table(rows: list[tuple[float, float, float, float, float, float]]) -> SyllableTable:
    start, end, f0, slope, intensity, voiced = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
    return SyllableTable(start, end, f0, slope, intensity, voiced)


def test_common_grid_keeps_whole_steps_both_signals_cover() -> None:
    grid = common_grid(motion_duration_s=2.0, audio_duration_s=2.5)
    assert (grid.first_step, grid.n_steps) == (0, 6)  # 6 whole steps of 1/3 s in 2.0 s
    np.testing.assert_allclose(grid.starts_s, np.arange(6) / 3)
    # audio starts 0.5 s after the motion (offset -0.5): steps from ceil(0.5 * 3) = 2 to floor(2.0 * 3) = 6
    late = common_grid(2.0, 2.5, audio_offset_s=-0.5)
    assert (late.first_step, late.n_steps) == (2, 4)
    np.testing.assert_allclose(late.audio_starts_s, np.array([2, 3, 4, 5]) / 3 - 0.5)
    # 4 steps per second, audio shorter: floor(1.1 * 4) = 4 steps
    assert common_grid(3.0, 1.1, steps_per_second=4).n_steps == 4
    # 120 frames of GENEA's rounded Frame Time 0.03333 s: 3.9996 s, whole steps with half a frame of slack
    assert common_grid(120 * 0.03333, 4.0).n_steps == 11
    assert common_grid(120 * 0.03333, 4.0, slack_s=0.5 * 0.03333).n_steps == 12


def test_prosody_overlap_weighted_mean_and_silence_fill() -> None:
    # step = 1/3 s; syllable A covers [0, 1/6) (half of step 0), B covers [1/6, 1/2): the second half of
    # step 0 and the first half of step 1; step 2 is silent; C (unvoiced) covers all of step 3
    syllables = table([
        (0.0, 1 / 6, 100.0, 10.0, 70.0, 1.0),
        (1 / 6, 0.5, 200.0, -20.0, 60.0, 0.5),
        (1.0, 4 / 3, NAN, NAN, 50.0, 0.0),
    ])
    grid = common_grid(4 / 3, 4 / 3)
    out = prosody_on_grid(syllables, grid, silence_floor_db=40.0)
    f0, slope, intensity = out.x.T
    # step 0: half A, half B
    assert f0[0] == pytest.approx(150.0)
    assert slope[0] == pytest.approx(-5.0)
    assert intensity[0] == pytest.approx(65.0)
    # step 1: B covers its first half, the rest is silence at the 40 dB floor; F0 only from B
    assert f0[1] == pytest.approx(200.0)
    assert intensity[1] == pytest.approx(50.0)
    assert out.speech_fraction[1] == pytest.approx(0.5)
    assert out.voiced_fraction[1] == pytest.approx(0.25)
    # step 2: silence -> floor, F0 carried from step 1, no pitch movement
    assert (f0[2], slope[2], intensity[2]) == pytest.approx((200.0, 0.0, 40.0))
    # step 3: an unvoiced syllable: its intensity, F0 still carried
    assert (f0[3], slope[3], intensity[3]) == pytest.approx((200.0, 0.0, 50.0))
    assert out.speech_fraction.tolist() == pytest.approx([1.0, 0.5, 0.0, 1.0])
    assert np.isfinite(out.x).all()


def test_leading_unvoiced_steps_take_first_f0_and_offset_shifts_syllables() -> None:
    # audio starts 1 s before the motion: the syllable at audio 1.4-1.6 s is in motion step 1 (1/3..2/3 s)
    grid = common_grid(1.0, 3.0, audio_offset_s=1.0)
    out = prosody_on_grid(table([(1.4, 1.6, 120.0, 0.0, 65.0, 1.0)]), grid, silence_floor_db=35.0)
    assert out.x[:, 0].tolist() == pytest.approx([120.0, 120.0, 120.0])
    assert out.x[:, 2].tolist() == pytest.approx([35.0, 35.0 + 0.6 * 30.0, 35.0])


def test_all_silent_sequence_is_floor_and_zero_f0() -> None:
    grid = common_grid(1.0, 1.0)
    out = prosody_on_grid(SyllableTable(*(np.zeros(0),) * 6), grid, silence_floor_db=30.0)
    np.testing.assert_array_equal(out.x, np.tile([0.0, 0.0, 30.0], (3, 1)))


def params(value: float) -> MotionParameters:
    return MotionParameters(temporal_extent_s=value, log_velocity=value + 0.1, log_displacement=value + 0.2,
                            log_acceleration=value + 0.3, log_curvature=value + 0.4)


def test_motion_on_grid_centre_and_offset_slice() -> None:
    # 30 fps; segments [0, 0.5) s and [0.5, 1.0) s
    segments = [Segment(0, 15, 1 / 30, 0.0), Segment(15, 30, 1 / 30, 0.0)]
    values = [params(1.0), params(2.0)]
    grid = common_grid(1.0, 1.0)
    y = motion_on_grid(segments, values, grid)
    # centres 1/6, 1/2, 5/6 s: the centre 0.5 falls in the second segment (start inclusive)
    np.testing.assert_allclose(y[:, 0], [1.0, 2.0, 2.0])
    np.testing.assert_allclose(y[0], [1.0, 1.1, 1.2, 1.3, 1.4])  # order T, V, D, A, C
    overlap = motion_on_grid(segments, values, grid, method="overlap")
    np.testing.assert_allclose(overlap[:, 0], [1.0, 1.5, 2.0])
    late = common_grid(1.0, 1.0, audio_offset_s=-1 / 3)  # keeps motion steps 1 and 2
    np.testing.assert_allclose(motion_on_grid(segments, values, late)[:, 0], [2.0, 2.0])


def test_motion_on_grid_rejects_uncovered_steps() -> None:
    with pytest.raises(ValueError, match="not covered by any motion segment"):
        motion_on_grid([Segment(0, 10, 1 / 30, 0.0)], [params(1.0)], common_grid(1.0, 1.0))
