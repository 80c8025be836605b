"""Bad input for the file and PCM readers: each case is an error or a documented handling."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from prosody_audio.audio_io import (
    CLIP_LEVEL,
    PCM_FORMATS,
    AudioFormatError,
    DcBlocker,
    decode_pcm,
    encode_pcm,
    load_audio,
    read_audio,
    sanitize_samples,
)


def tone(sample_rate: int, seconds: float = 0.5, f0_hz: float = 220.0, amplitude: float = 0.5) -> np.ndarray:
    t = np.arange(round(seconds * sample_rate)) / sample_rate
    return amplitude * np.sin(2 * np.pi * f0_hz * t)


@pytest.mark.parametrize(
    ("fmt", "subtype", "tolerance"),
    [
        ("WAV", "PCM_U8", 1 / 64),
        ("WAV", "PCM_16", 1e-4),
        ("WAV", "PCM_24", 1e-6),
        ("WAV", "PCM_32", 1e-8),
        ("WAV", "FLOAT", 1e-7),
        ("WAV", "DOUBLE", 1e-12),
        ("FLAC", "PCM_16", 1e-4),
        ("FLAC", "PCM_24", 1e-6),
    ],
)
def test_every_bit_depth_loads_as_float_in_range(tmp_path: Path, fmt: str, subtype: str, tolerance: float) -> None:
    signal = tone(16000)
    path = tmp_path / f"tone_{subtype}.{fmt.lower()}"
    sf.write(path, signal, 16000, format=fmt, subtype=subtype)
    samples, rate = load_audio(path)
    assert rate == 16000
    assert samples.dtype == np.float64 and samples.shape == signal.shape
    assert np.max(np.abs(samples)) <= 1.0
    assert np.max(np.abs(samples - signal)) < tolerance


@pytest.mark.parametrize("sample_rate", [8000, 11025, 16000, 22050, 32000, 44100, 48000])
def test_rates_from_8_to_48_khz_keep_their_rate(tmp_path: Path, sample_rate: int) -> None:
    path = tmp_path / "tone.wav"
    sf.write(path, tone(sample_rate), sample_rate, subtype="PCM_16")
    samples, rate = load_audio(path)
    assert rate == sample_rate and samples.size == round(0.5 * sample_rate)


@pytest.mark.parametrize("sample_rate", [4000, 96000])
def test_rate_outside_range_is_a_clear_error(tmp_path: Path, sample_rate: int) -> None:
    path = tmp_path / "odd_rate.wav"
    sf.write(path, tone(sample_rate), sample_rate, subtype="PCM_16")
    with pytest.raises(AudioFormatError, match=rf"odd_rate\.wav: sample rate {sample_rate} Hz is outside"):
        load_audio(path)


def test_stereo_is_mixed_to_mono_by_the_mean(tmp_path: Path) -> None:
    left, right = tone(16000, f0_hz=200), tone(16000, f0_hz=300, amplitude=0.25)
    path = tmp_path / "stereo.wav"
    sf.write(path, np.stack([left, right], axis=1), 16000, subtype="FLOAT")
    loaded = read_audio(path, remove_dc=False)
    assert loaded.source_channels == 2
    np.testing.assert_allclose(loaded.samples, (left + right) / 2, atol=1e-6)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(AudioFormatError, match=r"nope\.wav: no such file"):
        load_audio(tmp_path / "nope.wav")


def test_text_file_renamed_wav(tmp_path: Path) -> None:
    path = tmp_path / "notes.wav"
    path.write_text("this is not audio\n" * 20)
    with pytest.raises(AudioFormatError, match=r"notes\.wav: not a readable audio file"):
        load_audio(path)


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.wav"
    path.write_bytes(b"")
    with pytest.raises(AudioFormatError, match=r"empty\.wav: empty file"):
        load_audio(path)


def test_header_without_samples(tmp_path: Path) -> None:
    path = tmp_path / "zero.wav"
    sf.write(path, np.zeros(0), 16000, subtype="PCM_16")
    with pytest.raises(AudioFormatError, match=r"zero\.wav: contains no audio samples"):
        load_audio(path)


def test_truncated_header_is_an_error(tmp_path: Path) -> None:
    whole = tmp_path / "whole.wav"
    sf.write(whole, tone(16000), 16000, subtype="PCM_16")
    path = tmp_path / "cut_header.wav"
    path.write_bytes(whole.read_bytes()[:30])
    with pytest.raises(AudioFormatError, match=r"cut_header\.wav: not a readable audio file"):
        load_audio(path)


def test_corrupt_header_is_an_error(tmp_path: Path) -> None:
    whole = tmp_path / "whole.wav"
    sf.write(whole, tone(16000), 16000, subtype="PCM_16")
    data = bytearray(whole.read_bytes())
    data[8:12] = b"XXXX"  # "WAVE" form type destroyed
    path = tmp_path / "corrupt.wav"
    path.write_bytes(bytes(data))
    with pytest.raises(AudioFormatError, match=r"corrupt\.wav: not a readable audio file"):
        load_audio(path)


def test_file_truncated_inside_data_loads_the_samples_present(tmp_path: Path) -> None:
    signal = tone(16000)
    whole = tmp_path / "whole.wav"
    sf.write(whole, signal, 16000, subtype="PCM_16")
    path = tmp_path / "cut_data.wav"
    path.write_bytes(whole.read_bytes()[: 44 + 2 * 1000])
    samples, _ = load_audio(path, remove_dc=False)
    assert samples.size == 1000
    np.testing.assert_allclose(samples, signal[:1000], atol=1e-4)


def test_silence_and_noise_load_unchanged(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    noise = rng.uniform(-0.5, 0.5, 8000)
    for name, signal in (("silence", np.zeros(8000)), ("noise", noise)):
        path = tmp_path / f"{name}.wav"
        sf.write(path, signal, 16000, subtype="FLOAT")
        loaded = read_audio(path)
        assert loaded.quality.problems() == []
        np.testing.assert_allclose(loaded.samples, signal - signal.mean(), atol=1e-6)


def test_nan_and_inf_become_zero_and_are_counted(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    signal = tone(16000)
    signal[[10, 20, 30]] = [np.nan, np.inf, -np.inf]
    path = tmp_path / "nan.wav"
    sf.write(path, signal, 16000, subtype="FLOAT")
    with caplog.at_level(logging.WARNING):
        samples, _ = load_audio(path, remove_dc=False)
    assert np.all(np.isfinite(samples))
    assert samples[[10, 20, 30]].tolist() == [0.0, 0.0, 0.0]
    assert read_audio(path).quality.n_nonfinite == 3
    assert "3 NaN/inf samples replaced by 0" in caplog.text


def test_dc_offset_is_removed_and_reported(tmp_path: Path) -> None:
    path = tmp_path / "dc.wav"
    sf.write(path, tone(16000, amplitude=0.3) + 0.2, 16000, subtype="PCM_16")
    loaded = read_audio(path)
    assert loaded.quality.dc_offset == pytest.approx(0.2, abs=1e-3)
    assert abs(loaded.samples.mean()) < 1e-9
    assert any("DC offset +0.2000" in problem for problem in loaded.quality.problems())


def test_clipping_is_reported_and_the_audio_kept(tmp_path: Path) -> None:
    clipped = np.clip(tone(16000, amplitude=2.0), -1.0, 1.0)
    path = tmp_path / "clipped.wav"
    sf.write(path, clipped, 16000, subtype="PCM_16")
    loaded = read_audio(path)
    expected = np.mean(np.abs(clipped) >= CLIP_LEVEL)
    assert loaded.quality.clipped_fraction == pytest.approx(expected, abs=0.01)
    assert loaded.quality.clipped_fraction > 0.5
    assert loaded.samples.size == clipped.size


def test_float_file_beyond_full_scale_is_clipped_to_range(tmp_path: Path) -> None:
    path = tmp_path / "loud.wav"
    sf.write(path, tone(16000, amplitude=3.0), 16000, subtype="FLOAT")
    samples, _ = load_audio(path, remove_dc=False)
    assert np.max(np.abs(samples)) == 1.0


def test_sanitize_reports_nothing_for_clean_input() -> None:
    clean, quality = sanitize_samples(tone(8000))
    assert quality.problems() == [] and clean.dtype == np.float64


@pytest.mark.parametrize("sample_format", PCM_FORMATS)
@pytest.mark.parametrize("channels", [1, 2])
def test_pcm_round_trip(sample_format: str, channels: int) -> None:
    signal = tone(16000, seconds=0.05, amplitude=0.8)
    data = encode_pcm(signal, sample_format, channels)
    width = {"S8": 1, "U8": 1, "S16LE": 2, "S24LE": 3, "S32LE": 4, "F32LE": 4, "F64LE": 8}[sample_format]
    assert len(data) == signal.size * width * channels
    decoded = decode_pcm(data, sample_format, channels)
    tolerance = 2.0 ** -(8 * width - 2) if not sample_format.startswith("F") else 1e-6
    np.testing.assert_allclose(decoded, signal, atol=tolerance)


def test_pcm_integer_scaling_matches_full_scale() -> None:
    data = np.array([-32768, 0, 16384], dtype="<i2").tobytes()
    np.testing.assert_allclose(decode_pcm(data, "S16LE", 1), [-1.0, 0.0, 0.5])
    np.testing.assert_allclose(decode_pcm(bytes([0, 128, 192]), "U8", 1), [-1.0, 0.0, 0.5])
    # S24LE little-endian packed: 0x800000 = -1.0, 0x400000 = +0.5
    np.testing.assert_allclose(decode_pcm(bytes([0, 0, 0x80, 0, 0, 0x40]), "S24LE", 1), [-1.0, 0.5])


def test_pcm_stereo_is_averaged() -> None:
    data = np.array([0.5, -0.5, 1.0, 0.0], dtype="<f4").tobytes()
    np.testing.assert_allclose(decode_pcm(data, "F32LE", 2), [0.0, 0.5])


def test_pcm_unknown_format() -> None:
    with pytest.raises(AudioFormatError, match=r"unknown sample_format 'S16BE'; expected one of S8, U8"):
        decode_pcm(b"\x00\x00", "S16BE", 1)


def test_pcm_partial_frame() -> None:
    with pytest.raises(AudioFormatError, match=r"5 bytes of S16LE x 2 channel\(s\) is not a whole number of 4-byte"):
        decode_pcm(b"\x00" * 5, "S16LE", 2)


def test_pcm_zero_channels() -> None:
    with pytest.raises(AudioFormatError, match=r"channels must be >= 1, got 0"):
        decode_pcm(b"", "S16LE", 0)


def test_dc_blocker_removes_offset_and_keeps_speech_band() -> None:
    rate = 16000
    signal = tone(rate, seconds=1.0, f0_hz=100.0, amplitude=0.3)
    blocker = DcBlocker(rate)
    filtered = np.concatenate([blocker.process(part) for part in np.array_split(signal + 0.25, 37)])
    settled = filtered[rate // 4 :]
    assert abs(settled.mean()) < 1e-3
    gain = np.sqrt(np.mean(settled**2)) / np.sqrt(np.mean(signal[rate // 4 :] ** 2))
    assert gain == pytest.approx(1.0, abs=0.01)


def test_dc_blocker_chunked_equals_whole() -> None:
    rng = np.random.default_rng(1)
    signal = rng.normal(0.1, 0.2, 4000)
    whole = DcBlocker(16000).process(signal)
    blocker = DcBlocker(16000)
    chunked = np.concatenate([blocker.process(signal[i : i + 160]) for i in range(0, signal.size, 160)])
    np.testing.assert_allclose(chunked, whole, atol=1e-12)


def test_a_file_read_in_blocks_equals_the_whole_file(tmp_path: Path) -> None:
    from prosody_audio.audio_io import AudioFile

    rng = np.random.default_rng(3)
    stereo = 0.3 * rng.standard_normal((10_000, 2)) + 0.1  # a DC offset to remove
    stereo[500, 0] = np.nan
    path = tmp_path / "stereo.wav"
    sf.write(path, stereo, 16000, subtype="FLOAT")
    whole = read_audio(path)
    with AudioFile(path) as audio:
        assert (audio.n_samples, audio.sample_rate, audio.source_channels) == (10_000, 16000, 2)
        assert audio.quality == whole.quality
        blocks = list(audio.blocks(3001))
        assert [b.size for b in blocks] == [3001, 3001, 3001, 997]
        np.testing.assert_allclose(np.concatenate(blocks), whole.samples, atol=1e-12)
        np.testing.assert_allclose(audio.read(4000, 10), whole.samples[4000:4010], atol=1e-12)
        assert audio.peak == pytest.approx(float(np.max(np.abs(whole.samples))))
