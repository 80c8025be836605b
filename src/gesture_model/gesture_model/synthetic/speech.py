"""Speech for the SYNTHETIC corpus: espeak-ng reading SSML (``espeak-ng -m``), as mono float samples.

espeak-ng is deterministic: the same SSML and voice give the same samples. It writes 16-bit mono WAV at
22050 Hz to stdout; when streaming it cannot know the length, so the header's length field is
not the real one, and libsndfile reads to the end of the data instead.
espeak-ng silently falls back to its default voice for an unknown variant, so :func:`check_voices`
verifies every requested voice against ``espeak-ng --voices`` first.
"""

from __future__ import annotations

import functools
import io
import re
import shutil
import subprocess

import numpy as np
import soundfile as sf

ESPEAK = "espeak-ng"
#: the voices the corpus cycles through by default (language, or language+variant)
DEFAULT_VOICES: tuple[str, ...] = ("en-us", "en+m3", "en+f3", "en-gb")


class SpeechSynthesisError(RuntimeError):
    """espeak-ng is missing, a voice does not exist, or synthesis failed (message says which)."""


def espeak_path() -> str:
    path = shutil.which(ESPEAK)
    if path is None:
        raise SpeechSynthesisError(f"{ESPEAK} not found on PATH; install it (apt-get install espeak-ng, "
                                   "or bash scripts/setup.sh)")
    return path


@functools.lru_cache(maxsize=1)
def available_voices() -> tuple[frozenset[str], frozenset[str]]:
    """(language codes, variant names) that espeak-ng knows."""
    def listing(*args: str) -> list[list[str]]:
        result = subprocess.run([espeak_path(), *args], capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise SpeechSynthesisError(f"{ESPEAK} {' '.join(args)} failed: {result.stderr.strip()}")
        return [line.split() for line in result.stdout.splitlines()[1:] if line.strip()]

    languages: set[str] = set()
    for row in listing("--voices"):
        # "Pty Language Age/Gender VoiceName File Other-Languages": a voice answers to its language, its file
        # name and the languages in parentheses, e.g. "(en 2)"
        if len(row) > 4:
            languages.add(row[1])
            languages.add(row[4].split("/")[-1])
            languages.update(re.findall(r"\(([^\s()]+)", " ".join(row[5:])))
    variants = frozenset(row[-1].split("/")[-1] for row in listing("--voices=variant") if len(row) > 1)
    return frozenset(languages), variants


def check_voices(voices: tuple[str, ...]) -> None:
    """SpeechSynthesisError naming the first voice espeak-ng does not have."""
    languages, variants = available_voices()
    for voice in voices:
        language, _, variant = voice.partition("+")
        if language not in languages:
            raise SpeechSynthesisError(f"voice {voice!r}: language {language!r} is not among espeak-ng's "
                                       f"voices ({', '.join(sorted(v for v in languages if v.startswith('en')))} ...)")
        if variant and variant not in variants:
            raise SpeechSynthesisError(f"voice {voice!r}: variant {variant!r} is not among espeak-ng's variants "
                                       f"({', '.join(sorted(variants)[:12])} ...)")


def synthesize_ssml(ssml: str, voice: str) -> tuple[np.ndarray, int]:
    """Mono float64 samples in [-1, 1] and the sample rate of espeak-ng reading ``ssml`` with ``voice``."""
    result = subprocess.run([espeak_path(), "-m", "-b", "1", "-v", voice, "--stdout"], input=ssml.encode("utf-8"),
                            capture_output=True, check=False)
    if result.returncode != 0 or len(result.stdout) <= 44:
        raise SpeechSynthesisError(f"{ESPEAK} -v {voice} failed on {ssml[:80]!r}: "
                                   f"{result.stderr.decode(errors='replace').strip() or 'no audio'}")
    samples, rate = sf.read(io.BytesIO(result.stdout), dtype="float64")
    if samples.ndim != 1:
        samples = samples.mean(axis=1)
    return samples, int(rate)
