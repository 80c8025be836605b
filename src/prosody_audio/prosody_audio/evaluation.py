"""Accuracy measures for prosody extraction: agreement with Praat, syllable nuclei against phone labels,
online vs offline boundaries.  Used by test/prosody_audio/test_accuracy*.py and bench/prosody_accuracy.py.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from prosody_audio.stream import ProsodyConfig, Syllable

VOWELS = frozenset({"aa", "ae", "ah", "ao", "aw", "ax", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw"})
HTS_UNITS_PER_S = 10_000_000  # HTS labels count in units of 100 ns
_CURRENT_PHONE = re.compile(r"-([^+]+)\+")


@dataclass(frozen=True)
class Phone:
    start_s: float
    end_s: float
    name: str


def read_hts_labels(path: str | Path) -> list[Phone]:
    """Phones of an HTS full-context label file ("start end context", the phone between '-' and '+')."""
    phones = []
    for line_no, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) < 3:
            raise ValueError(f"{path}:{line_no}: expected 'start end context', got {line!r}")
        match = _CURRENT_PHONE.search(parts[2])
        if match is None:
            raise ValueError(f"{path}:{line_no}: no current phone (between '-' and '+') in {parts[2][:40]!r}")
        phones.append(Phone(int(parts[0]) / HTS_UNITS_PER_S, int(parts[1]) / HTS_UNITS_PER_S, match.group(1)))
    return phones


def read_textgrid_points(path: str | Path, tier: str) -> np.ndarray:
    """Times of the points of a TextTier in a Praat TextGrid (long text format), e.g. marked syllable nuclei."""
    text = Path(path).read_text()
    match = re.search(r'class = "TextTier"\s*name = "' + re.escape(tier) + r'"(.*?)(?=item \[\d+\]:|\Z)', text, re.S)
    if match is None:
        raise ValueError(f"{path}: no TextTier named {tier!r}")
    return np.array([float(v) for v in re.findall(r"number = ([0-9.eE+-]+)", match.group(1))])


def vowel_centres(phones: list[Phone]) -> np.ndarray:
    """Mid times of the vowel phones (one syllable nucleus each)."""
    return np.array([(p.start_s + p.end_s) / 2 for p in phones if p.name in VOWELS])


def vowel_intervals(phones: list[Phone]) -> np.ndarray:
    """(start, end) of the vowel phones, shape (n, 2)."""
    return np.array([(p.start_s, p.end_s) for p in phones if p.name in VOWELS]).reshape(-1, 2)


def match_events(reference: np.ndarray, detected: np.ndarray, tolerance_s: float) -> int:
    """Number of one-to-one matches within tolerance (greedy, closest pairs first).

    reference: event times (n,) or intervals (n, 2); the distance to an interval is 0 inside it.
    """
    ref = np.asarray(reference, dtype=np.float64)
    det = np.asarray(detected, dtype=np.float64)
    if ref.shape[0] == 0 or det.size == 0:
        return 0
    if ref.ndim == 2:
        lo, hi = ref[:, 0:1], ref[:, 1:2]
        dist = np.maximum(0.0, np.maximum(lo - det[None, :], det[None, :] - hi))
    else:
        dist = np.abs(ref[:, None] - det[None, :])
    pairs = np.argwhere(dist <= tolerance_s)
    order = np.argsort(dist[pairs[:, 0], pairs[:, 1]], kind="stable")
    used_r: set[int] = set()
    used_d: set[int] = set()
    for i, j in pairs[order].tolist():
        if i not in used_r and j not in used_d:
            used_r.add(i)
            used_d.add(j)
    return len(used_r)


@dataclass(frozen=True)
class DetectionScore:
    recall: float
    precision: float
    matched: int
    n_reference: int
    n_detected: int


def detection_score(reference: np.ndarray, detected: np.ndarray, tolerance_s: float) -> DetectionScore:
    matched = match_events(reference, detected, tolerance_s)
    n_ref, n_det = len(reference), len(detected)
    return DetectionScore(
        recall=matched / n_ref if n_ref else math.nan,
        precision=matched / n_det if n_det else math.nan,
        matched=matched,
        n_reference=n_ref,
        n_detected=n_det,
    )


def fraction_within(points: np.ndarray, reference: np.ndarray, tolerance_s: float) -> float:
    """Fraction of `points` with some reference point within tolerance (NaN if there are no points)."""
    p = np.asarray(points, dtype=np.float64)
    r = np.sort(np.asarray(reference, dtype=np.float64))
    if p.size == 0:
        return math.nan
    if r.size == 0:
        return 0.0
    idx = np.clip(np.searchsorted(r, p), 1, r.size - 1) if r.size > 1 else np.zeros(p.size, dtype=np.int64)
    nearest = np.minimum(np.abs(p - r[idx]), np.abs(p - r[np.maximum(idx - 1, 0)]))
    return float(np.mean(nearest <= tolerance_s + 1e-9))


def boundaries(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Distinct boundary times of a list of syllables (a shared start/end counts once)."""
    both = np.concatenate((np.asarray(starts, dtype=np.float64), np.asarray(ends, dtype=np.float64)))
    return np.unique(np.round(both, 6))


