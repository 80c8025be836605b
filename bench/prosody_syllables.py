"""Syllables on real speech and espeak-ng speech: counts offline and online, online vs offline boundaries,
nuclei against labels.

Usage:  python bench/prosody_syllables.py [--speech-dir DIR] [--rates 130,175,220] [--set FIELD=VALUE]

Per file: the known syllable count, the offline (`analyze`) and online (`analyze_online`, 10 ms chunks)
counts and their errors, the fraction of online boundaries within 30 ms of an offline one (and the
reverse).  Real speech = the shared files with a known count (jfk 28, TIMIT 13, north wind 6, ARCTIC
a0009 13 as its vowel labels, a0007 16 by the dictionary); espeak-ng speech = three sentences (21, 22
and 16 dictionary syllables) in four voices at three speaking rates (words per minute), at espeak's
22.05 kHz.  Nuclei: syllable peaks against the vowel intervals of arctic_a0009_phone.lab and the marked
nuclei of the north-wind TextGrid, one-to-one within 50 ms (and 100 ms).  Floors (issue 12): count error
<= 10 % per real file, equal counts offline and online, online boundaries within 30 ms of offline
>= 98 % on every file, nucleus recall and precision >= 90 %.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf

from prosody_audio.evaluation import (
    detection_score,
    fraction_within,
    read_hts_labels,
    read_textgrid_points,
    syllable_boundaries,
    vowel_intervals,
)
from prosody_audio.stream import ProsodyConfig, Syllable, analyze, analyze_online

DEFAULT_SPEECH = Path(__file__).resolve().parents[2] / "shared" / "data" / "speech"
REAL_SYLLABLES = {"jfk.wav": 28, "timit_LDC93S1.wav": 13, "the_north_wind_and_the_sun.wav": 6,
                  "arctic_a0009.wav": 13, "arctic_a0007.wav": 16}
SENTENCES = (
    ("Please call me tomorrow morning, and we will talk about the new project together.", 21),
    ("The quick brown fox jumps over the lazy dog while the children are playing in the garden.", 22),
    ("Beautiful weather. Remember yesterday. Open the window.", 16),
)
VOICES = ("en-us+m3", "en+f3", "en-gb+m1", "en+f4")


def espeak_files(out_dir: Path, rates: list[int]) -> list[tuple[str, Path, int]]:
    exe = shutil.which("espeak-ng")
    if exe is None:
        print("# espeak-ng not found: no synthetic speech")
        return []
    files = []
    for voice in VOICES:
        for rate in rates:
            for k, (text, count) in enumerate(SENTENCES):
                path = out_dir / f"{voice}_{rate}_{k}.wav"
                subprocess.run([exe, "-v", voice, "-s", str(rate), "-w", str(path), text], check=True,
                               capture_output=True, timeout=60)
                files.append((f"espeak {voice} {rate} wpm #{k}", path, count))
    return files


def nuclei(label: str, reference: np.ndarray, syllables: list[Syllable]) -> str:
    peaks = np.array([s.peak_s for s in syllables])
    parts = []
    for tolerance in (0.05, 0.1):
        score = detection_score(reference, peaks, tolerance)
        parts.append(f"within {1e3 * tolerance:.0f} ms recall {score.recall:.3f} precision {score.precision:.3f}")
    return f"{label} ({len(reference)} nuclei, {len(peaks)} peaks): " + "; ".join(parts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speech-dir", type=Path, default=DEFAULT_SPEECH)
    parser.add_argument("--rates", default="130,175,220", help="espeak-ng speaking rates, words per minute")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a ProsodyConfig field (numbers), e.g. --set deep_trough_rise_db=0.25")
    args = parser.parse_args()
    overrides = {key: float(value) for key, _, value in (item.partition("=") for item in args.set)}
    config = ProsodyConfig(**overrides)
    config.validate()
    if overrides:
        print(f"config overrides: {overrides}")
    real = [(p.name, p, REAL_SYLLABLES[p.name]) for p in sorted(args.speech_dir.glob("*.wav"))
            if p.name in REAL_SYLLABLES]
    with tempfile.TemporaryDirectory() as tmp:
        files = real + espeak_files(Path(tmp), [int(r) for r in args.rates.split(",")])
        print(f"{'file':34s} {'known':>5s} {'off':>4s} {'err':>6s} {'on':>4s} {'err':>6s} "
              f"{'on→off':>7s} {'off→on':>7s}")
        worst: dict[bool, list[float]] = {True: [], False: []}
        unequal = 0
        for name, path, known in files:
            x, fs = sf.read(path, dtype="float64", always_2d=True)
            x = x.mean(axis=1)
            offline = analyze(x, fs, config).syllables
            online, _ = analyze_online(x, fs, config, chunk=round(config.time_step_s * fs))
            b_off, b_on = syllable_boundaries(offline), syllable_boundaries(online)
            on_off, off_on = fraction_within(b_on, b_off, 0.03), fraction_within(b_off, b_on, 0.03)
            err_off, err_on = (len(offline) - known) / known, (len(online) - known) / known
            unequal += len(offline) != len(online)
            worst[name in REAL_SYLLABLES] += [abs(err_off), abs(err_on), 1.0 - min(on_off, off_on)]
            print(f"{name:34s} {known:5d} {len(offline):4d} {100 * err_off:+5.1f}% {len(online):4d} "
                  f"{100 * err_on:+5.1f}% {100 * on_off:6.1f}% {100 * off_on:6.1f}%")
    for is_real, label in ((True, "real speech"), (False, "espeak-ng speech")):
        values = np.array(worst[is_real]).reshape(-1, 3)
        if values.size:
            print(f"{label}: worst count error offline {100 * values[:, 0].max():.1f} %, online "
                  f"{100 * values[:, 1].max():.1f} % (floor <= 10 % per real file); worst boundary agreement "
                  f"{100 * (1 - values[:, 2].max()):.1f} % (floor >= 98 %)")
    print(f"files with different counts offline and online: {unequal} of {len(files)} (floor 0)")
    print()
    wav, lab = args.speech_dir / "arctic_a0009.wav", args.speech_dir / "arctic_a0009_phone.lab"
    if wav.exists() and lab.exists():
        x, fs = sf.read(wav, dtype="float64")
        vowels = vowel_intervals(read_hts_labels(lab))
        print(nuclei("arctic_a0009 offline", vowels, analyze(x, fs, config).syllables))
        print(nuclei("arctic_a0009 online ", vowels, analyze_online(x, fs, config)[0]))
    wav, grid = (args.speech_dir / "the_north_wind_and_the_sun.wav",
                 args.speech_dir / "the_north_wind_and_the_sun.TextGrid")
    if wav.exists() and grid.exists():
        x, fs = sf.read(wav, dtype="float64")
        points = read_textgrid_points(grid, "syllable nuclei")
        print(nuclei("north wind offline  ", points, analyze(x, fs, config).syllables))
        print(nuclei("north wind online   ", points, analyze_online(x, fs, config)[0]))
    print("(floors: recall and precision >= 0.90)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
