"""The compiled inner loops (_kernels.c) compute what pitch.py's numpy/Python path computes, on real speech."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from prosody_audio import decimation, intensity, pitch, stream, syllables
from prosody_audio.config import ProsodyConfig
from prosody_audio.stream import OfflineAnalyzer, analyze, analyze_online


def _both_paths(monkeypatch: pytest.MonkeyPatch, run: object) -> tuple[object, object]:
    assert callable(run)
    if pitch._kernels is None:
        pytest.skip("prosody_audio._kernels is not built (no C compiler at install time): only the numpy path exists")
    compiled = run()
    with monkeypatch.context() as patch:
        patch.setattr(pitch, "_kernels", None)
        patch.setattr(intensity, "_kernels", None)
        patch.setattr(syllables, "_kernels", None)
        patch.setattr(decimation, "_kernels", None)
        patch.setattr(stream, "_kernels", None)
        reference = run()
    return compiled, reference


def _resampled(path: Path, rate: int) -> np.ndarray:
    from scipy.signal import resample_poly

    x, fs = sf.read(path, dtype="float64")
    if x.ndim > 1:
        x = x.mean(axis=1)
    g = math.gcd(rate, fs)
    return x if rate == fs else resample_poly(x, rate // g, fs // g)


@pytest.mark.parametrize(("name", "rate"), [("jfk.wav", 16000), ("arctic_a0009.wav", 8000),
                                            ("the_north_wind_and_the_sun.wav", 44100)])
def test_compiled_and_numpy_paths_give_the_same_offline_analysis(speech_dir: Path, name: str, rate: int,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    x = _resampled(speech_dir / name, rate)
    compiled, reference = _both_paths(monkeypatch, lambda: analyze(x, rate))
    # the compiled batch candidate search uses its own power-of-two FFT: F0 agrees to ~1e-6 relative
    # (2e-5 semitone), voicing and syllable boundaries exactly
    np.testing.assert_allclose(compiled.frames.f0_hz, reference.frames.f0_hz, rtol=1e-5, equal_nan=True)
    np.testing.assert_array_equal(compiled.frames.voiced, reference.frames.voiced)
    # intensity: one pass per window in C against numpy's block products (another summation order)
    np.testing.assert_allclose(compiled.frames.intensity_db, reference.frames.intensity_db, atol=1e-9)
    assert compiled.frames.voiced.sum() > 50  # real speech: the candidate search found voiced frames
    assert [(s.start_s, s.end_s, s.peak_s) for s in compiled.syllables] == [
        (s.start_s, s.end_s, s.peak_s) for s in reference.syllables]
    for ours, theirs in zip(compiled.syllables, reference.syllables, strict=True):
        assert ours.mean_f0_hz == pytest.approx(theirs.mean_f0_hz, rel=1e-5, nan_ok=True)


def test_compiled_and_numpy_paths_give_the_same_online_analysis(speech_dir: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    x = _resampled(speech_dir / "jfk.wav", 16000)
    (syl_c, frames_c), (syl_r, frames_r) = _both_paths(monkeypatch, lambda: analyze_online(x, 16000))
    # the compiled single-frame autocorrelation (a different FFT) and intensity windows (another summation
    # order) round differently: F0 agrees to ~1e-6 relative (2e-5 semitone), voicing and syllable
    # boundaries exactly
    np.testing.assert_array_equal(frames_c.voiced, frames_r.voiced)
    np.testing.assert_allclose(frames_c.f0_hz, frames_r.f0_hz, rtol=1e-5, equal_nan=True)
    assert len(syl_c) > 20
    assert [(s.start_s, s.end_s, s.peak_s, s.decided_at_s) for s in syl_c] == [
        (s.start_s, s.end_s, s.peak_s, s.decided_at_s) for s in syl_r]
    np.testing.assert_allclose([s.mean_f0_hz for s in syl_c], [s.mean_f0_hz for s in syl_r], rtol=1e-5)
    np.testing.assert_allclose(frames_c.intensity_db, frames_r.intensity_db, atol=1e-9)


@pytest.mark.parametrize("subtract_mean", [True, False])
def test_compiled_intensity_matches_numpy_inside_and_at_the_signal_edges(speech_dir: Path, subtract_mean: bool,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """frames_db and emphasized_db through window_levels, on frames whose windows are whole, clipped at the
    signal's start and end, and unevenly spaced (the frames of a batch that the offline path asks for)."""
    x = _resampled(speech_dir / "timit_LDC93S1.wav", 22050)
    levels = intensity.GaussianIntensity(22050, ProsodyConfig(subtract_mean=subtract_mean))
    padded = np.concatenate((np.zeros(50), x, np.zeros(50)))
    lo, hi = 50, 50 + x.size
    centres = np.concatenate((np.arange(lo, hi, 220), [lo + 777, hi - 5]))

    def run() -> tuple[np.ndarray, np.ndarray]:
        return (levels.frames_db(padded, centres, lo, hi),
                levels.emphasized_db(padded, centres, lo, hi, 0.97))

    (plain_c, emph_c), (plain_r, emph_r) = _both_paths(monkeypatch, run)
    assert np.ptp(plain_c[np.isfinite(plain_c) & (plain_c > 0)]) > 30  # speech and pauses: a wide range
    np.testing.assert_allclose(plain_c, plain_r, atol=1e-9)
    np.testing.assert_allclose(emph_c, emph_r, atol=1e-9)