def syllable_boundaries(syllables: Sequence[Syllable]) -> np.ndarray:
    """:func:`boundaries` of analysed syllables (offline ``analyze`` or online ``analyze_online``)."""
    return boundaries(np.array([s.start_s for s in syllables]), np.array([s.end_s for s in syllables]))


@dataclass(frozen=True)
class PitchAgreement:
    """Frame-wise comparison of an F0 track with a reference (e.g. Praat) on the reference's frames."""

    n_frames: int
    n_both_voiced: int
    voicing_agreement: float
    median_abs_semitones: float
    gross_error_fraction: float  # both voiced, |F0 / F0_ref - 1| > 20 %


def compare_pitch(ref_times: np.ndarray, ref_f0: np.ndarray, times: np.ndarray, f0: np.ndarray,
                  gross_ratio: float = 0.2) -> PitchAgreement:
    """Compare f0 (NaN or 0 = unvoiced) with the reference at the reference frame times (nearest frame)."""
    ref_t = np.asarray(ref_times, dtype=np.float64)
    ref = np.asarray(ref_f0, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    f = np.asarray(f0, dtype=np.float64)
    idx = np.clip(np.searchsorted(t, ref_t), 1, max(1, t.size - 1))
    idx = np.where(np.abs(t[idx - 1] - ref_t) <= np.abs(t[np.minimum(idx, t.size - 1)] - ref_t), idx - 1, idx)
    idx = np.clip(idx, 0, t.size - 1)
    mine = f[idx]
    ref_v = np.isfinite(ref) & (ref > 0)
    mine_v = np.isfinite(mine) & (mine > 0)
    both = ref_v & mine_v
    if np.any(both):
        ratio = mine[both] / ref[both]
        median_st = float(np.median(np.abs(12.0 * np.log2(ratio))))
        gross = float(np.mean(np.abs(ratio - 1.0) > gross_ratio))
    else:
        median_st, gross = math.nan, math.nan
    return PitchAgreement(int(ref.size), int(both.sum()), float(np.mean(ref_v == mine_v)), median_st, gross)


def praat_tracks(samples: np.ndarray, sample_rate: int, config: ProsodyConfig | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Praat's own "To Pitch (ac)" and "To Intensity" (via parselmouth) with the same settings:
    (pitch times, F0 with 0 = unvoiced, intensity times, intensity dB)."""
    import parselmouth  # only needed for evaluation

    config = config or ProsodyConfig()
    sound = parselmouth.Sound(np.asarray(samples, dtype=np.float64), sampling_frequency=float(sample_rate))
    pitch = sound.to_pitch_ac(
        time_step=config.time_step_s, pitch_floor=config.pitch_floor_hz, max_number_of_candidates=config.max_candidates,
        very_accurate=False, silence_threshold=config.silence_threshold, voicing_threshold=config.voicing_threshold,
        octave_cost=config.octave_cost, octave_jump_cost=config.octave_jump_cost,
        voiced_unvoiced_cost=config.voiced_unvoiced_cost, pitch_ceiling=config.pitch_ceiling_hz,
    )
    intensity = sound.to_intensity(minimum_pitch=config.intensity_floor_hz, time_step=config.time_step_s,
                                   subtract_mean=config.subtract_mean)
    return (np.asarray(pitch.xs()), np.asarray(pitch.selected_array["frequency"]), np.asarray(intensity.xs()),
            np.asarray(intensity.values[0]))


ESPEAK_SENTENCES = (
    "The quick brown fox jumps over the lazy dog while the children are playing in the garden.",
    "Please call me tomorrow morning, and we will talk about the new project together.",
)
ESPEAK_SYLLABLES = (22, 21)  # dictionary syllable counts of the sentences above
ESPEAK_VOICES = ("en-us+m3", "en+f3", "en-gb+m1", "de")


def synthesize_espeak(text: str, voice: str, path: str | Path) -> Path:
    """Speak `text` with espeak-ng into a WAV file; FileNotFoundError if espeak-ng is not installed."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise FileNotFoundError("espeak-ng not found on PATH (apt-get install espeak-ng)")
    path = Path(path)
    subprocess.run([exe, "-v", voice, "-w", str(path), text], check=True, capture_output=True, timeout=60)
    return path


def espeak_speech(voice: str, out_dir: str | Path) -> list[tuple[Path, int]]:
    """Every sentence of ``ESPEAK_SENTENCES`` spoken by ``voice`` into ``out_dir``.

    Returns (WAV path, dictionary syllable count) per sentence; FileNotFoundError without espeak-ng.
    """
    out_dir = Path(out_dir)
    return [(synthesize_espeak(text, voice, out_dir / f"espeak_{voice}_{k}.wav"), ESPEAK_SYLLABLES[k])
            for k, text in enumerate(ESPEAK_SENTENCES)]
