"""Per-syllable features (sections 4.1 and 5.1) by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prosody_audio.features import df0_dt, syllable_features

NAN = math.nan


def test_df0_dt_is_a_backward_difference_only_across_voiced_frames() -> None:
    f0 = np.array([100.0, 102.0, NAN, 110.0, 111.0, 113.0])
    np.testing.assert_allclose(df0_dt(f0, 0.01), [NAN, 200.0, NAN, NAN, 100.0, 200.0], equal_nan=True)


def test_syllable_features_by_hand() -> None:
    f0 = np.array([NAN, 100.0, 104.0, NAN, 120.0, 121.0])
    level = np.array([60.0, 70.0, 72.0, 68.0, 74.0, 66.0])
    feats = syllable_features(f0, level, 0.01)
    assert feats.mean_f0_hz == pytest.approx((100 + 104 + 120 + 121) / 4)
    assert feats.mean_df0_dt_hz_per_s == pytest.approx((400.0 + 100.0) / 2)  # pairs (100,104) and (120,121)
    assert feats.mean_intensity_db == pytest.approx(level.mean())
    assert feats.voiced_fraction == pytest.approx(4 / 6)


def test_unvoiced_and_single_voiced_frame_give_nan_where_undefined() -> None:
    none = syllable_features(np.array([NAN, NAN]), np.array([50.0, 52.0]), 0.01)
    assert math.isnan(none.mean_f0_hz) and math.isnan(none.mean_df0_dt_hz_per_s)
    assert none.voiced_fraction == 0.0
    one = syllable_features(np.array([NAN, 150.0, NAN]), np.array([50.0, 60.0, 50.0]), 0.01)
    assert one.mean_f0_hz == 150.0 and math.isnan(one.mean_df0_dt_hz_per_s)


def test_span_features_equal_one_by_one() -> None:
    from prosody_audio.features import span_features

    rng = np.random.default_rng(5)
    f0 = 100 + 50 * rng.random(200)
    f0[rng.random(200) < 0.3] = NAN
    level = 60 + 10 * rng.random(200)
    starts, ends = np.array([0, 10, 37, 150, 199]), np.array([10, 37, 80, 151, 200])
    for feats, a, b in zip(span_features(f0, level, starts, ends, 0.01), starts, ends, strict=True):
        ref = syllable_features(f0[a:b], level[a:b], 0.01)
        np.testing.assert_allclose(
            [feats.mean_f0_hz, feats.mean_df0_dt_hz_per_s, feats.mean_intensity_db, feats.voiced_fraction],
            [ref.mean_f0_hz, ref.mean_df0_dt_hz_per_s, ref.mean_intensity_db, ref.voiced_fraction],
            equal_nan=True, rtol=1e-9)
