"""Accuracy of prosody_audio against Praat (parselmouth) and against the phone labels of CMU ARCTIC a0009.

Usage:  python bench/prosody_accuracy.py [--speech-dir DIR] [--out-dir output/prosody_accuracy]

Prints, per file (shared real speech + espeak-ng speech of several voices, generated on the fly):
  frames both voiced, V/UV agreement, median |F0 deviation| in semitones, fraction of frames off by > 20 %,
  median |intensity difference| in dB, online-vs-offline boundary agreement within 30 ms (both directions),
  number of syllables found and the dictionary syllable count of the text, and the online (streaming)
  pitch track's V/UV agreement and > 20 % errors against Praat;
and the syllable nuclei recall/precision on arctic_a0009 within 100 ms (of the vowel interval, and, stricter,
of the vowel midpoint).  Floors from issue 3 are printed beside the numbers.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly

from prosody_audio.evaluation import (
    ESPEAK_VOICES,
    compare_pitch,
    detection_score,
    espeak_speech,
    fraction_within,
    praat_tracks,
    read_hts_labels,
    syllable_boundaries,
    vowel_centres,
    vowel_intervals,
)
from prosody_audio.stream import ProsodyConfig, analyze, analyze_online

DEFAULT_SPEECH = Path(__file__).resolve().parents[2] / "shared" / "data" / "speech"
# dictionary syllable counts of the CMU ARCTIC prompts:
# a0007 "And you always want to see it in the superlative degree." (16)
# a0009 "He turned sharply, and faced Gregson across the table." (13, as its vowel labels)
ARCTIC_SYLLABLES = {"arctic_a0007.wav": 16, "arctic_a0009.wav": 13}


def speech_files(speech_dir: Path, tmp: Path) -> list[tuple[str, Path, int | None]]:
    files: list[tuple[str, Path, int | None]] = [(p.name, p, ARCTIC_SYLLABLES.get(p.name))
                                                 for p in sorted(speech_dir.glob("*.wav"))]
    for voice in ESPEAK_VOICES:
        try:
            spoken = espeak_speech(voice, tmp)
        except FileNotFoundError as err:
            print(f"# skipping espeak-ng speech: {err}")
            return files
        files += [(f"espeak {voice} #{k}", path, syllables) for k, (path, syllables) in enumerate(spoken)]
    return files


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speech-dir", type=Path, default=DEFAULT_SPEECH)
    args = parser.parse_args()
    config = ProsodyConfig()
    rows = []
    with tempfile.TemporaryDirectory() as tmp_name:
        files = speech_files(args.speech_dir, Path(tmp_name))
        print(f"{'file':24s} {'both_v':>6s} {'V/UV':>6s} {'med_st':>7s} {'>20%':>6s} {'int_dB':>6s} "
              f"{'on→off':>6s} {'off→on':>6s} {'n_syl':>5s} {'dict':>5s} {'onV/UV':>6s} {'on>20%':>6s}")
        for name, path, expected in files:
            x, fs = sf.read(path, dtype="float64", always_2d=True)
            x = x.mean(axis=1)
            offline = analyze(x, fs, config)
            p_t, p_f0, i_t, i_db = praat_tracks(x, fs, config)
            agree = compare_pitch(p_t, p_f0, offline.frames.times_s, offline.frames.f0_hz)
            mine_db = np.interp(i_t, offline.frames.times_s, offline.frames.intensity_db)
            int_diff = float(np.median(np.abs(mine_db - i_db)))
            online_syl, online_frames = analyze_online(x, fs, config, chunk=160)
            online_agree = compare_pitch(p_t, p_f0, online_frames.times_s, online_frames.f0_hz)
            b_on, b_off = syllable_boundaries(online_syl), syllable_boundaries(offline.syllables)
            on_off = fraction_within(b_on, b_off, 0.03)
            off_on = fraction_within(b_off, b_on, 0.03)
            rows.append((agree, on_off, off_on, b_on.size, b_off.size, online_agree))
            print(f"{name:24s} {agree.n_both_voiced:6d} {agree.voicing_agreement:6.3f} "
                  f"{agree.median_abs_semitones:7.4f} {agree.gross_error_fraction:6.3f} {int_diff:6.3f} "
                  f"{on_off:6.3f} {off_on:6.3f} "
                  f"{len(offline.syllables):5d} {expected or '':>5} {online_agree.voicing_agreement:6.3f} "
                  f"{online_agree.gross_error_fraction:6.3f}")
    both = sum(r[0].n_both_voiced for r in rows)
    vuv = sum(r[0].voicing_agreement * r[0].n_frames for r in rows) / sum(r[0].n_frames for r in rows)
    worst_st = max(r[0].median_abs_semitones for r in rows)
    worst_gross = max(r[0].gross_error_fraction for r in rows)
    n_on = sum(r[3] for r in rows)
    on_off_all = sum(r[1] * r[3] for r in rows) / n_on
    off_on_all = sum(r[2] * r[4] for r in rows) / sum(r[4] for r in rows)
    print()
    print(f"all files: {both} frames both voiced; V/UV agreement {vuv:.3f} (floor >= 0.90)")
    print(f"worst file: median |dF0| {worst_st:.4f} st (floor <= 0.5), frames off by > 20 % {worst_gross:.4f} "
          "(floor <= 0.02)")
    print(f"online pitch vs Praat: worst V/UV agreement {min(r[5].voicing_agreement for r in rows):.3f}, worst "
          f"> 20 % off {max(r[5].gross_error_fraction for r in rows):.4f}")
    print(f"online boundaries within 30 ms of offline: {on_off_all:.3f} (floor >= 0.95); "
          f"offline within 30 ms of online: {off_on_all:.3f}")

    print()
    for path in sorted(args.speech_dir.glob("*.wav")):
        x, fs = sf.read(path, dtype="float64")
        for rate in (8000, 11025, 22050, 44100, 48000):
            g = math.gcd(rate, fs)
            y = resample_poly(x, rate // g, fs // g)
            analysis = analyze(y, rate, config)
            p_t, p_f0, _, _ = praat_tracks(y, rate, config)
            a = compare_pitch(p_t, p_f0, analysis.frames.times_s, analysis.frames.f0_hz)
            print(f"{path.name} resampled to {rate:5d} Hz: V/UV {a.voicing_agreement:.3f}, median |dF0| "
                  f"{a.median_abs_semitones:.4f} st, > 20 % off {a.gross_error_fraction:.4f}, "
                  f"{len(analysis.syllables)} syllables")
    print()
    wav = args.speech_dir / "arctic_a0009.wav"
    lab = args.speech_dir / "arctic_a0009_phone.lab"
    if wav.exists() and lab.exists():
        x, fs = sf.read(wav, dtype="float64")
        phones = read_hts_labels(lab)
        for label, syllables in (("offline", analyze(x, fs, config).syllables),
                                 ("online", analyze_online(x, fs, config)[0])):
            peaks = np.array([s.peak_s for s in syllables])
            by_interval = detection_score(vowel_intervals(phones), peaks, 0.1)
            by_centre = detection_score(vowel_centres(phones), peaks, 0.1)
            print(f"arctic_a0009 nuclei ({label}, {by_interval.n_detected} peaks, {by_interval.n_reference} vowels): "
                  f"recall {by_interval.recall:.3f} precision {by_interval.precision:.3f} within 100 ms of the vowel "
                  f"(floors >= 0.85); within 100 ms of the vowel midpoint: recall {by_centre.recall:.3f} "
                  f"precision {by_centre.precision:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
