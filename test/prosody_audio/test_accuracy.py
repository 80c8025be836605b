"""Accuracy floors against Praat (parselmouth) and against the timed phones of arctic_a0009.

Real speech comes from the shared data folder (skipped without it); synthetic speech of several voices is
made with espeak-ng (skipped, with the reason, when espeak-ng is not installed).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from prosody_audio.evaluation import (
    ESPEAK_VOICES,
    compare_pitch,
    detection_score,
    espeak_speech,
    fraction_within,
    praat_tracks,
    read_hts_labels,
    syllable_boundaries,
    vowel_intervals,
)
from prosody_audio.stream import ProsodyConfig, analyze, analyze_online

CONFIG = ProsodyConfig()


def check_against_praat(path: Path) -> None:
    x, fs = sf.read(path, dtype="float64")
    offline = analyze(x, fs, CONFIG)
    p_times, p_f0, _, _ = praat_tracks(x, fs, CONFIG)
    agree = compare_pitch(p_times, p_f0, offline.frames.times_s, offline.frames.f0_hz)
    assert agree.n_both_voiced > 100, "the file should contain voiced speech"
    assert agree.median_abs_semitones <= 0.5
    assert agree.gross_error_fraction <= 0.02
    assert agree.voicing_agreement >= 0.90
    online_syl, online_frames = analyze_online(x, fs, CONFIG)
    online_agree = compare_pitch(p_times, p_f0, online_frames.times_s, online_frames.f0_hz)
    assert online_agree.voicing_agreement >= 0.90 and online_agree.gross_error_fraction <= 0.02
    on, off = syllable_boundaries(online_syl), syllable_boundaries(offline.syllables)
    assert fraction_within(on, off, 0.03) >= 0.95
    assert fraction_within(off, on, 0.03) >= 0.95


@pytest.mark.parametrize("name", ["arctic_a0007.wav", "arctic_a0009.wav"])
def test_real_speech_matches_praat_and_online_matches_offline(speech_dir: Path, name: str) -> None:
    check_against_praat(speech_dir / name)


@pytest.mark.parametrize("name", ["jfk.wav", "the_north_wind_and_the_sun.wav", "timit_LDC93S1.wav"])
def test_online_syllables_on_real_speech_do_not_depend_on_how_the_audio_is_chunked(speech_dir: Path,
                                                                                   name: str) -> None:
    # chunks shorter and longer than a frame: a trough's rise is proven at different pushes (sometimes
    # before the proving frame's voicing is known, sometimes after), each syllable must come out once, the same
    x, fs = sf.read(speech_dir / name, dtype="float64")
    results = [analyze_online(x, fs, CONFIG, chunk=chunk)[0] for chunk in (37, 160, fs // 100, 4096)]
    spans = [[(s.start_s, s.end_s, s.peak_s) for s in syllables] for syllables in results]
    assert len(spans[0]) >= 6
    assert all(other == spans[0] for other in spans[1:])
    # once each: the syllables follow one another without overlapping
    assert all(a[1] <= b[0] for a, b in zip(spans[0], spans[0][1:], strict=False))


@pytest.mark.parametrize("rate", [8000, 48000])
def test_other_sample_rates_match_praat(speech_dir: Path, rate: int) -> None:
    from scipy.signal import resample_poly

    x, fs = sf.read(speech_dir / "arctic_a0007.wav", dtype="float64")
    y = resample_poly(x, rate // 1000, fs // 1000)
    p_times, p_f0, _, _ = praat_tracks(y, rate, CONFIG)
    frames = analyze(y, rate, CONFIG).frames
    agree = compare_pitch(p_times, p_f0, frames.times_s, frames.f0_hz)
    assert agree.voicing_agreement >= 0.90
    assert agree.median_abs_semitones <= 0.5 and agree.gross_error_fraction <= 0.02


@pytest.fixture(scope="module")
def espeak_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (apt-get install espeak-ng): no synthetic voices to test")
    return tmp_path_factory.mktemp("espeak")


@pytest.mark.slow
@pytest.mark.parametrize("voice", ESPEAK_VOICES)
def test_espeak_voices_match_praat_and_have_the_right_syllable_count(espeak_dir: Path, voice: str) -> None:
    for path, dictionary_syllables in espeak_speech(voice, espeak_dir):
        check_against_praat(path)
        if not voice.startswith("de"):  # the German voice reads English text with German syllabification
            x, fs = sf.read(path, dtype="float64")
            # issue 12's floor for real speech, a syllable-count error of at most 10 %
            assert abs(len(analyze(x, fs, CONFIG).syllables) - dictionary_syllables) <= 0.1 * dictionary_syllables


def test_syllable_nuclei_of_arctic_a0009_match_its_vowels(speech_dir: Path) -> None:
    x, fs = sf.read(speech_dir / "arctic_a0009.wav", dtype="float64")
    vowels = vowel_intervals(read_hts_labels(speech_dir / "arctic_a0009_phone.lab"))
    assert len(vowels) == 13
    for syllables in (analyze(x, fs, CONFIG).syllables, analyze_online(x, fs, CONFIG)[0]):
        score = detection_score(vowels, np.array([s.peak_s for s in syllables]), 0.1)
        assert score.recall >= 0.85
        assert score.precision >= 0.85


def test_real_speech_syllables_come_out_within_50_ms_of_their_closing_boundary(speech_dir: Path) -> None:
    # the latency floor in audio time (10 ms chunks, as the node receives them); processing time
    # (a fraction of a millisecond per push) is measured by bench/bench_prosody_latency.py, not asserted here
    lookahead = []
    for name in ("arctic_a0007.wav", "arctic_a0009.wav"):
        x, fs = sf.read(speech_dir / name, dtype="float64")
        syllables, _ = analyze_online(x, fs, CONFIG, chunk=round(0.01 * fs))
        online = [s for s in syllables if s.decided_at_s < x.size / fs]  # not those closed by finish()
        assert len(online) >= 10
        lookahead += [s.decided_at_s - s.end_s for s in online]
    assert float(np.percentile(lookahead, 99)) <= 0.05 + 1e-9


@pytest.mark.parametrize("chunk", [37, 1000])
def test_real_speech_syllables_do_not_depend_on_the_chunk_size(speech_dir: Path, chunk: int) -> None:
    # the segmenter's provisional voicing is chosen frame by frame, not per push
    x, fs = sf.read(speech_dir / "arctic_a0007.wav", dtype="float64")
    reference = [(s.start_s, s.end_s, s.peak_s) for s in analyze_online(x, fs, CONFIG, chunk=160)[0]]
    assert [(s.start_s, s.end_s, s.peak_s) for s in analyze_online(x, fs, CONFIG, chunk=chunk)[0]] == reference


def test_matching_helpers_by_hand(tmp_path: Path) -> None:
    from prosody_audio.evaluation import match_events

    assert match_events(np.array([0.1, 0.5, 0.9]), np.array([0.12, 0.55, 0.56, 2.0]), 0.1) == 2  # one-to-one
    assert match_events(np.array([[0.2, 0.4]]), np.array([0.45]), 0.1) == 1  # 50 ms after the interval
    assert match_events(np.array([[0.2, 0.4]]), np.array([0.55]), 0.1) == 0
    assert fraction_within(np.array([0.1, 0.2, 0.9]), np.array([0.11, 0.5]), 0.03) == pytest.approx(1 / 3)
    lab = tmp_path / "x.lab"
    lab.write_text("0 1000000 x^x-sil+hh=iy@x\n1000000 2500000 x^sil-iy+t=er@1\n")
    phones = read_hts_labels(lab)
    assert [(p.name, p.start_s, p.end_s) for p in phones] == [("sil", 0.0, 0.1), ("iy", 0.1, 0.25)]
    lab.write_text("0 10\n")
    with pytest.raises(ValueError, match=r"x\.lab:1"):
        read_hts_labels(lab)
