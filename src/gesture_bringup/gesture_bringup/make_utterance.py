"""Make the demo's utterance: espeak-ng reading SSML phrases with varied prosody and emphasis.

    python -m gesture_bringup.make_utterance OUT.wav [--phrases N] [--voice en-us] [--tail-s 1.5]

The project ships no recording; this script makes one, deterministically (espeak-ng gives the same samples
for the same SSML and voice). The default four phrases alternate calm and emphatic delivery (pitch, range,
rate and volume through ``<prosody>``, stressed words through ``<emphasis>``), about 12 s of speech;
``--phrases 2`` gives about 5 s (the end-to-end test). Phrases are separated by pauses, preceded by a
short lead-in and followed by ``--tail-s`` of silence, so the motion that answers the last syllable is
still in the video when the audio file ends. Written as 16-bit mono WAV at espeak-ng's 22050 Hz.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from gesture_model.synthetic.speech import SpeechSynthesisError, check_voices, synthesize_ssml

LEAD_IN_S = 0.4
# Room noise well below speech (-60 dBFS), so the silence between phrases is not digital zero.
NOISE_FLOOR = 1e-3
NOISE_SEED = 7


@dataclass(frozen=True)
class Phrase:
    """One phrase: words (``*word*`` = emphasised), its delivery and the pause after it."""

    text: str
    pitch: str
    pitch_range: str
    rate: str
    volume: str
    emphasis: str
    pause_s: float

    def ssml(self) -> str:
        words = []
        for word in self.text.split():
            if word.startswith("*"):
                core = word.strip("*")
                trail = core[-1] if core[-1] in ",.!?" else ""
                core = core.rstrip(",.!?")
                words.append(f'<emphasis level="{self.emphasis}">{core}</emphasis>{trail}')
            else:
                words.append(word)
        return (f'<speak><prosody pitch="{self.pitch}" range="{self.pitch_range}" rate="{self.rate}" '
                f'volume="{self.volume}">{" ".join(words)}</prosody></speak>')


PHRASES: tuple[Phrase, ...] = (
    Phrase("Hello! Let me *show* you how I *move* when I talk.",
           "+0%", "100%", "95%", "100%", "moderate", 0.55),
    Phrase("When I *really* stress a word, my hands *hit* it!",
           "+20%", "170%", "112%", "170%", "strong", 0.45),
    Phrase("When I speak quietly, the motion settles down.",
           "-10%", "60%", "85%", "50%", "moderate", 0.7),
    Phrase("But then, *suddenly*, it gets *big* again!",
           "+25%", "180%", "115%", "180%", "strong", 0.3),
)


def _trim_silence(samples: np.ndarray, threshold: float = 1e-3) -> np.ndarray:
    """Drop espeak-ng's leading and trailing silence (the pauses are set here, per phrase)."""
    loud = np.flatnonzero(np.abs(samples) > threshold)
    return samples[loud[0]:loud[-1] + 1] if loud.size else samples


def make_utterance(n_phrases: int = len(PHRASES), voice: str = "en-us", tail_s: float = 1.5) -> tuple[np.ndarray, int]:
    """Mono float samples and their rate: lead-in, the first ``n_phrases`` phrases with pauses, tail."""
    if not 1 <= n_phrases <= len(PHRASES):
        raise ValueError(f"n_phrases: expected 1..{len(PHRASES)}, got {n_phrases}")
    if tail_s < 0:
        raise ValueError(f"tail_s: expected >= 0 s, got {tail_s}")
    check_voices((voice,))
    pieces: list[np.ndarray] = []
    rate = 0
    for phrase in PHRASES[:n_phrases]:
        samples, rate = synthesize_ssml(phrase.ssml(), voice)
        pieces.append(_trim_silence(samples))
        pieces.append(np.zeros(round(phrase.pause_s * rate)))
    pieces[-1] = np.zeros(round(tail_s * rate))  # the last pause becomes the tail
    speech = np.concatenate([np.zeros(round(LEAD_IN_S * rate)), *pieces])
    noise = np.random.default_rng(NOISE_SEED).normal(0.0, NOISE_FLOOR, speech.size)
    peak = float(np.max(np.abs(speech))) or 1.0
    return np.clip(0.9 * speech / peak + noise, -1.0, 1.0), rate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("output", type=Path, help="WAV file to write")
    parser.add_argument("--phrases", type=int, default=len(PHRASES), help=f"1..{len(PHRASES)} (default all)")
    parser.add_argument("--voice", default="en-us", help="espeak-ng voice (default en-us)")
    parser.add_argument("--tail-s", type=float, default=1.5, help="silence after the last phrase (s)")
    args = parser.parse_args(argv)
    try:
        samples, rate = make_utterance(args.phrases, args.voice, args.tail_s)
    except (SpeechSynthesisError, ValueError) as error:
        print(f"make_utterance: {error}", file=sys.stderr)
        return 2
    args.output.parent.mkdir(parents=True, exist_ok=True)
    sf.write(args.output, samples, rate, subtype="PCM_16")
    print(f"make_utterance: {args.output} ({samples.size / rate:.2f} s at {rate} Hz, {args.phrases} phrases)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
