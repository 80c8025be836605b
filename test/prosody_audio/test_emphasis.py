"""Emphasis onsets from intensity frames: the rise into a loud syllable, against the speaker's running level."""

from __future__ import annotations

import numpy as np
import pytest

from prosody_audio.emphasis import EmphasisDetector, linear_quantile

STEP = 0.01


def syllable_track(loud: set[int], n: int = 30, period_s: float = 0.25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` syllables every ``period_s`` (a 60 dB plateau falling 4 dB at its edges; 75 dB for those in
    ``loud``), unvoiced between them."""
    times = np.arange(round(n * period_s / STEP)) * STEP
    phase = (times % period_s) / period_s
    index = (times // period_s).astype(int)
    peak = np.where(np.isin(index, list(loud)), 75.0, 60.0)
    voiced = (phase > 0.1) & (phase < 0.8)
    intensity = np.where(voiced, peak - 40.0 * np.maximum(np.abs(phase - 0.45) - 0.25, 0.0), 30.0)
    return times, intensity, voiced


def test_onsets_come_on_the_rise_of_the_loud_syllables_only() -> None:
    loud = {12, 17, 19, 25}
    times, intensity, voiced = syllable_track(loud)
    onsets = EmphasisDetector(min_frames=50).update(times, intensity, voiced)
    syllables = [int(t // 0.25) for t in onsets]
    assert syllables == sorted(loud)
    peaks = [(s + 0.45) * 0.25 for s in syllables]
    assert all(p - 0.1 <= t <= p for t, p in zip(onsets, peaks, strict=True))  # before the intensity peak


def test_the_same_onsets_in_one_block_or_frame_by_frame() -> None:
    times, intensity, voiced = syllable_track({12, 20})
    whole = EmphasisDetector().update(times, intensity, voiced)
    detector = EmphasisDetector()
    framewise = [t for k in range(times.size) for t in detector.update(times[k:k + 1], intensity[k:k + 1],
                                                                        voiced[k:k + 1])]
    assert whole == framewise and len(whole) == 2


def test_no_onset_before_the_level_is_known_and_at_most_one_per_refractory_period() -> None:
    times, intensity, voiced = syllable_track({1, 2, 12, 13})
    detector = EmphasisDetector(min_frames=50, refractory_s=0.2)
    onsets = detector.update(times, intensity, voiced)
    assert [int(t // 0.25) for t in onsets] == [12, 13]  # syllables 1, 2 came before 50 voiced frames
    detector.reset()
    assert detector.level_db == np.inf
    strict = EmphasisDetector(min_frames=50, refractory_s=0.3).update(times, intensity, voiced)  # 0.25 s apart
    assert [int(t // 0.25) for t in strict] == [12]


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="quantile"):
        EmphasisDetector(quantile=1.0)
    with pytest.raises(ValueError, match="window_s"):
        EmphasisDetector(window_s=0.0)


def test_a_loud_syllable_right_after_the_first_gets_its_onset() -> None:
    # the level is known after one syllable of voice (15 frames), so the second syllable's rise is seen;
    # with 50 frames (half a second of voice) it came too early to be heard as loud
    times, intensity, voiced = syllable_track({1, 12})
    assert [int(t // 0.25) for t in EmphasisDetector().update(times, intensity, voiced)] == [1, 12]
    assert [int(t // 0.25) for t in EmphasisDetector(min_frames=50).update(times, intensity, voiced)] == [12]


def test_the_running_level_is_numpys_linear_quantile() -> None:
    rng = np.random.default_rng(3)
    for size in (1, 2, 5, 50, 399, 400):
        values = 60.0 + 10.0 * rng.standard_normal(size)
        values[: size // 3] = np.round(values[: size // 3])  # ties, as plateaus give
        for quantile in (0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 0.999, 1.0):
            assert linear_quantile(values, quantile) == float(np.quantile(values, quantile))
