"""Intensity (Praat's To Intensity) on signals with a known level."""

from __future__ import annotations

import numpy as np
import pytest

from prosody_audio.config import ProsodyConfig
from prosody_audio.intensity import SILENT_DB, GaussianIntensity
from prosody_audio.stream import analyze


def sine_db(amplitude: float) -> float:
    """Level of a sine in dB re 20 uPa: mean square A^2 / 2 over (2e-5)^2."""
    return 10 * np.log10(amplitude**2 / 2 / 4e-10)


@pytest.mark.parametrize("amplitude", [0.01, 0.1, 0.5])
def test_sine_level_is_its_mean_square_in_db(amplitude: float) -> None:
    fs = 16000
    t = np.arange(fs) / fs
    frames = analyze(amplitude * np.sin(2 * np.pi * 200 * t), fs).frames
    inner = frames.intensity_db[10:-10]
    np.testing.assert_allclose(inner, sine_db(amplitude), atol=0.01)


def test_dc_offset_is_removed_by_the_window_mean() -> None:
    fs = 16000
    t = np.arange(fs) / fs
    x = 0.1 * np.sin(2 * np.pi * 200 * t)
    with_dc = analyze(x + 0.3, fs).frames.intensity_db[10:-10]
    np.testing.assert_allclose(with_dc, sine_db(0.1), atol=0.05)
    raw = analyze(x + 0.3, fs, ProsodyConfig(subtract_mean=False)).frames.intensity_db[10:-10]
    assert np.all(raw > sine_db(0.1) + 10)  # without the subtraction, DC dominates


def test_silence_is_praats_minus_300_db() -> None:
    frames = analyze(np.zeros(4000), 16000).frames
    assert np.all(frames.intensity_db == SILENT_DB)


def test_truncated_window_stays_close_to_the_full_window() -> None:
    fs = 16000
    rng = np.random.default_rng(3)
    envelope = np.repeat(rng.uniform(0.01, 0.5, 40), 400)
    x = envelope * rng.standard_normal(envelope.size)
    full = analyze(x, fs, ProsodyConfig(intensity_window_fraction=1.0)).frames.intensity_db
    cut = analyze(x, fs).frames.intensity_db
    assert np.median(np.abs(full - cut)) < 0.2


def test_block_sums_equal_plain_dot_products() -> None:
    fs = 16000
    config = ProsodyConfig()
    intensity = GaussianIntensity(fs, config)
    rng = np.random.default_rng(4)
    x = rng.standard_normal(20000)
    centres = np.arange(2000, 18000, 160)
    fast = intensity.frames_db(x, centres, 0, x.size)
    one_by_one = [intensity.frame_db(x, int(c), 0, x.size) for c in centres]
    np.testing.assert_allclose(fast, one_by_one, atol=1e-9)


@pytest.mark.parametrize(("subtract_mean", "emphasis"), [(True, None), (False, None), (False, 1.0)])
def test_partial_window_gives_a_lower_bound_that_reaches_the_value(subtract_mean: bool, emphasis: float | None
                                                                    ) -> None:
    fs = 16000
    rng = np.random.default_rng(3)
    t = np.arange(fs // 4) / fs
    # a rising vowel-like signal with a DC offset: the later, missing samples are the loudest ones
    x = (0.02 + 0.3 * t) * np.sin(2 * np.pi * 150 * t) + 0.01 * rng.standard_normal(t.size) + 0.05
    curve = GaussianIntensity(fs, ProsodyConfig(subtract_mean=subtract_mean))
    centre = 2000
    if emphasis is None:
        final = curve.frame_db(x, centre, 0, x.size)
    else:
        final = float(curve.emphasized_db(x, np.array([centre]), 0, x.size, emphasis)[0])
    h = curve.half_window
    bounds = [curve.partial_floor_db(x, centre, available, emphasis)
              for available in range(centre - h + 1, centre + h + 2, 40)]
    assert all(b <= final for b in bounds)
    assert np.all(np.diff(bounds) >= -1e-12)  # more samples, a tighter bound
    # the whole window: the value itself (with the mean subtracted: the weighted mean instead of the plain one)
    whole = curve.partial_floor_db(x, centre, x.size, emphasis)
    assert whole <= final and whole == pytest.approx(final, abs=0.01 if subtract_mean else 1e-6)