@pytest.mark.parametrize("batch", [1, 37, 512])
def test_array_path_decoder_decides_what_the_list_decoder_decides(speech_dir: Path, batch: int) -> None:
    """pitch.BatchViterbi (compiled, on arrays) against OnlineViterbi without its fixed-lag fallback (lists):
    the same arithmetic, so the same F0 exactly, in batches of any size (a batch of 1 decides per frame)."""
    if pitch._kernels is None:
        pytest.skip("prosody_audio._kernels is not built (no C compiler at install time): only the list decoder")
    x = _resampled(speech_dir / "jfk.wav", 16000)
    config = ProsodyConfig()
    tracker = pitch.AutocorrelationPitch(16000, config)
    padded = np.concatenate((np.zeros(tracker.reach + 1), x, np.zeros(tracker.reach + 1)))
    centres = np.arange(tracker.reach + 1, tracker.reach + 1 + x.size, 160)
    frames, local_mean = tracker.frame_samples(padded, centres)
    delta, freq = pitch.local_scores(tracker.candidates(frames, local_mean, float(np.abs(x).max())), config)
    arrays, lists = pitch.BatchViterbi(config), pitch.OnlineViterbi(config, max_lag_frames=sys.maxsize)
    ours: list[float] = []
    theirs: list[float] = []
    for first in range(0, len(delta), batch):
        ours += arrays.push_batch(delta[first : first + batch], freq[first : first + batch])
        theirs += lists.push_batch(delta[first : first + batch], freq[first : first + batch])
        assert len(ours) == len(theirs)  # decided at the same frames
    ours += arrays.flush().tolist()
    theirs += lists.flush().tolist()
    assert len(ours) == len(delta) and np.isfinite(ours).sum() > 300  # every frame decided, many voiced
    np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_array_equal(pitch.viterbi_path(delta, freq, config), ours)  # the whole-signal search's


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_segmentation_matches_the_progressive_segmenter(speech_dir: Path, seed: int,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """syllables.segment_offline through segment_frames (C) against ProgressiveSegmenter frame by frame, on
    the tracks of real speech with their levels jittered (other dips, rises and silences) and with settings
    that make shallow and deep troughs, short fragments and silence decide."""
    analysis = analyze(_resampled(speech_dir / "jfk.wav", 16000), 16000)
    rng = np.random.default_rng(seed)
    levels = analysis.frames.intensity_db + rng.normal(0.0, 1.5 * seed, analysis.frames.intensity_db.size)
    curve = levels - 3.0 + rng.normal(0.0, 2.0, levels.size)
    voiced = analysis.frames.voiced & (rng.random(levels.size) > 0.03 * seed)
    configs = [ProsodyConfig(), ProsodyConfig(min_peak_prominence_db=1.0, deep_trough_db=3.0, deep_trough_rise_db=0.5,
                                              min_syllable_s=0.02, silence_threshold_db=20.0),
               ProsodyConfig(shallow_trough_min_syllable_s=0.2, peak_window_s=0.1, running_peak_decay_db_per_s=5.0)]
    for config in configs:
        for nucleus in (None, curve):
            compiled, reference = _both_paths(monkeypatch, lambda c=config, n=nucleus: syllables.segment_offline(
                levels, voiced, c, n))
            assert len(compiled) > 10 and compiled == reference
            assert any(s.end_at_trough for s in compiled) and any(not s.end_at_trough for s in compiled)


@pytest.mark.parametrize("rate", [8000, 11025, 22050, 44100, 48000])
def test_compiled_autocorrelation_is_the_lagged_product_sum(speech_dir: Path, rate: int) -> None:
    """_kernels.autocorrelation at the transform length the tracker picks for each rate (a power of two, or three
    times one: 768 at 11.025 kHz, 1536 at 22.05, 3072 at 44.1 and 48 kHz) against the direct sum over a
    windowed frame of real speech, at every lag the candidate search reads; lengths it cannot do are refused."""
    if pitch._kernels is None:
        pytest.skip("prosody_audio._kernels is not built (no C compiler at install time)")
    tracker = pitch.AutocorrelationPitch(rate, ProsodyConfig())
    x = _resampled(speech_dir / "arctic_a0009.wav", rate)
    start = x.size // 2
    frame = ((x[start : start + tracker.window_length] - x[start : start + tracker.window_length].mean())
             * tracker.window).astype(np.float32)
    lags = tracker._top_lag + 1
    out = np.empty(lags, dtype=np.float32)
    pitch._kernels.autocorrelation(frame, tracker._nfft_compiled, out)
    exact = np.correlate(frame.astype(np.float64), frame.astype(np.float64), "full")[frame.size - 1 :][:lags]
    assert exact[0] > 0
    np.testing.assert_allclose(out, exact, rtol=0, atol=2e-6 * exact[0])
    with pytest.raises(ValueError, match="three times one"):
        pitch._kernels.autocorrelation(frame[:100], 384, np.empty(200, dtype=np.float32))  # 200 lags > 384 / 3


@pytest.mark.parametrize("rate", [16000, 22050, 44100, 48000])
def test_compiled_decimation_is_the_numpy_filter(speech_dir: Path, rate: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """decimation.decimate_at through _kernels.decimate (one dot product per kept position) against numpy's
    polyphase products (batches) and np.correlate (a push's worth), on real speech."""
    x = _resampled(speech_dir / "jfk.wav", rate)
    factor = decimation.decimation_factor(rate, 600.0)
    half = (decimation.lowpass_taps(factor).size - 1) // 2
    for first, count in ((half, (x.size - 2 * half) // factor), (x.size // 2, 40)):  # a batch, a push
        compiled, reference = _both_paths(monkeypatch, lambda f=first, c=count: decimation.decimate_at(x, f, c, factor))
        assert compiled.shape == (count,) and np.abs(compiled).max() > 0.05
        np.testing.assert_allclose(compiled, reference, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="need"):
        decimation.decimate_at(x, half - 1, 10, factor)


def test_compiled_running_peaks_are_the_streams_recursion(speech_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """OfflineAnalyzer._running_peaks through _kernels.running_peaks (the recursion P = max(d P, new max |x|))
    against numpy's closed form over batches, and against the stream's frame-by-frame values."""
    x = _resampled(speech_dir / "jfk.wav", 16000)
    config = ProsodyConfig(running_peak_decay_db_per_s=6.0)

    def run() -> np.ndarray:
        analyzer = OfflineAnalyzer(16000, config, 1.0)
        analyzer.push(x[: 16000 * 46 // 10])  # less than a batch of frames: held, none analysed yet
        centres = stream._frame_centres(0, 440, config.time_step_s, 16000) - analyzer._buffer_start
        return np.concatenate([analyzer._running_peaks(centres[a : a + 110]) for a in range(0, 440, 110)])

    compiled, reference = _both_paths(monkeypatch, run)
    assert compiled.max() > 0.3 and np.any(np.diff(compiled) < 0)  # loud speech and decaying pauses
    np.testing.assert_allclose(compiled, reference, rtol=1e-12)
    online = stream.ProsodyStream(16000, config)
    online.push(np.zeros(0))
    online._buffer = np.concatenate((online._buffer, x))
    online._n_pushed = x.size
    frame_by_frame = [online._running_peak_one(online._centre(k)) for k in range(440)]
    np.testing.assert_array_equal(compiled, frame_by_frame)


@pytest.mark.parametrize("rate", [8000, 16000])
def test_compiled_search_from_the_signal_is_the_frame_matrix_search(speech_dir: Path, rate: int,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """AutocorrelationPitch.candidates_at through _kernels.signal_candidates (windows read from the signal,
    local means summed in C) against frame_samples + candidates of the numpy path, on real speech."""
    x = _resampled(speech_dir / "arctic_a0007.wav", rate)
    tracker = pitch.AutocorrelationPitch(rate, ProsodyConfig())
    padded = np.concatenate((np.zeros(tracker.reach + 1), x, np.zeros(tracker.reach + 1))).astype(np.float32)
    centres = np.arange(tracker.reach + 1, tracker.reach + 1 + x.size, rate // 100)
    peaks = np.full(centres.size, float(np.abs(x).max()))
    compiled, reference = _both_paths(monkeypatch, lambda: tracker.candidates_at(padded, centres, peaks))
    np.testing.assert_allclose(compiled.relative_peak, reference.relative_peak, rtol=1e-6)
    np.testing.assert_array_equal(compiled.frequency_hz > 0, reference.frequency_hz > 0)
    assert (compiled.frequency_hz[:, 0] > 0).sum() > 150  # voiced frames of real speech
    np.testing.assert_allclose(compiled.frequency_hz, reference.frequency_hz, rtol=1e-5)
    np.testing.assert_allclose(compiled.strength, reference.strength, atol=1e-5)
    with pytest.raises(ValueError, match="every window"):
        tracker.candidates_at(padded, np.array([1]), 1.0)  # its window would start before the signal


@pytest.mark.parametrize("coefficient", [None, 0.97])
def test_compiled_partial_window_bound_matches_numpy(speech_dir: Path, coefficient: float | None,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """GaussianIntensity.partial_floor_db through _kernels.window_sums over the window's first samples against
    numpy's dot products, for windows a quarter, half and nearly all pushed (the online early close)."""
    x = _resampled(speech_dir / "jfk.wav", 16000)
    curve = intensity.GaussianIntensity(16000, ProsodyConfig(subtract_mean=coefficient is None))
    centres = np.arange(2000, x.size - 2000, 997)
    h = curve.half_window

    def run() -> list[float]:
        return [curve.partial_floor_db(x, int(c), int(c) - h + part, coefficient)
                for c in centres for part in (h // 2, h, 2 * h - 3)]

    compiled, reference = _both_paths(monkeypatch, run)
    assert np.ptp(compiled) > 30  # speech and pauses
    np.testing.assert_allclose(compiled, reference, atol=1e-9)


def test_compiled_frame_states_are_the_python_ones(speech_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """pitch.frame_states through _kernels.frame_states: the same doubles as the Python lists, on the candidate
    lists of real speech frames (voiced, unvoiced, silent) and with the silence threshold off."""
    x = _resampled(speech_dir / "arctic_a0009.wav", 8000)
    tracker = pitch.AutocorrelationPitch(8000, ProsodyConfig())
    peak = float(np.abs(x).max())
    frames = [x[c - tracker.half_window + 1 : c + tracker.half_window + 1] for c in range(400, x.size - 400, 80)]
    lists = [tracker.candidate_lists(np.ascontiguousarray(f), float(f.mean()), peak) for f in frames]
    assert sum(len(freqs) > 0 for freqs, _, _ in lists) > 100 and any(not freqs for freqs, _, _ in lists)
    for config in (ProsodyConfig(), ProsodyConfig(silence_threshold=0.0, octave_cost=0.05)):
        compiled, reference = _both_paths(
            monkeypatch, lambda c=config: [pitch.frame_states(fr, st, rp, c) for fr, st, rp in lists])
        assert compiled == reference


@pytest.mark.parametrize("subtract_mean", [True, False])
def test_one_pass_over_both_intensity_curves_gives_each_curve(speech_dir: Path, subtract_mean: bool,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """frames_and_emphasized_db (one compiled pass for the intensity and the pre-emphasised nucleus curve)
    gives exactly what the two separate compiled calls give, and the numpy values, on whole windows and
    windows clipped at both signal ends."""
    x = _resampled(speech_dir / "timit_LDC93S1.wav", 44100)
    config = ProsodyConfig(subtract_mean=subtract_mean)
    levels = intensity.GaussianIntensity(44100, config)
    nucleus = intensity.GaussianIntensity(44100, ProsodyConfig(subtract_mean=False))
    padded = np.concatenate((np.zeros(50), x, np.zeros(50)))
    lo, hi = 50, 50 + x.size
    centres = np.concatenate((np.arange(lo, hi, 441), [lo + 777, hi - 5]))

    def run() -> tuple[np.ndarray, np.ndarray]:
        return levels.frames_and_emphasized_db(padded, centres, lo, hi, nucleus, 0.97)

    (plain_c, emph_c), (plain_r, emph_r) = _both_paths(monkeypatch, run)
    assert np.ptp(emph_c[emph_c > 0]) > 30
    np.testing.assert_array_equal(plain_c, levels.frames_db(padded, centres, lo, hi))
    np.testing.assert_array_equal(emph_c, nucleus.emphasized_db(padded, centres, lo, hi, 0.97))
    np.testing.assert_allclose(plain_c, plain_r, atol=1e-9)
    np.testing.assert_allclose(emph_c, emph_r, atol=1e-9)


def test_compiled_local_scores_are_the_numpy_ones(speech_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """pitch.local_scores through _kernels.local_scores against numpy on the candidates of real speech (voiced,
    empty slots, quiet frames), with and without the silence threshold."""
    x = _resampled(speech_dir / "timit_LDC93S1.wav", 16000)
    tracker = pitch.AutocorrelationPitch(16000, ProsodyConfig())
    padded = np.concatenate((np.zeros(tracker.reach + 1), x, np.zeros(tracker.reach + 1)))
    centres = np.arange(tracker.reach + 1, tracker.reach + 1 + x.size, 160)
    frames, local_mean = tracker.frame_samples(padded, centres)
    cands = tracker.candidates(frames, local_mean, float(np.abs(x).max()))
    assert (cands.frequency_hz[:, 0] > 0).sum() > 100 and (cands.frequency_hz[:, 0] == 0).sum() > 20
    for config in (ProsodyConfig(), ProsodyConfig(silence_threshold=0.0, octave_cost=0.04)):
        (delta_c, freq_c), (delta_r, freq_r) = _both_paths(monkeypatch, lambda c=config: pitch.local_scores(cands, c))
        np.testing.assert_array_equal(freq_c, freq_r)
        np.testing.assert_allclose(delta_c, delta_r, rtol=1e-14)  # -inf in the same empty slots
