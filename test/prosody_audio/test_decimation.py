"""The low-pass decimation the pitch candidates are searched on (decimation.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prosody_audio.decimation import decimate_at, decimation_factor


def _sine(frequency_hz: float, rate: int, seconds: float = 0.2) -> np.ndarray:
    return np.sin(2 * np.pi * frequency_hz * np.arange(round(rate * seconds)) / rate)


def test_decimation_keeps_the_search_rate_at_8_khz_or_above() -> None:
    assert decimation_factor(8000, 600.0) == 1
    assert decimation_factor(16000, 600.0) == 2
    assert decimation_factor(44100, 600.0) == 5
    assert decimation_factor(48000, 600.0) == 6
    assert decimation_factor(48000, 1000.0) == 4  # a high ceiling keeps >= 12 samples per period


def test_voice_band_passes_and_what_would_alias_is_removed() -> None:
    rate, factor = 48000, 6
    for frequency, lo, hi in ((200.0, 0.99, 1.01), (1500.0, 0.97, 1.03), (6000.0, 0.0, 0.05)):
        x = _sine(frequency, rate)
        low = decimate_at(x, 600, (x.size - 1200) // factor, factor)
        gain = np.sqrt(2 * np.mean(low**2))
        assert lo <= gain <= hi, (frequency, gain)


def test_positions_without_enough_samples_around_them_are_refused() -> None:
    x = _sine(200.0, 16000)
    with pytest.raises(ValueError, match="need 8 samples on each side"):
        decimate_at(x, 2, 10, 2)


@pytest.mark.parametrize("rate", [16000, 44100])
def test_the_decimated_search_keeps_online_equal_to_offline_on_real_speech(speech_dir: Path, rate: int) -> None:
    """decimate_pitch_search (off by default) keeps the streaming path's syllables those of offline (the
    same count, every boundary within 30 ms)."""
    import math

    import soundfile as sf
    from scipy.signal import resample_poly

    from prosody_audio.config import ProsodyConfig
    from prosody_audio.stream import analyze, analyze_online

    x, fs = sf.read(speech_dir / "jfk.wav", dtype="float64")
    g = math.gcd(rate, fs)
    x = x if rate == fs else resample_poly(x, rate // g, fs // g)
    config = ProsodyConfig(decimate_pitch_search=True)
    offline = analyze(x, rate, config)
    online, _ = analyze_online(x, rate, config)
    assert len(online) == len(offline.syllables)  # the same syllables, each boundary within 30 ms
    bounds_online = np.array([(s.start_s, s.end_s) for s in online])
    bounds_offline = np.array([(s.start_s, s.end_s) for s in offline.syllables])
    assert np.abs(bounds_online - bounds_offline).max() <= 0.03 + 1e-9
    assert abs(len(offline.syllables) - 28) <= 3  # jfk.wav: 28 syllables, within the 10 % floor
