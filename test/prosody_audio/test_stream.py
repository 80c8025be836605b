"""ProsodyStream / analyze: the API the node builds on (chunking, bad samples, reset, validation)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from prosody_audio.config import ProsodyConfig
from prosody_audio.stream import FrameBlock, ProsodyStream, Syllable, analyze, analyze_online


def speechlike(fs: int = 16000, seconds: float = 1.6) -> np.ndarray:
    """Four voiced bursts with a gliding F0 and a little noise."""
    t = np.arange(round(seconds * fs)) / fs
    f0 = 120 + 30 * np.sin(2 * np.pi * 0.7 * t)
    phase = 2 * np.pi * np.cumsum(f0) / fs
    env = np.clip(np.sin(2 * np.pi * 2.5 * t), 0, None) ** 2
    rng = np.random.default_rng(7)
    return 0.4 * env * sum(np.sin(h * phase) / h for h in range(1, 7)) + 0.002 * rng.standard_normal(t.size)


def run(stream: ProsodyStream, x: np.ndarray, chunk: int) -> tuple[list[Syllable], FrameBlock]:
    syllables: list[Syllable] = []
    blocks = []
    for i in range(0, x.size, chunk):
        s, b = stream.push(x[i : i + chunk])
        syllables += s
        blocks.append(b)
    s, b = stream.finish()
    return syllables + s, FrameBlock.concatenate([*blocks, b])


@pytest.mark.parametrize("chunk", [1, 37, 160, 1000, 100000])
def test_results_do_not_depend_on_the_chunk_size(chunk: int) -> None:
    x = speechlike()
    ref_syl, ref_frames = run(ProsodyStream(16000), x, 160)
    syl, frames = run(ProsodyStream(16000), x, chunk)
    np.testing.assert_array_equal(frames.times_s, ref_frames.times_s)
    np.testing.assert_array_equal(frames.voiced, ref_frames.voiced)
    np.testing.assert_allclose(frames.f0_hz, ref_frames.f0_hz, rtol=1e-6, equal_nan=True)
    np.testing.assert_allclose(frames.intensity_db, ref_frames.intensity_db, atol=1e-6)
    assert [(s.start_s, s.end_s, s.peak_s) for s in syl] == [(s.start_s, s.end_s, s.peak_s) for s in ref_syl]


def test_frames_cover_the_signal_on_the_10_ms_grid_and_match_offline() -> None:
    x = speechlike()
    syl, frames = analyze_online(x, 16000)
    offline = analyze(x, 16000)
    assert len(frames) == len(offline.frames) == 160
    np.testing.assert_allclose(frames.times_s, np.arange(160) * 0.01)
    assert np.mean(frames.voiced == offline.frames.voiced) > 0.97
    assert len(syl) == len(offline.syllables) == 4


def test_syllables_are_emitted_after_their_end_and_in_order() -> None:
    syl, _ = analyze_online(speechlike(), 16000)
    for s in syl:
        assert s.start_s < s.peak_s < s.end_s <= s.decided_at_s
    assert all(a.end_s <= b.start_s for a, b in itertools.pairwise(syl))
    # all but the last (closed by finish) come out within 0.2 s of audio after their end
    assert all(s.decided_at_s - s.end_s < 0.2 for s in syl[:-1])


def test_syllables_come_out_without_waiting_for_the_pitch_path_and_keep_the_decided_mean_f0() -> None:
    syllables, frames = analyze_online(speechlike(), 16000)
    assert len(syllables) == 4
    assert all(s.decided_at_s < 1.6 for s in syllables)  # all closed online: the signal ends in silence
    for syllable in syllables:
        # bursts start and end at voiced/unvoiced transitions, half a frame before the first changed frame
        first = math.floor(syllable.start_s / 0.01 + 0.5 + 1e-6)
        end = math.floor(syllable.end_s / 0.01 + 0.5 + 1e-6)
        f0 = frames.f0_hz[first:end]
        assert np.all(np.isfinite(f0))
        # features computed at emission (provisional F0 for frames still undecided) = the decided track's
        assert syllable.mean_f0_hz == pytest.approx(float(np.mean(f0)), rel=1e-9)
        # closed 35 ms after the boundary at the latest: the next frame's pitch window (20 ms) shows it
        # unvoiced, and its intensity window (30 ms) whether it rises above the trough before it (then the
        # syllable ends at that trough), long before its pitch path is decided (up to 100 ms)
        assert syllable.decided_at_s - syllable.end_s <= 0.035 + 1e-9


def test_empty_pushes_and_empty_stream() -> None:
    stream = ProsodyStream(16000)
    syl, block = stream.push(np.zeros(0))
    assert syl == [] and len(block) == 0
    syl, block = stream.finish()
    assert syl == [] and len(block) == 0


def test_nan_and_inf_samples_are_zeroed_and_counted() -> None:
    x = speechlike()
    bad = x.copy()
    bad[1000:1100] = np.nan
    bad[5000] = np.inf
    stream = ProsodyStream(16000)
    syl, frames = run(stream, bad, 160)
    assert stream.nonfinite_samples == 101
    assert np.all(np.isfinite(frames.intensity_db))
    assert all(math.isfinite(s.mean_intensity_db) for s in syl)
    cleaned = np.where(np.isfinite(bad), bad, 0.0)
    assert len(syl) == len(run(ProsodyStream(16000), cleaned, 160)[0])
    assert analyze(bad, 16000).nonfinite_samples == 101


def test_stereo_input_is_rejected_with_its_shape() -> None:
    with pytest.raises(ValueError, match=r"1-D mono array, got shape \(100, 2\)"):
        ProsodyStream(16000).push(np.zeros((100, 2)))


def test_push_after_finish_needs_reset() -> None:
    stream = ProsodyStream(16000)
    x = speechlike()
    first, _ = run(stream, x, 800)
    with pytest.raises(RuntimeError, match="reset"):
        stream.push(x[:10])
    stream.reset()
    again, _ = run(stream, x, 800)
    assert [s.start_s for s in again] == [s.start_s for s in first]  # times restart from 0


@pytest.mark.parametrize("fs", [8000, 11025, 22050, 44100, 48000])
def test_sample_rates_from_8_to_48_khz(fs: int) -> None:
    syl, frames = analyze_online(speechlike(fs), fs, chunk=fs // 100)
    assert len(syl) == 4
    assert np.nanmedian(frames.f0_hz) == pytest.approx(np.nanmedian(analyze(speechlike(fs), fs).frames.f0_hz),
                                                       rel=0.02)


def test_clipped_and_dc_shifted_speech_still_segments() -> None:
    x = np.clip(3 * speechlike(), -1, 1) + 0.2
    assert len(analyze(x, 16000).syllables) == 4


@pytest.mark.parametrize(("field", "value", "message"), [
    ("pitch_floor_hz", 0.0, "pitch_floor_hz: expected > 0 Hz, got 0.0"),
    ("pitch_ceiling_hz", 50.0, "pitch_ceiling_hz: expected > pitch_floor_hz"),
    ("voicing_threshold", 1.5, "voicing_threshold: expected in \\(0, 1\\), got 1.5"),
    ("max_candidates", 1, "max_candidates: expected an integer between 2 and 50, got 1"),
    ("time_step_s", math.nan, "time_step_s: expected a finite number, got nan"),
    ("intensity_window_fraction", 0.1, "intensity_window_fraction: expected in \\[0.3, 1\\], got 0.1"),
    ("segment_unvoicing_lag_s", -0.01, "segment_unvoicing_lag_s: expected between 0 and 2 s, got -0.01"),
    ("deep_trough_rise_db", 3.0, "deep_trough_rise_db: expected in \\[0, min_peak_prominence_db"),
])
def test_config_validation_names_field_expected_and_got(field: str, value: float, message: str) -> None:
    config = ProsodyConfig(**{field: value})
    with pytest.raises(ValueError, match=message):
        config.validate()
    with pytest.raises(ValueError, match=field):
        ProsodyStream(16000, config)


def test_sample_rate_too_low_for_the_ceiling() -> None:
    with pytest.raises(ValueError, match="pitch_ceiling_hz: expected < sample_rate / 4"):
        analyze(np.zeros(100), 2000)


def test_integer_pcm_is_rejected_with_a_hint() -> None:
    with pytest.raises(ValueError, match="floating-point samples in \\[-1, 1\\], got dtype int16"):
        ProsodyStream(16000).push(np.zeros(160, dtype=np.int16))


def test_memory_stays_bounded_on_a_long_stream() -> None:
    x = speechlike()
    stream = ProsodyStream(16000)
    n_syllables = 0
    for _ in range(25):  # 40 s of audio in 20 ms chunks
        for i in range(0, x.size, 320):
            n_syllables += len(stream.push(x[i : i + 320])[0])
        assert stream.buffered_samples < 16000 // 2  # under half a second of audio
    assert n_syllables >= 25 * 4 - 1
    assert stream.window_latency_s <= stream.latency_s <= 0.2


def test_a_loud_bang_does_not_silence_a_live_stream_for_good() -> None:
    fs = 16000
    rng = np.random.default_rng(9)
    bang = np.zeros(fs // 2)
    bang[:400] = rng.uniform(-1, 1, 400)  # a door slam, ~40 dB above the speech that follows
    quiet_speech = 0.02 * speechlike(fs)
    gap = np.zeros(25 * fs)
    x = np.concatenate((bang, gap, quiet_speech))
    remembered, _ = analyze_online(x, fs, ProsodyConfig(running_peak_decay_db_per_s=0.0), chunk=1600)
    forgetting, _ = analyze_online(x, fs, ProsodyConfig(), chunk=1600)
    assert len(remembered) == 0  # never forgetting the bang, the speech stays below the silence thresholds
    assert len(forgetting) == 4
    # offline, the running peak of each batch of frames is computed at once: the same decay, the same frames
    for config, online in ((ProsodyConfig(running_peak_decay_db_per_s=0.0), remembered), (ProsodyConfig(), forgetting)):
        offline = analyze(x, fs, config)
        assert [(s.start_s, s.end_s) for s in offline.syllables] == [(s.start_s, s.end_s) for s in online]


def test_speech_from_the_first_sample_starts_at_time_zero() -> None:
    x = speechlike()[1600:]  # starts in the middle of the first burst
    for syl in (analyze(x, 16000).syllables, analyze_online(x, 16000)[0]):
        assert syl[0].start_s == 0.0


def test_offline_analysis_of_a_long_signal_holds_a_bounded_buffer_and_matches_one_pass() -> None:
    from prosody_audio.stream import OfflineAnalyzer

    x = np.tile(speechlike(), 20)  # 32 s
    whole = analyze(x, 16000)
    analyzer = OfflineAnalyzer(16000, ProsodyConfig(), float(np.max(np.abs(x - x.mean()))))
    largest = 0
    for i in range(0, x.size, 4000):
        analyzer.push(x[i : i + 4000])
        largest = max(largest, analyzer.buffered_samples)
    blocked = analyzer.finish()
    assert largest < 16000 * 6  # one batch of frames (5.12 s) plus a block, whatever the length
    assert [(s.start_s, s.end_s, s.peak_s) for s in blocked.syllables] == [
        (s.start_s, s.end_s, s.peak_s) for s in whole.syllables]
    np.testing.assert_array_equal(blocked.frames.f0_hz, whole.frames.f0_hz)
    np.testing.assert_array_equal(blocked.frames.intensity_db, whole.frames.intensity_db)


def test_a_file_analysed_in_blocks_gives_the_syllables_of_the_decoded_file(tmp_path: Path) -> None:
    import soundfile as sf

    from prosody_audio.audio_io import AudioFile, load_audio
    from prosody_audio.stream import analyze_file, analyze_online_file

    path = tmp_path / "speech.wav"
    sf.write(path, np.tile(speechlike(), 30), 16000, subtype="PCM_16")  # 48 s: several file blocks
    samples, rate = load_audio(path)
    with AudioFile(path) as audio:
        from_file = analyze_file(audio)
        online_file, _ = analyze_online_file(audio)
    offline = analyze(samples, rate)
    assert len(offline.syllables) >= 100
    key = [(s.start_s, s.end_s, s.peak_s) for s in offline.syllables]
    assert [(s.start_s, s.end_s, s.peak_s) for s in from_file.syllables] == key
    np.testing.assert_allclose(from_file.frames.f0_hz, offline.frames.f0_hz, rtol=1e-9)
    online = analyze_online(samples, rate)[0]
    assert [(s.start_s, s.end_s) for s in online_file] == [(s.start_s, s.end_s) for s in online]
