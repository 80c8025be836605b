"""Speaker/channel normalisation with a calibration period (end of section 4.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prosody_audio.normalization import SpeakerNormalizer
from prosody_audio.stream import Syllable


def syllable(f0: float, slope: float, level: float) -> Syllable:
    return Syllable(0.0, 0.2, 0.1, f0, slope, level, 1.0, 0.3)


def test_z_scores_by_hand_in_semitones_hz_per_s_and_db() -> None:
    norm = SpeakerNormalizer(calibration_syllables=3)
    values = [(100.0, 10.0, 60.0), (200.0, 30.0, 70.0), (400.0, 50.0, 80.0)]
    out = [norm.update(syllable(*v)) for v in values]
    assert [o.calibrated for o in out] == [False, False, True]
    st = 12 * np.log2([100.0, 200.0, 400.0])  # 79.7, 91.7, 103.7: mean 91.7, population std 12 * sqrt(2/3)
    assert out[2].f0 == pytest.approx((st[2] - st.mean()) / st.std())
    assert out[2].df0_dt == pytest.approx((50 - 30) / np.std([10, 30, 50]))
    assert out[2].intensity == pytest.approx((80 - 70) / np.std([60, 70, 80]))
    assert norm.f0_st_.mean == pytest.approx(st.mean())


def test_first_syllable_is_zero_and_uncalibrated() -> None:
    out = SpeakerNormalizer().update(syllable(150.0, 0.0, 65.0))
    assert (out.f0, out.df0_dt, out.intensity, out.calibrated) == (0.0, 0.0, 0.0, False)


def test_unvoiced_syllable_gives_nan_f0_and_does_not_count_towards_calibration() -> None:
    norm = SpeakerNormalizer(calibration_syllables=2)
    norm.update(syllable(150.0, 1.0, 60.0))
    out = norm.update(syllable(math.nan, math.nan, 50.0))
    assert math.isnan(out.f0) and math.isnan(out.df0_dt) and math.isfinite(out.intensity)
    assert not out.calibrated
    assert norm.update(syllable(160.0, 2.0, 61.0)).calibrated


def test_reset_forgets_the_speaker() -> None:
    norm = SpeakerNormalizer(calibration_syllables=1)
    norm.update(syllable(100.0, 0.0, 60.0))
    assert norm.calibrated
    norm.reset()
    assert not norm.calibrated
    assert norm.update(syllable(300.0, 0.0, 80.0)).f0 == 0.0


def test_forgetting_follows_a_new_level_faster() -> None:
    plain = SpeakerNormalizer(calibration_syllables=5)
    forgetful = SpeakerNormalizer(calibration_syllables=5, forgetting_syllables=5)
    for _ in range(50):
        plain.update(syllable(100.0, 0.0, 60.0))
        forgetful.update(syllable(100.0, 0.0, 60.0))
    for _ in range(20):
        plain.update(syllable(100.0, 0.0, 80.0))
        forgetful.update(syllable(100.0, 0.0, 80.0))
    assert forgetful.intensity_db_.mean > 75.0 > plain.intensity_db_.mean


@pytest.mark.parametrize(("kwargs", "message"), [({"calibration_syllables": 0}, "calibration_syllables"),
                                                 ({"forgetting_syllables": -1.0}, "forgetting_syllables")])
def test_bad_settings_name_the_parameter(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SpeakerNormalizer(**kwargs)  # type: ignore[arg-type]
