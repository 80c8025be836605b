"""Analysis settings for prosody extraction (Levine 2009, chapter 4), with validation.

The pitch settings are Praat's "To Pitch (ac)" defaults (Boersma 1993), except the time step, which is fixed
at 10 ms so that every track in this package runs at 100 Hz.  The intensity settings are Praat's
"To Intensity" defaults.  The syllable settings implement section 4.2 and were tuned on CMU ARCTIC a0009
(see bench/prosody_accuracy.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class ProsodyConfig:
    """All analysis settings.  Times in seconds, frequencies in Hz, levels in dB.

    Pitch (section 4.1, Boersma 1993; Praat defaults):
        pitch_floor_hz: lowest F0 searched; sets the window (3 periods = 40 ms at 75 Hz).
        pitch_ceiling_hz: highest F0; candidates above it count as unvoiced.
        time_step_s: frame hop of every track (fixed 10 ms in this package's messages).
        max_candidates: pitch candidates per frame, including the unvoiced one.
        silence_threshold: frames whose local peak amplitude is below this fraction of the global peak
            (offline) or of the running peak of all samples pushed so far (online) are pushed towards unvoiced.
        voicing_threshold: normalised autocorrelation strength needed to call a frame voiced.
        octave_cost: per-octave bonus for higher candidates (favours the true F0 over subharmonics).
        octave_jump_cost: path cost per octave of F0 jump between frames.
        voiced_unvoiced_cost: path cost of a voiced/unvoiced transition.
        praat_silence_reference: offline only: True = the silence threshold is relative to the global
            peak of the whole signal (Praat); False (default) = to the running peak, as online, so that the
            offline pitch path and syllables are the online ones decided without time pressure.
        decimate_pitch_search: search the pitch candidates on the signal low-passed and decimated to about
            8 kHz (prosody_audio.decimation; about 2x faster offline at 44.1 and 48 kHz, F0 within 0.01
            semitone of the full-rate search's median error to Praat).  False = the full-rate search (the
            same at 8 kHz and below, where nothing is decimated).
        pitch_path_max_lag_s: online only: a frame's pitch is decided as soon as all surviving Viterbi paths
            agree on it, and at the latest this long after it (fixed-lag fallback).
        segment_voicing_lag_s, segment_unvoicing_lag_s: online segmenter only: the voicing of a frame whose
            pitch is not yet decided is taken from the best current Viterbi path this long after the frame
            (segment_unvoicing_lag_s when the frame before it is voiced, segment_voicing_lag_s otherwise),
            or earlier if no surviving path is unvoiced there (then it is exact).  The end of a voiced
            stretch closes a syllable, so its lag is the one the message waits for; onsets can wait longer
            for a surer decision.  Shorter = syllables closed sooner, occasionally on a voicing the path
            later revises (published frames always carry the decided voicing).  >= pitch_path_max_lag_s =
            decided voicing only.
    Intensity (section 4.1, Praat "To Intensity"):
        intensity_floor_hz: sets the Gaussian window (effective duration 3.2 / floor, physical 6.4 / floor).
        subtract_mean: subtract the window mean (DC) before squaring, as Praat does by default.
        intensity_window_fraction: part of the window's half-length used (1 = Praat's full window; 0.7 drops
            tails holding 0.06 % of the weight and cuts the online look-ahead from 43 to 30 ms at 75 Hz).
    Syllables (section 4.2):
        nucleus_preemphasis: the segmentation scans the intensity of x[n] - a * x[n-1] (a = this; 0 = the
            intensity curve itself): tilting the spectrum towards the formants makes the dips at nasals and
            other voiced consonants between syllables deeper (syllables.py).  Features keep Praat's intensity.
        min_peak_prominence_db, peak_window_s, shallow_trough_min_syllable_s: a trough less than deep_trough_db
            deep separates two syllables if it lies at least min_peak_prominence_db below the syllable's
            peak and at least peak_window_s after it, the syllable it closes is at least
            shallow_trough_min_syllable_s long, and the curve rises shallow_trough_rise_db above it again
            (the length conditions, not a larger rise, keep words whole: the decision comes sooner).
        deep_trough_db, deep_trough_rise_db: a trough at least deep_trough_db below the peak closes the
            syllable as soon as the curve has risen deep_trough_rise_db above it (the coming peak is then
            nearly always prominent enough; decided one frame after the trough).
        silence_threshold_db: frames below (running maximum intensity - this) are silence: boundary.
        min_syllable_s: voiced stretches, and last pieces of a stretch after a trough, shorter than this are
            not syllables; a trough splits off a syllable only if that is at least this long.
    Online references:
        running_peak_decay_db_per_s: the running peak amplitude (pitch silence threshold) and the running
            maximum intensity (syllable silence threshold) fall by this much per second, so that a single
            loud event does not make later speech "silent" on a long live stream; 0 = never forget.
    """

    pitch_floor_hz: float = 75.0
    pitch_ceiling_hz: float = 600.0
    time_step_s: float = 0.01
    max_candidates: int = 15
    silence_threshold: float = 0.03
    voicing_threshold: float = 0.45
    octave_cost: float = 0.01
    octave_jump_cost: float = 0.35
    voiced_unvoiced_cost: float = 0.14
    praat_silence_reference: bool = False
    decimate_pitch_search: bool = True
    pitch_path_max_lag_s: float = 0.1
    segment_voicing_lag_s: float = 0.03
    segment_unvoicing_lag_s: float = 0.02
    intensity_floor_hz: float = 75.0
    subtract_mean: bool = True
    intensity_window_fraction: float = 0.7
    nucleus_preemphasis: float = 1.0
    peak_window_s: float = 0.02
    min_peak_prominence_db: float = 2.0
    deep_trough_db: float = 8.0
    deep_trough_rise_db: float = 0.5
    silence_threshold_db: float = 30.0
    min_syllable_s: float = 0.04
    shallow_trough_min_syllable_s: float = 0.08
    shallow_trough_rise_db: float = 1.0
    running_peak_decay_db_per_s: float = 1.0

    def validate(self) -> None:
        """Raise ValueError naming the first bad field, with the expected range and the value got."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"ProsodyConfig.{f.name}: expected a finite number, got {value!r}")

        def need(ok: bool, name: str, expected: str) -> None:
            if not ok:
                raise ValueError(f"ProsodyConfig.{name}: expected {expected}, got {getattr(self, name)!r}")

        need(self.pitch_floor_hz > 0, "pitch_floor_hz", "> 0 Hz")
        need(self.pitch_ceiling_hz > self.pitch_floor_hz, "pitch_ceiling_hz",
             f"> pitch_floor_hz ({self.pitch_floor_hz} Hz)")
        need(0.001 <= self.time_step_s <= 0.1, "time_step_s", "between 0.001 and 0.1 s")
        need(isinstance(self.max_candidates, int) and 2 <= self.max_candidates <= 50, "max_candidates",
             "an integer between 2 and 50")
        need(0 <= self.silence_threshold < 1, "silence_threshold", "in [0, 1)")
        need(0 < self.voicing_threshold < 1, "voicing_threshold", "in (0, 1)")
        need(self.octave_cost >= 0, "octave_cost", ">= 0")
        need(self.octave_jump_cost >= 0, "octave_jump_cost", ">= 0")
        need(self.voiced_unvoiced_cost >= 0, "voiced_unvoiced_cost", ">= 0")
        need(0 <= self.pitch_path_max_lag_s <= 2.0, "pitch_path_max_lag_s", "between 0 and 2 s")
        need(0 <= self.segment_voicing_lag_s <= 2.0, "segment_voicing_lag_s", "between 0 and 2 s")
        need(0 <= self.segment_unvoicing_lag_s <= 2.0, "segment_unvoicing_lag_s", "between 0 and 2 s")
        need(self.intensity_floor_hz > 0, "intensity_floor_hz", "> 0 Hz")
        need(0.3 <= self.intensity_window_fraction <= 1.0, "intensity_window_fraction", "in [0.3, 1]")
        need(0 <= self.nucleus_preemphasis <= 1.0, "nucleus_preemphasis", "in [0, 1]")
        need(0 <= self.peak_window_s <= 1.0, "peak_window_s", "in [0, 1] s")
        need(0 <= self.shallow_trough_min_syllable_s <= 1.0, "shallow_trough_min_syllable_s", "in [0, 1] s")
        need(0 <= self.shallow_trough_rise_db <= 20.0, "shallow_trough_rise_db", "in [0, 20] dB")
        need(self.min_peak_prominence_db >= 0, "min_peak_prominence_db", ">= 0 dB")
        need(self.deep_trough_db >= 0, "deep_trough_db", ">= 0 dB")
        need(0 <= self.deep_trough_rise_db <= self.min_peak_prominence_db, "deep_trough_rise_db",
             f"in [0, min_peak_prominence_db ({self.min_peak_prominence_db} dB)]")
        need(self.silence_threshold_db > 0, "silence_threshold_db", "> 0 dB")
        need(0 <= self.min_syllable_s <= 1.0, "min_syllable_s", "in [0, 1] s")
        need(0 <= self.running_peak_decay_db_per_s <= 20.0, "running_peak_decay_db_per_s", "in [0, 20] dB/s")

    def check_sample_rate(self, sample_rate: int) -> None:
        """Raise ValueError if the sample rate cannot carry this configuration."""
        if not isinstance(sample_rate, int | float) or not math.isfinite(sample_rate) or sample_rate < 1000:
            raise ValueError(f"sample_rate: expected >= 1000 Hz, got {sample_rate!r}")
        if self.pitch_ceiling_hz >= sample_rate / 4:
            raise ValueError(
                f"ProsodyConfig.pitch_ceiling_hz: expected < sample_rate / 4 ({sample_rate / 4} Hz), "
                f"got {self.pitch_ceiling_hz!r}"
            )
