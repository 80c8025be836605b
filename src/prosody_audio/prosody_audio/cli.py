"""`prosody-extract`: syllables and their prosody (Levine 2009, chapter 4) from a WAV/FLAC file.

    prosody-extract speech.wav                     # CSV on stdout
    prosody-extract speech.wav -o syllables.csv    # or .json (with the settings and per-frame tracks)
    prosody-extract speech.wav --plot speech.png   # waveform, F0, intensity, syllables on one time axis
    prosody-extract speech.wav --online            # the progressive (streaming) analysis, 10 ms chunks

The file is decoded a block at a time (memory stays bounded for recordings of any length; only
--plot holds the whole waveform).  Each syllable row: start/end/peak times (s), mean F0 (Hz), mean
dF0/dt (Hz/s), mean intensity (dB), voiced fraction, and z-scores from a SpeakerNormalizer run over
the file (calibrated flag included).
Exit status 0 on success, 2 on bad arguments or unreadable audio (the message names the file).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from prosody_audio.config import ProsodyConfig

if TYPE_CHECKING:  # the analysis modules (numpy, soundfile) are imported in main(): --help is instant
    from prosody_audio.normalization import NormalizedProsody
    from prosody_audio.stream import FrameBlock, Syllable

CSV_FIELDS = (
    "index", "start_s", "end_s", "peak_s", "mean_f0_hz", "mean_df0_dt_hz_per_s", "mean_intensity_db",
    "voiced_fraction", "decided_at_s", "normalized_f0", "normalized_df0_dt", "normalized_intensity",
    "normalization_calibrated",
)


def _number(value: float) -> float | None:
    """JSON has no NaN: unvoiced features become null."""
    return None if not math.isfinite(value) else round(float(value), 6)


def syllable_rows(syllables: Sequence[Syllable], normalized: Sequence[NormalizedProsody]) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for i, (syl, norm) in enumerate(zip(syllables, normalized, strict=True)):
        row: dict[str, object] = {"index": i}
        row.update({k: _number(v) for k, v in dataclasses.asdict(syl).items()})
        row.update(normalized_f0=_number(norm.f0), normalized_df0_dt=_number(norm.df0_dt),
                   normalized_intensity=_number(norm.intensity), normalization_calibrated=norm.calibrated)
        rows.append(row)
    return rows


def to_csv(rows: list[dict[str, object]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row[k] is None else row[k]) for k in CSV_FIELDS})
    return out.getvalue()


def to_json(path: Path, sample_rate: int, duration_s: float, config: ProsodyConfig, online: bool,
            rows: list[dict[str, object]], frames: FrameBlock) -> str:
    document = {
        "file": str(path),
        "sample_rate": sample_rate,
        "duration_s": round(duration_s, 6),
        "mode": "online" if online else "offline",
        "config": dataclasses.asdict(config),
        "syllables": rows,
        "frames": {
            "times_s": [round(float(t), 6) for t in frames.times_s],
            "f0_hz": [_number(f) for f in frames.f0_hz],
            "intensity_db": [_number(v) for v in frames.intensity_db],
        },
    }
    import json  # only for .json output: start-up counts

    return json.dumps(document, indent=1)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="prosody-extract", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("audio", type=Path, help="WAV/FLAC file (any rate 8-48 kHz; stereo is mixed to mono)")
    parser.add_argument("-o", "--output", type=Path, help="output file, .csv or .json (default: CSV on stdout)")
    parser.add_argument("--plot", type=Path, help="write a PNG of waveform, F0, intensity and syllables")
    parser.add_argument("--online", action="store_true", help="use the streaming analysis (10 ms chunks)")
    parser.add_argument("--pitch-floor", type=float, default=ProsodyConfig.pitch_floor_hz, help="Hz (default 75)")
    parser.add_argument("--pitch-ceiling", type=float, default=ProsodyConfig.pitch_ceiling_hz,
                        help="Hz (default 600)")
    parser.add_argument("--calibration-syllables", type=int, default=20,
                        help="syllables before the speaker normalisation counts as calibrated (default 20)")
    args = parser.parse_args(argv)
    if args.output is not None and args.output.suffix.lower() not in (".csv", ".json"):
        parser.error(f"--output: expected a .csv or .json file name, got {str(args.output)!r}")
    from prosody_audio.audio_io import AudioFile, AudioFormatError
    from prosody_audio.normalization import SpeakerNormalizer
    from prosody_audio.stream import analyze_file, analyze_online_file

    try:
        config = ProsodyConfig(pitch_floor_hz=args.pitch_floor, pitch_ceiling_hz=args.pitch_ceiling)
        config.validate()
        normalizer = SpeakerNormalizer(calibration_syllables=args.calibration_syllables)
        audio = AudioFile(args.audio)
    except (AudioFormatError, ValueError) as error:
        print(f"prosody-extract: {error}", file=sys.stderr)
        return 2
    with audio:
        for problem in audio.quality.problems():
            print(f"prosody-extract: warning: {args.audio}: {problem}", file=sys.stderr)
        sample_rate = audio.sample_rate
        try:
            config.check_sample_rate(sample_rate)
        except ValueError as error:
            print(f"prosody-extract: {args.audio}: {error}", file=sys.stderr)
            return 2
        if args.online:
            syllables, frames = analyze_online_file(audio, config, chunk=round(config.time_step_s * sample_rate))
        else:
            analysis = analyze_file(audio, config)
            syllables, frames = analysis.syllables, analysis.frames
        duration = audio.duration_s
        samples = audio.read(0, audio.n_samples) if args.plot is not None else None
    rows = syllable_rows(syllables, [normalizer.update(s) for s in syllables])
    if args.output is None:
        sys.stdout.write(to_csv(rows))
    elif args.output.suffix.lower() == ".json":
        args.output.write_text(to_json(args.audio, sample_rate, duration, config, args.online, rows, frames))
    else:
        args.output.write_text(to_csv(rows))
    if samples is not None:
        from prosody_audio.plotting import plot_prosody  # matplotlib only when a plot is asked for

        mode = "online" if args.online else "offline"
        plot_prosody(samples, sample_rate, frames, syllables, args.plot,
                     title=f"{args.audio.name}: {len(syllables)} syllables ({mode})")
    print(f"prosody-extract: {args.audio}: {len(syllables)} syllables in {duration:.2f} s"
          + (f" -> {args.output}" if args.output else ""), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
