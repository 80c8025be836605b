"""Pitch by autocorrelation (Boersma 1993) on hand-computable signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prosody_audio.config import ProsodyConfig
from prosody_audio.pitch import AutocorrelationPitch, OnlineViterbi, local_scores, viterbi_path
from prosody_audio.stream import analyze


def tone(f0: float, fs: int, seconds: float = 0.5, amplitude: float = 0.5, harmonics: int = 1) -> np.ndarray:
    t = np.arange(round(seconds * fs)) / fs
    return amplitude * sum(np.sin(2 * np.pi * f0 * h * t) / h for h in range(1, harmonics + 1))


@pytest.mark.parametrize(("f0", "fs"), [(100.0, 16000), (220.0, 16000), (150.0, 8000), (440.0, 48000),
                                        (90.0, 44100), (310.0, 22050)])
def test_pure_sine_gives_its_frequency(f0: float, fs: int) -> None:
    frames = analyze(tone(f0, fs), fs).frames
    inner = frames.f0_hz[5:-5]  # edge frames see the zero padding
    assert np.all(np.isfinite(inner)), "every inner frame of a steady tone is voiced"
    assert np.max(np.abs(inner / f0 - 1)) < 1e-3


def test_harmonic_rich_tone_is_not_an_octave_off() -> None:
    fs = 16000
    frames = analyze(tone(120.0, fs, harmonics=8), fs).frames
    assert np.nanmedian(frames.f0_hz) == pytest.approx(120.0, rel=2e-3)


def test_silence_is_unvoiced() -> None:
    frames = analyze(np.zeros(8000), 16000).frames
    assert len(frames) == 50
    assert not frames.voiced.any()
    assert np.all(np.isnan(frames.f0_hz))


def test_white_noise_is_mostly_unvoiced() -> None:
    rng = np.random.default_rng(0)
    frames = analyze(0.3 * rng.standard_normal(16000), 16000).frames
    assert frames.voiced.mean() < 0.1


def test_tone_above_the_ceiling_is_reported_at_its_subharmonic_below_it_as_praat_does() -> None:
    fs = 16000
    frames = analyze(tone(700.0, fs), fs, ProsodyConfig(pitch_ceiling_hz=500.0)).frames
    # 700 Hz itself is no candidate; the autocorrelation peak at two periods (350 Hz) is (Praat: 350 Hz too)
    inner = frames.f0_hz[5:-5]
    assert np.all(np.abs(inner - 350.0) < 1.0)


def test_single_frame_path_equals_batch_path() -> None:
    fs = 16000
    rng = np.random.default_rng(1)
    x = tone(180.0, fs, 0.3, harmonics=5) + 0.05 * rng.standard_normal(round(0.3 * fs))
    pitch = AutocorrelationPitch(fs, ProsodyConfig())
    centres = np.arange(400, x.size - 400, 160)
    frames, local_mean = pitch.frame_samples(x, centres)
    batch = pitch.candidates(frames, local_mean, 0.8)
    for j, c in enumerate(centres):
        seg = x[c + 1 - pitch.half_window : c + 1 + pitch.half_window]
        mean = float(x[c + 1 - pitch.period : c + 1 + pitch.period].mean())
        freqs, strengths, rel = pitch.candidate_lists(seg, mean, 0.8)
        n = len(freqs)
        assert np.count_nonzero(batch.frequency_hz[j]) == n
        np.testing.assert_allclose(batch.frequency_hz[j, :n], freqs, rtol=1e-5)
        np.testing.assert_allclose(batch.strength[j, :n], strengths, rtol=1e-4, atol=1e-5)
        assert batch.relative_peak[j] == pytest.approx(rel, rel=1e-5)


def test_viterbi_prefers_continuity_over_a_slightly_stronger_octave_jump() -> None:
    config = ProsodyConfig()
    # three frames, two voiced candidates each: 200 Hz (strength 0.8) and 100 Hz (0.82 in the middle frame)
    delta = np.array([[0.45, 0.80, 0.70], [0.45, 0.80, 0.82], [0.45, 0.80, 0.70]])
    freq = np.array([[0.0, 200.0, 100.0], [0.0, 200.0, 100.0], [0.0, 200.0, 100.0]])
    np.testing.assert_allclose(viterbi_path(delta, freq, config), [200.0, 200.0, 200.0])


def test_online_viterbi_matches_offline_path_on_a_tone() -> None:
    fs = 16000
    config = ProsodyConfig()
    x = np.concatenate((np.zeros(2000), tone(150.0, fs, 0.4), np.zeros(2000)))
    pitch = AutocorrelationPitch(fs, config)
    padded = np.concatenate((np.zeros(1000), x, np.zeros(1000)))
    centres = np.arange(0, x.size, 160) + 1000
    frames, local_mean = pitch.frame_samples(padded, centres)
    delta, freq = local_scores(pitch.candidates(frames, local_mean, float(np.abs(x).max())), config)
    offline = viterbi_path(delta, freq, config)
    online = OnlineViterbi(config, max_lag_frames=10)
    decided = np.concatenate((online.push(delta, freq), online.flush()))
    np.testing.assert_array_equal(np.isnan(decided), np.isnan(offline))
    np.testing.assert_allclose(decided[~np.isnan(decided)], offline[~np.isnan(offline)])


def test_skipping_quiet_frames_leaves_the_path_unchanged() -> None:
    fs = 16000
    config = ProsodyConfig()
    rng = np.random.default_rng(2)
    # loud voiced part, then a faint periodic hum (about 1 % of the peak: it has candidates, but can never
    # beat the unvoiced state by the path costs), then a softer voiced part
    hum = tone(100.0, fs, 0.5, amplitude=0.008) + 0.001 * rng.standard_normal(8000)
    x = np.concatenate((tone(130.0, fs, 0.4, harmonics=6), hum, tone(200.0, fs, 0.3, amplitude=0.2, harmonics=3)))
    pitch = AutocorrelationPitch(fs, config)
    assert 0.02 < pitch.always_unvoiced_below < 0.03
    padded = np.concatenate((np.zeros(1000), x, np.zeros(1000)))
    frames, local_mean = pitch.frame_samples(padded, np.arange(0, x.size, 160) + 1000)
    peak = float(np.abs(x).max())
    skipped = pitch.candidates(frames, local_mean, peak)
    pitch.always_unvoiced_below = 0.0
    full = pitch.candidates(frames, local_mean, peak)
    assert np.count_nonzero(full.frequency_hz) > np.count_nonzero(skipped.frequency_hz)  # some work was saved
    path_skipped = viterbi_path(*local_scores(skipped, config), config)
    path_full = viterbi_path(*local_scores(full, config), config)
    np.testing.assert_array_equal(path_skipped, path_full)


def _mixed_signal_scores(config: ProsodyConfig) -> tuple[np.ndarray, np.ndarray]:
    """Local scores of a signal with voicing changes, an octave-ambiguous stretch and noise."""
    fs = 16000
    rng = np.random.default_rng(5)
    t = np.arange(round(0.3 * fs)) / fs
    glide = 0.4 * np.sin(2 * np.pi * np.cumsum(110 + 60 * t) / fs)
    # strong second harmonic: F0 and 2 F0 compete
    octave = 0.2 * np.sin(2 * np.pi * 140 * t) + 0.35 * np.sin(2 * np.pi * 280 * t)
    # noisy tone: the path hesitates between candidates for a few frames while all of them are voiced
    noisy = 0.4 * np.sin(2 * np.pi * 150 * t) + 0.1 * rng.standard_normal(t.size)
    x = np.concatenate((np.zeros(1500), glide, 0.05 * rng.standard_normal(1200), octave, noisy,
                        0.002 * rng.standard_normal(1600), tone(180.0, fs, 0.25, harmonics=4), np.zeros(1500)))
    pitch = AutocorrelationPitch(fs, config)
    padded = np.concatenate((np.zeros(1000), x, np.zeros(1000)))
    frames, local_mean = pitch.frame_samples(padded, np.arange(0, x.size, 160) + 1000)
    return local_scores(pitch.candidates(frames, local_mean, float(np.abs(x).max())), config)


def test_online_path_without_the_lag_fallback_equals_the_offline_path_exactly() -> None:
    # the live-state test only drops states that can never be on the best path, so with a lag longer than
    # the signal the online decisions must be the offline path, frame for frame
    config = ProsodyConfig()
    delta, freq = _mixed_signal_scores(config)
    offline = viterbi_path(delta, freq, config)
    online = OnlineViterbi(config, max_lag_frames=10_000)
    decided = np.concatenate((online.push(delta, freq), online.flush()))
    assert np.count_nonzero(np.isnan(offline)) > 20 and np.count_nonzero(~np.isnan(offline)) > 40
    np.testing.assert_array_equal(np.isnan(decided), np.isnan(offline))
    np.testing.assert_allclose(decided[~np.isnan(decided)], offline[~np.isnan(offline)])


def test_frames_known_voiced_before_their_decision_are_decided_voiced() -> None:
    config = ProsodyConfig()
    delta, freq = _mixed_signal_scores(config)
    online = OnlineViterbi(config, max_lag_frames=10)
    decided: list[float] = []
    known_voiced: set[int] = set()
    pending_before_decision = 0
    for row in range(delta.shape[0]):
        decided += online.push(delta[row : row + 1], freq[row : row + 1]).tolist()
        provisional = online.provisional_f0()
        assert len(decided) + len(provisional) == row + 1  # every frame pushed is decided or pending
        known_voiced.update(range(len(decided), len(decided) + online.voiced_pending))
        assert all(math.isfinite(f) for f in provisional[: online.voiced_pending])
        pending_before_decision = max(pending_before_decision, online.voiced_pending)
    decided += online.flush().tolist()
    assert pending_before_decision >= 1  # the test exercised frames known voiced before being decided
    assert all(math.isfinite(decided[k]) for k in known_voiced)
